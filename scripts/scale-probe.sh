#!/usr/bin/env bash
# The start of a large fleet: how long until its clock runs, how much memory and shared memory
# it takes, and how fast it then goes, on `fleet scenario scale --robots N --seed 7001`.
#
#   scripts/scale-probe.sh BIN_DIR ROBOTS ROBOTS_PER_AGENT SECONDS [OUT_DIR]
#
# BIN_DIR holds the release binaries (fleet, planner, robot-agent, ...). The run is stopped
# with Ctrl-C (SIGINT) after SECONDS of wall time, which writes its report. Every 5 s it prints
# the wall time, the memory in use over what was in use before it started (`free`), the
# files it added to /dev/shm and the fleet time reached (the last line of trajectory.csv);
# then when the clock began and the wall time per second of fleet time after that.
set -euo pipefail
bin=$1; robots=$2; per_agent=$3; limit=$4; out=${5:-$(mktemp -d)}
mkdir -p "$out"
scenario="$out/scale-$robots.toml"
"$bin/fleet" scenario scale --robots "$robots" --seed 7001 |
  sed 's/^time_limit = .*/time_limit = 100000.0/' > "$scenario"
base=$(free -m | awk '/Mem:/{print $3}')
shm0=$(ls /dev/shm | wc -l)
"$bin/fleet" run "$scenario" --robots-per-agent "$per_agent" --out "$out/run" --quiet \
  > "$out/run.log" 2>&1 &
pid=$!
start=$(date +%s)
clock=""; clock_fleet=""; last=""; last_fleet=""
while kill -0 "$pid" 2>/dev/null; do
  sleep 5
  now=$(( $(date +%s) - start ))
  used=$(( $(free -m | awk '/Mem:/{print $3}') - base ))
  files=$(( $(ls /dev/shm | wc -l) - shm0 ))
  fleet=$(tail -n 1 "$out/run/trajectory.csv" 2>/dev/null | cut -d, -f1 || true)
  echo "wall ${now} s, memory +${used} MB, /dev/shm +${files} files, fleet time ${fleet:--}"
  if [[ "$fleet" =~ ^[0-9.]+$ ]]; then
    if [ -z "$clock" ]; then clock=$now; clock_fleet=$fleet; fi
    # Until the interrupt: the report written after it flushes the last states late.
    if [ "$fleet" != "$last_fleet" ] && [ "$now" -lt "$limit" ]; then
      last=$now; last_fleet=$fleet
    fi
  fi
  if [ "$now" -ge "$limit" ]; then kill -INT "$pid" 2>/dev/null || true; fi
done
wait "$pid" || true
if [ -n "$clock" ]; then
  echo "the clock ran by ${clock} s of wall time"
  python3 -c "import sys; w, f = float(sys.argv[1]), float(sys.argv[2]); print(f'wall / fleet after it: {w / f:.2f} ({w:.0f} s for {f:.1f} s)' if f > 0 else '')" \
    "$(( last - clock ))" "$(python3 -c "print($last_fleet - $clock_fleet)")"
else
  echo "the clock did not run within ${limit} s"
fi
echo "run folder: $out/run"
