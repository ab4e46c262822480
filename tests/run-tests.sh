#!/bin/sh
# run-tests.sh - run cmocka test binaries, keep going after a failure, and
# count test cases: passed, failed and skipped, naming the skipped ones.
#
#   tests/run-tests.sh LABEL BINARY...
#
# The binaries that mostly wait on the clock (sessions paced in real time,
# a simulated device, signals: LANE1 and LANE2 below) run one after another
# in two lanes beside the others' lane, so the suite takes about as long as
# its busiest lane; each binary's output is printed whole, in the order given,
# with the time it took. A binary that exits non-zero without reporting a
# failed case (a crash, a sanitizer report) counts as one failed case.
# Exit status: 0 when nothing failed.
label=$1
shift
LANE1="test_session test_kill test_daemon test_web test_pg"
LANE2="test_live test_ctlsock test_runstop"
pass=0 fail=0 skip=0 skipped="" failed=""
dir=$(mktemp -d) || exit 1
trap 'rm -rf "$dir"' EXIT

# lane BINARY: 1 or 2 for the paced ones, 0 for the others
lane() {
	for p in $LANE1; do [ "${1##*/}" = "$p" ] && echo 1 && return; done
	for p in $LANE2; do [ "${1##*/}" = "$p" ] && echo 2 && return; done
	echo 0
}

# run BINARY: its output in $dir/NAME.log, its exit status and seconds beside it
run() {
	n=${1##*/}
	t0=$(date +%s.%N)
	./"$1" >"$dir/$n.log" 2>&1
	echo $? >"$dir/$n.rc"
	awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f\n", b - a }' >"$dir/$n.s"
}

(for t in "$@"; do [ "$(lane "$t")" = 1 ] && run "$t"; done) &
lane1=$!
(for t in "$@"; do [ "$(lane "$t")" = 2 ] && run "$t"; done) &
lane2=$!
for t in "$@"; do [ "$(lane "$t")" = 0 ] && run "$t"; done
wait "$lane1"
wait "$lane2"

for t in "$@"; do
	n=${t##*/}
	log="$dir/$n.log"
	rc=$(cat "$dir/$n.rc")
	cat "$log"
	echo "$label: $n took $(cat "$dir/$n.s") s"
	p=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) test(s)\.$/\1/p' "$log" | tail -n 1)
	f=$(sed -n 's/^\[  FAILED  \] \([0-9]*\) test(s), listed below:$/\1/p' "$log" | tail -n 1)
	s=$(sed -n 's/^\[  SKIPPED \] \([0-9]*\) test(s), listed below:$/\1/p' "$log" | tail -n 1)
	names=$(sed -n '/test(s), listed below:$/d; s/^\[  SKIPPED \] \(.*\)$/\1/p' "$log" | sort -u)
	pass=$((pass + ${p:-0}))
	skip=$((skip + ${s:-0}))
	for x in $names; do skipped="$skipped $n:$x"; done
	if [ "$rc" != 0 ] && [ "${f:-0}" = 0 ]; then f=1; fi
	fail=$((fail + ${f:-0}))
	[ "$rc" != 0 ] && failed="$failed $n"
done
echo
[ -n "$failed" ] && echo "$label: failed binaries:$failed"
[ -n "$skipped" ] && echo "$label: skipped:$skipped"
echo "$label: $pass passed, $fail failed, $skip skipped"
[ "$fail" = 0 ]
