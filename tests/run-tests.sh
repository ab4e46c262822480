#!/bin/sh
# run-tests.sh - run cmocka test binaries, keep going after a failure, and
# count test cases: passed, failed and skipped, naming the skipped ones.
#
#   tests/run-tests.sh LABEL BINARY...
#
# A binary that exits non-zero without reporting a failed case (a crash, a
# sanitizer report) counts as one failed case. Exit status: 0 when nothing
# failed.
label=$1
shift
pass=0 fail=0 skip=0 skipped="" failed=""
log=$(mktemp) || exit 1
trap 'rm -f "$log"' EXIT
for t in "$@"; do
	./"$t" >"$log" 2>&1
	rc=$?
	cat "$log"
	p=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) test(s)\.$/\1/p' "$log" | tail -n 1)
	f=$(sed -n 's/^\[  FAILED  \] \([0-9]*\) test(s), listed below:$/\1/p' "$log" | tail -n 1)
	s=$(sed -n 's/^\[  SKIPPED \] \([0-9]*\) test(s), listed below:$/\1/p' "$log" | tail -n 1)
	names=$(sed -n '/test(s), listed below:$/d; s/^\[  SKIPPED \] \(.*\)$/\1/p' "$log" | sort -u)
	pass=$((pass + ${p:-0}))
	skip=$((skip + ${s:-0}))
	for n in $names; do skipped="$skipped ${t##*/}:$n"; done
	if [ "$rc" != 0 ] && [ "${f:-0}" = 0 ]; then f=1; fi
	fail=$((fail + ${f:-0}))
	[ "$rc" != 0 ] && failed="$failed ${t##*/}"
done
echo
[ -n "$failed" ] && echo "$label: failed binaries:$failed"
[ -n "$skipped" ] && echo "$label: skipped:$skipped"
echo "$label: $pass passed, $fail failed, $skip skipped"
[ "$fail" = 0 ]
