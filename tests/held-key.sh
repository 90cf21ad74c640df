#!/usr/bin/env bash
# The console under load, flown by a held key: SCENE (default the dense corridor: 720 x 360 rays
# at 20 Hz) in a real window under Xvfb, keyboard focus on it, T held to take off, then W held
# for 10 s, recording on. Prints the control loop's period percentiles and overruns, the stick's
# age when it was commanded, the frame rate, how far W flew the vehicle and the share of the
# cycles while W was held that flew the stick rather than holding (the gate closed as stale).
#
# Usage: bash tests/held-key.sh [SCENE]    (GROUNDSTATION=path/to/binary to use a built one)
# Needs xvfb-run and xdotool (Debian: xvfb xdotool) and Python with `mcap` (tests/requirements.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
scene="${1:-assets/scenes/dense-corridor.toml}"
bin="${GROUNDSTATION:-${CARGO_TARGET_DIR:-target}/release/groundstation}"
python="${GROUNDSTATION_PYTHON:-python3}"
for tool in xvfb-run xdotool; do
  command -v "$tool" > /dev/null || { echo "held-key.sh needs $tool: sudo apt-get install xvfb xdotool" >&2; exit 1; }
done
[ -x "$bin" ] || cargo build --release -p app
dir="$(mktemp -d)"
cat > "$dir/drive.sh" <<'DRIVE'
set -eu
bin="$1"; scene="$2"; dir="$3"
"$bin" fly --sim "$scene" --exit-after 24 --record "$dir/flight.mcap" --stats "$dir/stats.jsonl" \
  --stats-every 2 --width 1280 --height 720 > "$dir/report.json" &
pid=$!
for _ in $(seq 100); do
  win="$(xdotool search --name groundstation 2>/dev/null | head -n1)" && [ -n "$win" ] && break
  sleep 0.2
done
[ -n "${win:-}" ] || { echo "no console window appeared" >&2; kill "$pid"; exit 1; }
xdotool windowfocus --sync "$win"
sleep 2
xdotool keydown t; sleep 1.5; xdotool keyup t
sleep 4
date +%s.%N > "$dir/w-down"; xdotool keydown w; sleep 10; xdotool keyup w; date +%s.%N > "$dir/w-up"
wait "$pid"
DRIVE
xvfb-run -a -s "-screen 0 1280x720x24" bash "$dir/drive.sh" "$bin" "$scene" "$dir"
"$python" - "$dir" <<'PY'
import json, sys
from mcap.reader import make_reader
d = sys.argv[1]
report = json.load(open(f"{d}/report.json"))
stats = [json.loads(l) for l in open(f"{d}/stats.jsonl")]
sources = []
with open(f"{d}/flight.mcap", "rb") as f:
    for _, _, message in make_reader(f).iter_messages(topics=["/cmd/input"]):
        body = json.loads(message.data)
        sources.append((message.log_time / 1e9, body["source"], body["stick"]))
# Cycles with the stick pushed forward, and from the first such cycle for 10 s, what flew.
pushed = [t for t, s, stick in sources if s == "stick" and stick and stick[0] > 0.1]
if not pushed:
    sys.exit("W never reached the vehicle: no cycle flew the stick forward")
t0 = pushed[0]
window = [s for t, s, _ in sources if t0 <= t < t0 + 10.0]
held = sum(1 for s in window if s == "held")
p = report["period"]
print(f"loop period p50 {p['p50_ms']:.2f} ms, p99 {p['p99_ms']:.2f} ms, max {p['max_ms']:.1f} ms, "
      f"overruns {p['overruns']} of {p['cycles']} cycles")
w = report["cycle_work"]
print(f"cycle work p50 {w['p50_ms']:.2f} ms, p99 {w['p99_ms']:.2f} ms, max {w['max_ms']:.1f} ms")
a = report.get("stick_age")
if a:
    print(f"stick age at command: p50 {a['p50_ms']:.2f} ms, p99 {a['p99_ms']:.2f} ms, max {a['max_ms']:.1f} ms")
a = report.get("scan_age")
if a:
    print(f"scan age when taken: p50 {a['p50_ms']:.2f} ms, p99 {a['p99_ms']:.2f} ms, max {a['max_ms']:.1f} ms; "
          f"{report.get('scans_dropped', 0)} scans dropped")
print(f"frames {report['frames']} ({report['fps']:.1f} fps); moved {report['moved_m']:.2f} m, path {report['path_m']:.2f} m")
print(f"with W held: {len(window)} cycles in 10 s, {held} held (gate closed), {len(window) - held} flew")
print(f"peak resident memory {max(l['rss_mb'] for l in stats):.0f} MB; CPU {stats[-1]['cpu_percent']:.0f} % of a core")
PY
