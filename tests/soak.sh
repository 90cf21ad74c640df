#!/usr/bin/env bash
# The console's soak: a real window (under Xvfb when there is no display) on the playground
# (moving ball included), flying the playground tour again and again with recording on, for
# MINUTES (default 30). Every minute the console writes its resident memory, CPU share, frame
# rate and control-loop timing (`--stats`); at the end this prints them as a table and the
# memory's slope after a two-minute warm-up.
#
# Usage: bash tests/soak.sh [MINUTES]    (GROUNDSTATION=path/to/binary to use a built one)
set -euo pipefail
minutes="${1:-30}"
cd "$(dirname "$0")/.."
bin="${GROUNDSTATION:-${CARGO_TARGET_DIR:-target}/release/groundstation}"
[ -x "$bin" ] || cargo build --release -p app
dir="$(mktemp -d)"
# The tour (forward, left while turning, back to the start) once every 15 s, for the whole run.
python3 - "$minutes" > "$dir/tour.toml" <<'PY'
import re, sys
text = open("assets/scripts/playground-tour.toml").read()
entries = ["[[operator]]\n" + e for e in text.split("\n[[operator]]\n")[1:]]
for k in range(int(sys.argv[1]) * 4 + 1):
    for e in entries:
        print(re.sub(r"t = ([0-9.]+)", lambda m: f"t = {float(m.group(1)) + 15 * k}", e.strip()), end="\n\n")
PY
run=("$bin" fly --sim --script "$dir/tour.toml" --exit-after "$((minutes * 60))" --record "$dir/soak.mcap"
     --stats "$dir/stats.jsonl" --stats-every 60 --width 1400 --height 900)
if [ -n "${DISPLAY:-}" ]; then "${run[@]}" > "$dir/report.json"; else
  xvfb-run -a -s "-screen 0 1400x900x24" "${run[@]}" > "$dir/report.json"; fi
python3 - "$dir/stats.jsonl" "$dir/report.json" <<'PY'
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
print("| minute | resident MB | CPU % of a core | fps | loop p50 ms | loop p99 ms | loop max ms | overruns |")
print("| --- | --- | --- | --- | --- | --- | --- | --- |")
for l in lines:
    p = l["period"]
    print(f"| {l['t_s'] / 60:.0f} | {l['rss_mb']:.1f} | {l['cpu_percent']:.0f} | {l['fps']:.1f} | "
          f"{p['p50_ms']:.2f} | {p['p99_ms']:.2f} | {p['max_ms']:.1f} | {p['overruns']} |")
warm = [l for l in lines if l["t_s"] >= 120]
if len(warm) >= 2:
    n = len(warm)
    mt = sum(l["t_s"] for l in warm) / n
    mr = sum(l["rss_mb"] for l in warm) / n
    slope = sum((l["t_s"] - mt) * (l["rss_mb"] - mr) for l in warm) / sum((l["t_s"] - mt) ** 2 for l in warm)
    print(f"\nresident memory after the 2-minute warm-up: {min(l['rss_mb'] for l in warm):.1f} to "
          f"{max(l['rss_mb'] for l in warm):.1f} MB, slope {slope * 3600:+.1f} MB per hour")
report = json.load(open(sys.argv[2]))
print(f"report: {report['frames']} frames, path {report['path_m']:.0f} m, log {report['log']}, "
      f"dropped clouds {report['dropped_clouds']}, collided {report['collided']}")
PY
