#!/usr/bin/env bash
# Two builds of the planner side by side in one run: the complete plan's time and length on
# env1-env3 (21 seeds each) and on seeded random worlds (every robot of each), old and new
# alternating so that both see the same machine.
#
#   scripts/compare-planner.sh OLD_BIN_DIR NEW_BIN_DIR [WORLDS] [FIRST_SEED]
#
# Each BIN_DIR holds the release binaries of one build (planner, fleet). WORLDS random worlds
# (default 40) of `fleet scenario random`, seeds FIRST_SEED.. (default 101). Prints a
# Markdown table: median plan time (ms) of each build, and the new plan's length over the
# old's (mean and worst) for the same robot and seed.
set -euo pipefail
old=$1; new=$2; worlds=${3:-40}; first=${4:-101}
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
plan() {
  # plan BIN SCENARIO RUNS: "robot length elapsed_ms" per line
  # (exit code 2, a run with no collision-free path, still prints its line)
  { "$1/planner" plan --scenario "$2" --runs "$3" || [ $? -eq 2 ]; } |
    python3 -c 'import json, sys
for line in sys.stdin:
    d = json.loads(line); print(d["robot"], repr(d["length"]), d["elapsed_ms"])'
}
summarise() {
  # summarise NAME OLD_FILE NEW_FILE: one table row
  python3 - "$@" <<'EOF'
import statistics, sys
name, a, b = sys.argv[1:4]
rows = lambda f: [l.split() for l in open(f)]
old, new = rows(a), rows(b)
assert len(old) == len(new) and all(o[0] == n[0] for o, n in zip(old, new))
ratio = [float(n[1]) / float(o[1]) for o, n in zip(old, new)]
ms = lambda r: statistics.median(float(x[2]) for x in r)
print(f"| {name} | {len(old)} | {ms(old):.2f} | {ms(new):.2f} | "
      f"{statistics.mean(ratio):.6f} | {max(ratio):.6f} |")
EOF
}
echo "| plans on | plans | old median ms | new median ms | new/old length, mean | worst |"
echo "|---|---|---|---|---|---|"
for e in env1 env2 env3; do
  plan "$old" "scenarios/$e.toml" 21 > "$tmp/old-$e"
  plan "$new" "scenarios/$e.toml" 21 > "$tmp/new-$e"
  summarise "$e" "$tmp/old-$e" "$tmp/new-$e"
done
: > "$tmp/old-random"; : > "$tmp/new-random"
for s in $(seq "$first" $((first + worlds - 1))); do
  "$new/fleet" scenario random --seed "$s" > "$tmp/world.toml"
  plan "$old" "$tmp/world.toml" 1 >> "$tmp/old-random"
  plan "$new" "$tmp/world.toml" 1 >> "$tmp/new-random"
done
summarise "random worlds $first-$((first + worlds - 1))" "$tmp/old-random" "$tmp/new-random"
