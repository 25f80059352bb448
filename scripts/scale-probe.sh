#!/usr/bin/env bash
# The start of a large fleet: how long until its clock runs, how much memory and shared memory
# it takes, and how fast it then goes, on `fleet scenario scale --robots N --seed 7001`.
#
#   scripts/scale-probe.sh BIN_DIR ROBOTS ROBOTS_PER_AGENT SECONDS [OUT_DIR]
#
# BIN_DIR holds the release binaries (fleet, planner, robot-agent, ...). The run is stopped
# with Ctrl-C (SIGINT) after SECONDS of wall time, which writes its report. Every 5 s it prints
# the wall time, the memory in use over what was in use before it started (`free`), the
# files it added to /dev/shm and the fleet time reached (the slowest robot's latest line of
# trajectory.csv);
# then when the clock began, the wall time per second of fleet time after that, and the CPU
# time the fleet's processes (every process of BIN_DIR's binaries) spent per second of fleet
# time over the same stretch: on a machine the fleet keeps busy, the steadier figure to
# compare builds by.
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
# CPU seconds (user + system) of the processes run from BIN_DIR's binaries now.
bin_real=$(cd "$bin" && pwd -P)
cpu_now() {
  # One process for the whole walk of /proc (an awk per fleet process cost 4 % of a core).
  python3 - "$bin_real" <<'PY'
import os, sys
root, ticks = sys.argv[1] + "/", 0
for pid in filter(str.isdigit, os.listdir("/proc")):
    try:
        if not os.readlink(f"/proc/{pid}/exe").startswith(root):
            continue
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        ticks += int(fields[11]) + int(fields[12])
    except OSError:
        pass
print(ticks / os.sysconf("SC_CLK_TCK"))
PY
}
cpu_clock=""; cpu_last=""
while kill -0 "$pid" 2>/dev/null; do
  sleep 5
  now=$(( $(date +%s) - start ))
  used=$(( $(free -m | awk '/Mem:/{print $3}') - base ))
  files=$(( $(ls /dev/shm | wc -l) - shm0 ))
  # The fleet time is the slowest robot's: on the lockstep clock each robot runs on its own
  # time, and the last line may be of a robot ahead of the others.
  fleet=$(tail -n $(( robots * 50 )) "$out/run/trajectory.csv" 2>/dev/null |
    awk -F, '$1 ~ /^[0-9.]+$/ { if (!($2 in t) || $1 > t[$2]) t[$2] = $1 }
      END { n = 0; for (r in t) { if (n == 0 || t[r] < m) m = t[r]; n++ } if (n > 0) print m }' || true)
  echo "wall ${now} s, memory +${used} MB, /dev/shm +${files} files, fleet time ${fleet:--}"
  if [[ "$fleet" =~ ^[0-9.]+$ ]]; then
    if [ -z "$clock" ]; then clock=$now; clock_fleet=$fleet; cpu_clock=$(cpu_now); fi
    # Until the interrupt: the report written after it flushes the last states late.
    if [ "$fleet" != "$last_fleet" ] && [ "$now" -lt "$limit" ]; then
      last=$now; last_fleet=$fleet; cpu_last=$(cpu_now)
    fi
  fi
  if [ "$now" -ge "$limit" ]; then kill -INT "$pid" 2>/dev/null || true; fi
done
wait "$pid" || true
if [ -n "$clock" ]; then
  echo "the clock ran by ${clock} s of wall time"
  python3 -c "import sys; w, f = float(sys.argv[1]), float(sys.argv[2]); print(f'wall / fleet after it: {w / f:.2f} ({w:.0f} s for {f:.1f} s)' if f > 0 else '')" \
    "$(( last - clock ))" "$(python3 -c "print($last_fleet - $clock_fleet)")"
  python3 -c "import sys; c, f = float(sys.argv[1]), float(sys.argv[2]); print(f'CPU / fleet after it: {c / f:.2f} ({c:.0f} CPU s for {f:.1f} s)' if f > 0 else '')" \
    "$(python3 -c "print($cpu_last - $cpu_clock)")" "$(python3 -c "print($last_fleet - $clock_fleet)")"
else
  echo "the clock did not run within ${limit} s"
fi
echo "run folder: $out/run"
