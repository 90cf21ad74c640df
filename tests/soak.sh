#!/usr/bin/env bash
# The console's soak: a real window (under Xvfb when there is no display) for MINUTES (default
# 30), recording on, with a `--stats` line every minute: resident memory, CPU share, frame rate
# and control-loop timing. At the end it prints them as a table and the memory's slope after a
# two-minute warm-up. Three ways to fly (MODE, default `sim`):
#
# - `sim`: the simulator on the playground (moving ball included), the playground tour again
#   and again (forward, left while turning, back to the start, every 15 s);
# - `ardrone`: the same tour flown through the AR.Drone link against `emulate-ardrone` on
#   loopback (our emulator, a stand-in for the drone), its front camera's video shown and
#   recorded; the emulator's memory is sampled too;
# - `replay`: the headless runner records MINUTES of the tour, then the replay console plays it.
#
# Usage: bash tests/soak.sh [MINUTES] [sim|ardrone|replay]   (GROUNDSTATION=path/to/binary)
set -euo pipefail
minutes="${1:-30}"
mode="${2:-sim}"
cd "$(dirname "$0")/.."
bin="${GROUNDSTATION:-${CARGO_TARGET_DIR:-target}/release/groundstation}"
[ -x "$bin" ] || cargo build --release -p app
dir="$(mktemp -d)"
# The tour once every 15 s, for the whole run.
python3 - "$minutes" > "$dir/tour.toml" <<'PY'
import re, sys
text = open("assets/scripts/playground-tour.toml").read()
entries = ["[[operator]]\n" + e for e in text.split("\n[[operator]]\n")[1:]]
for k in range(int(sys.argv[1]) * 4 + 1):
    for e in entries:
        print(re.sub(r"t = ([0-9.]+)", lambda m: f"t = {float(m.group(1)) + 15 * k}", e.strip()), end="\n\n")
PY
window=(--exit-after "$((minutes * 60))" --stats "$dir/stats.jsonl" --stats-every 60 --width 1400 --height 900)
emulator_pid=""
case "$mode" in
  sim)
    run=("$bin" fly --sim --script "$dir/tour.toml" --record "$dir/soak.mcap" "${window[@]}") ;;
  ardrone)
    "$bin" emulate-ardrone --scene assets/scenes/playground.toml --exit-after "$((minutes * 60 + 30))" \
      > "$dir/emulator.txt" 2>&1 &
    emulator_pid=$!
    ( while kill -0 "$emulator_pid" 2> /dev/null; do
        awk '/VmRSS/ { print $2 / 1024 }' "/proc/$emulator_pid/status" 2> /dev/null >> "$dir/emulator-rss.txt" || true
        sleep 60
      done ) &
    run=("$bin" fly --ardrone 127.0.0.1 --scene assets/scenes/playground.toml --script "$dir/tour.toml"
         --record "$dir/soak.mcap" "${window[@]}") ;;
  replay)
    # The playground scene, as long as the soak, flown by the tour: a log to replay.
    python3 - "$minutes" "$dir/tour.toml" > "$dir/long.toml" <<'PY'
import re, sys
scene = open("assets/scenes/playground.toml").read()
scene = re.sub(r"(?m)^duration_s = .*$", f"duration_s = {int(sys.argv[1]) * 60 + 10}.0", scene)
scene = re.sub(r"(?s)\[\[operator\]\].*?(?=\n# |\n\[\[obstacle)", "", scene)
print(scene + "\n" + open(sys.argv[2]).read())
PY
    "$bin" sim "$dir/long.toml" --record "$dir/long.mcap" > /dev/null
    run=("$bin" replay "$dir/long.mcap" "${window[@]}") ;;
  *) echo "soak.sh: MODE is sim, ardrone or replay, not '$mode'" >&2; exit 2 ;;
esac
if [ -n "${DISPLAY:-}" ]; then "${run[@]}" > "$dir/report.json"; else
  xvfb-run -a -s "-screen 0 1400x900x24" "${run[@]}" > "$dir/report.json"; fi
[ -z "$emulator_pid" ] || kill "$emulator_pid" 2> /dev/null || true
python3 - "$dir" <<'PY'
import json, os, sys
d = sys.argv[1]
lines = [json.loads(l) for l in open(f"{d}/stats.jsonl")]
emulator = [float(x) for x in open(f"{d}/emulator-rss.txt")] if os.path.exists(f"{d}/emulator-rss.txt") else []
extra = " emulator MB |" if emulator else ""
print(f"| minute | resident MB | CPU % of a core | fps | loop p50 ms | loop p99 ms | loop max ms | overruns |{extra}")
print("| --- | --- | --- | --- | --- | --- | --- | --- |" + (" --- |" if emulator else ""))
for k, l in enumerate(lines):
    p = l["period"]
    e = f" {emulator[min(k + 1, len(emulator) - 1)]:.1f} |" if emulator else ""
    print(f"| {l['t_s'] / 60:.0f} | {l['rss_mb']:.1f} | {l['cpu_percent']:.0f} | {l['fps']:.1f} | "
          f"{p['p50_ms']:.2f} | {p['p99_ms']:.2f} | {p['max_ms']:.1f} | {p['overruns']} |{e}")
warm = [l for l in lines if l["t_s"] >= 120]
if len(warm) >= 2:
    n = len(warm)
    mt = sum(l["t_s"] for l in warm) / n
    mr = sum(l["rss_mb"] for l in warm) / n
    slope = sum((l["t_s"] - mt) * (l["rss_mb"] - mr) for l in warm) / sum((l["t_s"] - mt) ** 2 for l in warm)
    print(f"\nresident memory after the 2-minute warm-up: {min(l['rss_mb'] for l in warm):.1f} to "
          f"{max(l['rss_mb'] for l in warm):.1f} MB, slope {slope * 3600:+.1f} MB per hour")
report = json.load(open(f"{d}/report.json"))
print(f"report: {report['frames']} frames, path {report.get('path_m', 0):.0f} m, log {report.get('log')}, "
      f"dropped clouds {report.get('dropped_clouds')}, collided {report.get('collided')}")
if report.get("video"):
    print(f"video: {json.dumps(report['video'])}")
PY
