#!/bin/sh
# demo-web.sh BUILD_DIR - make demo-web: the live view mid-session, as a
# picture. The daemon plays the demo recording (a double hit at 3.5 s, an
# overload at 6.5 s) as a session and serves the page from www/; after the
# fifth hit headless Chromium takes a screenshot of the page's snapshot
# (?snapshot: the state, once) into BUILD_DIR/demo-web.png.
set -eu
b=$1
dir=$(mktemp -d)
trap 'kill "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true; rm -rf "$dir"' EXIT
sed "s|^\[acquisition\]|[acquisition]\nfile = $PWD/$b/fixtures/wheel_2acc_51k2.flac|" \
    fixtures/wheel_2acc_51k2.conf > "$dir/d.conf"
printf '\n[daemon]\nhttp = 127.0.0.1:0\nwww = %s/www\n[store]\ndb = %s/demo-web.db\n' \
    "$PWD" "$dir" >> "$dir/d.conf"
"$b/impactd" --config "$dir/d.conf" --socket "$dir/d.sock" 2> "$dir/d.err" &
pid=$!
i=0
while [ ! -e "$dir/d.sock.web" ] && [ $i -lt 100 ]; do sleep 0.1; i=$((i + 1)); done
"$b/impactctl" --socket "$dir/d.sock" start --wheel W-DEMO > /dev/null
sleep 8	# five hits of the recording, its overload the last
url=$("$b/impactctl" --socket "$dir/d.sock" web)
chromium --headless --no-sandbox --disable-gpu --no-first-run --hide-scrollbars \
    --user-data-dir="$dir/chromium" --window-size=1280,1250 --virtual-time-budget=10000 \
    --screenshot="$PWD/$b/demo-web.png" "$url&snapshot" 2> "$dir/chromium.err"
echo "demo-web: the live view mid-session is in $b/demo-web.png"
