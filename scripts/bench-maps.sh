#!/usr/bin/env bash
# The fleet on maps made by robots, over many seeds: one `fleet bench nav --map` episode per
# map and seed, summed up (docs/maps.md#measured).
#
#   scripts/bench-maps.sh [FIRST_SEED] [LAST_SEED] [BIN_DIR]
#
# Defaults: seeds 7001-7032, the release binaries in target/release. Warehouse with 8 robots,
# depot with 6 (radius 0.3, clearance 0.2, 1 m/s). Runs go into runs/bench-maps/.
set -euo pipefail
first=${1:-7001}; last=${2:-7032}; bin=${3:-target/release}
cd "$(dirname "$0")/.."
out=runs/bench-maps
mkdir -p "$out"
for m in warehouse:8 depot:6; do
  map=${m%%:*}; robots=${m##*:}
  for s in $(seq "$first" "$last"); do
    "$bin/fleet" bench nav --episodes 0 --circles 0 --doorways 0 \
      --map "maps/$map.yaml" --robots "$robots" --seed "$s" --json \
      --out "$out/$map-$s" 2>/dev/null > "$out/$map-$s.json" || true
  done
done
python3 - "$out" "$first" "$last" <<'PY'
import json, sys
out, first, last = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
print("| map | seeds | runs completed | robots arrived | contacts | states touching a blocked cell |")
print("|---|---|---|---|---|---|")
for m in ["warehouse", "depot"]:
    runs = [json.load(open(f"{out}/{m}-{s}.json"))["runs"][0] for s in range(first, last + 1)]
    done = sum(r["ending"] == "completed" for r in runs)
    robots = sum(r["robots"] for r in runs)
    arrived = sum(r["arrived"] for r in runs)
    contacts = sum(r["static_contacts"] + r["mover_contacts"] + r["robot_contacts"] for r in runs)
    touches = sum(r["grid_touches"] or 0 for r in runs)
    print(f"| {m}, {runs[0]['robots']} robots | {first}–{last} | {done}/{len(runs)} | "
          f"{arrived}/{robots} | {contacts} | {touches} |")
PY
