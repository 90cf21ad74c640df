#!/usr/bin/env bash
# The MAVLink failsafes measured through the console's control loop: for each autopilot the
# emulator (`emulate-mavlink`, a stand-in, not SITL) stands a wall 4 m ahead and drops 30 % of
# datagrams each way with 20 ms of jitter, then blacks its telemetry out for BLACKOUT seconds at
# 14 s; the console flies full stick at the wall (`assets/scripts/forward.toml`) seeing the wall
# only through OBSTACLE_DISTANCE. Prints, per autopilot, each failsafe onset with the silence the
# client measured, and the emulator's closest approach to the wall.
#
# Usage: bash tests/mavlink-faults.sh [BLACKOUT_S]    (default 1; GROUNDSTATION=binary to use a built one)
# Needs xvfb-run and Python with `mcap` (tests/python/requirements.txt) as GROUNDSTATION_PYTHON.
set -euo pipefail
cd "$(dirname "$0")/.."
blackout="${1:-1}"
bin="${GROUNDSTATION:-${CARGO_TARGET_DIR:-target}/release/groundstation}"
python="${GROUNDSTATION_PYTHON:-python3}"
command -v xvfb-run > /dev/null || { echo "mavlink-faults.sh needs xvfb-run: sudo apt-get install xvfb" >&2; exit 1; }
"$python" -c 'import mcap' 2> /dev/null || { echo "mavlink-faults.sh needs Python with mcap: set GROUNDSTATION_PYTHON" >&2; exit 1; }
[ -x "$bin" ] || cargo build --release -p app
dir="$(mktemp -d)"
for autopilot in px4 ardupilot; do
  port="$("$python" -c 'import socket; s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
  "$bin" emulate-mavlink --autopilot "$autopilot" --bind 127.0.0.1:0 --gcs "127.0.0.1:$port" \
    --scene assets/scenes/mavlink-wall.toml --loss 0.3 --jitter-ms 20 --blackout-at 14 --blackout-for "$blackout" \
    --seed 3 --exit-after 38 > "$dir/emulator-$autopilot.txt" &
  emulator=$!
  xvfb-run -a "$bin" fly --mavlink "udpin:127.0.0.1:$port" --script assets/scripts/forward.toml --exit-after 34 \
    --record "$dir/$autopilot.mcap" --width 800 --height 600 > "$dir/report-$autopilot.json" 2> /dev/null
  wait "$emulator"
  echo "== $autopilot, 30 % loss, 20 ms jitter, ${blackout} s blackout at 14 s"
  "$python" - "$dir/$autopilot.mcap" <<'PY'
import json, sys
from mcap.reader import make_reader
last = None
with open(sys.argv[1], "rb") as f:
    for _, _, message in make_reader(f).iter_messages(topics=["/link/status"]):
        s = json.loads(message.data)
        if s["state"] != "connecting" and s["failsafe"] != last:
            age = s.get("failsafe_age_s")
            print(f"  {message.log_time / 1e9:7.2f} s  failsafe {s['failsafe']:5}" + (f" after {age:.3f} s of silence" if age else ""))
            last = s["failsafe"]
PY
  grep -E "closest|collided" "$dir/emulator-$autopilot.txt" | sed 's/^/  /'
done
