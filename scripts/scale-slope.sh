#!/usr/bin/env bash
# How the cost of a fleet grows with its size at a fixed number of robots per agent process:
# `scripts/scale-probe.sh` at each size, then the wall time per second of fleet time of each
# and the log-log slope of cost over robots (1.0: each robot costs the same however many there
# are; 2.0: the cost grows with the pairs).
#
#   scripts/scale-slope.sh BIN_DIR ROBOTS_PER_AGENT SECONDS N1 N2 [N3 ...]
#
# SECONDS is each probe's wall time (the clock of a thousand robots starts after about 25 s).
# wall/fleet is the cost of the whole fleet per second of fleet time on this machine, so its
# slope over N is the growth of the cost.
set -euo pipefail
bin=$1; per_agent=$2; seconds=$3; shift 3
out=$(mktemp -d)
rows=()
for n in "$@"; do
  log="$out/probe-$n.log"
  "$(dirname "$0")/scale-probe.sh" "$bin" "$n" "$per_agent" "$seconds" "$out/$n" > "$log" 2>&1 || true
  # From "(W s for F s)": more digits than the ratio the probe prints.
  ratio=$(sed -n 's/^wall \/ fleet after it: .*(\([0-9.]*\) s for \([0-9.]*\) s)/\1 \2/p' "$log" |
    awk '$2 > 0 { printf "%.4f", $1 / $2 }')
  if [ -z "$ratio" ]; then
    echo "$n robots: no rate (see $log)"; exit 1
  fi
  echo "$n robots, $per_agent per agent: wall / fleet $ratio"
  rows+=("$n $ratio")
done
printf '%s\n' "${rows[@]}" | python3 -c '
import math, sys
pts = [tuple(map(float, l.split())) for l in sys.stdin if l.strip()]
xs = [math.log(n) for n, _ in pts]; ys = [math.log(r) for _, r in pts]
mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
print(f"log-log slope of wall/fleet over robots, least squares over {len(pts)} sizes: {slope:.2f}")
for (n0, r0), (n1, r1) in zip(pts, pts[1:]):
    print(f"  {int(n0)} -> {int(n1)}: {math.log(r1 / r0) / math.log(n1 / n0):.2f}")
'
echo "probes in $out"
