#!/usr/bin/env bash
# Kills one child of a crossing run at many points and says how each run ended: the robots
# meet in the middle of `crossing-8.toml` (2 robots per agent process), where a restart that
# lets one robot drive on into a future the other did not see ends in a contact.
#
#   scripts/kill-sweep.sh BIN_DIR VICTIM RUNS [OUT_DIR]
#
# VICTIM is the start of a child's name in the run's logs/pids.txt (planner, tracker,
# simulator, agent-r3, ...). Run k (0 <= k < RUNS) kills it with SIGKILL once trajectory.csv
# has 80 + k * 3900 / RUNS lines (the run writes about 9000). Each line printed: the lines,
# the fleet time of the restart, the exit status, the contacts, whether every robot arrived,
# and the inputs the agents logged as late; then the runs with a contact or a robot that did
# not arrive.
set -euo pipefail
bin=$1; victim=$2; runs=$3; out=${4:-$(mktemp -d)}
cd "$(dirname "$0")/.."
bad=0
for k in $(seq 0 $((runs - 1))); do
  lines=$((80 + k * 3900 / runs))
  dir="$out/$victim-$lines"
  rm -rf "$dir"
  "$bin/fleet" run scenarios/crossing-8.toml --quiet --robots-per-agent 2 \
    --namespace "sweep-$$-$k" --out "$dir" > /dev/null 2>&1 &
  fleet=$!
  until [ "$(cat "$dir/trajectory.csv" 2>/dev/null | wc -l)" -ge "$lines" ]; do
    kill -0 "$fleet" 2>/dev/null || break
    sleep 0.02
  done
  pid=$(awk -v v="$victim" 'index($1, v) == 1 { print $2; exit }' "$dir/logs/pids.txt" 2>/dev/null || true)
  [ -n "$pid" ] && kill -KILL "$pid" 2>/dev/null || true
  status=0; wait "$fleet" || status=$?
  late=$(cat "$dir"/logs/agent-*.log 2>/dev/null | grep -o "[0-9]* late inputs" | awk '{s += $1} END {print s + 0}')
  row=$(python3 - "$dir/report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
restart = r["restarts"][0]["stamp"] if r["restarts"] else None
arrived = all(x["arrived"] for x in r["robots"])
print(f"restart_at={restart} contacts={len(r['contacts'])} arrived={arrived}")
PY
)
  echo "lines=$lines $row status=$status late_inputs=$late"
  case "$row" in *"contacts=0 arrived=True"*) ;; *) bad=$((bad + 1)) ;; esac
done
echo "$runs runs, $bad with a contact or a robot that did not arrive"
