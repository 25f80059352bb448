#!/usr/bin/env bash
# Compares what two builds of the fleet do: `fleet run` on paper-dynamic, crossing-8,
# blocked-corridor and warehouse-8 (trajectory.csv), `planner plan` on env1-env3, the
# scenarios `fleet scenario` generates, and every command's --help.
#
#   scripts/compare-behaviour.sh OLD_BIN_DIR NEW_BIN_DIR [OUT_DIR]
#
# Each BIN_DIR holds the release binaries of one build (fleet, planner, robot-agent, ...).
# A trajectory line's pose and velocity come from the simulator's odometry, and must be the
# same; its last column is the robot's mode, which builds before 966a159 took from whichever
# state had reached the launcher first (a race), so modes are left out. Lines come from the agent processes in arrival
# order and the run stops at the last arrival, so each file is compared sorted by
# (stamp, robot) and cut before the last arrival. report.json must be the same but for its
# wall time and namespace.
set -euo pipefail
old=$1; new=$2; out=${3:-$(mktemp -d)}
cd "$(dirname "$0")/.."
run() {
  local bin=$1 dir=$2
  mkdir -p "$dir"
  for s in paper-dynamic crossing-8 blocked-corridor warehouse-8; do
    rm -rf "$dir/$s"
    "$bin/fleet" run "scenarios/$s.toml" --out "$dir/$s" --quiet > "$dir/$s.stdout" 2>&1
  done
  for e in env1 env2 env3; do
    # elapsed_ms is the only field that may differ between two runs.
    "$bin/planner" plan --scenario "scenarios/$e.toml" |
      python3 -c 'import json, sys
for line in sys.stdin:
    d = json.loads(line); d.pop("elapsed_ms", None); print(json.dumps(d, sort_keys=True))' \
      > "$dir/plan-$e.jsonl"
  done
  {
    "$bin/fleet" scenario random --seed 7001
    "$bin/fleet" scenario circle --robots 8
    "$bin/fleet" scenario doorway --robots 4
    "$bin/fleet" scenario scale --robots 100 --seed 7001
    "$bin/fleet" scenario map --map maps/depot.yaml --robots 6 --seed 7004
  } > "$dir/scenarios.toml" 2>&1
  local help="$dir/help.txt"
  : > "$help"
  for b in fleet planner robot-agent simulator obstacle-tracker fleet-bus; do
    helps "$bin/$b" >> "$help"
  done
}
# The --help of a binary and, depth first, of each of its subcommands.
helps() {
  local cmd=("$@")
  echo "== ${cmd[*]##*/}"
  "${cmd[@]}" --help 2>&1 || true
  local subs
  subs=$("${cmd[@]}" --help 2>/dev/null | awk '/^Commands:/{on=1; next} /^$/{on=0} on && $1 != "help" {print $1}')
  for sub in $subs; do
    helps "${cmd[@]}" "$sub"
  done
}
run "$old" "$out/old"
run "$new" "$out/new"
python3 - "$out/old" "$out/new" <<'PY'
import json, sys
a, b = sys.argv[1], sys.argv[2]
ok = True
for s in ["paper-dynamic", "crossing-8", "blocked-corridor", "warehouse-8"]:
    def load(d):
        rep = json.load(open(f"{d}/{s}/report.json"))
        end = max(r["time"] for r in rep["robots"])
        for k in ("wall_time", "namespace"):
            rep.pop(k, None)
        lines = open(f"{d}/{s}/trajectory.csv").read().splitlines()
        keep = [l.rsplit(",", 1)[0] for l in lines[1:] if float(l.split(",")[0]) < end - 1e-9]
        keep.sort(key=lambda l: (float(l.split(",")[0]), l.split(",")[1]))
        return lines, keep, end, rep
    la, ka, ea, ra = load(a)
    lb, kb, eb, rb = load(b)
    same = ka == kb and ea == eb and la[0] == lb[0]
    ok &= same and ra == rb
    verdict = "identical" if la == lb else ("same states before the last arrival" if same else "DIFFERENT")
    report = "report.json the same" if ra == rb else "report.json DIFFERENT"
    print(f"{s}: {verdict} ({len(ka)} states, last arrival {ea}), {report}")
for e in ["env1", "env2", "env3"]:
    same = open(f"{a}/plan-{e}.jsonl").read() == open(f"{b}/plan-{e}.jsonl").read()
    ok &= same
    print(f"planner plan {e}: {'identical' if same else 'DIFFERENT'}")
for f, what in [("scenarios.toml", "fleet scenario random/circle/doorway/scale/map"), ("help.txt", "--help of every command")]:
    same = open(f"{a}/{f}").read() == open(f"{b}/{f}").read()
    ok &= same
    print(f"{what}: {'identical' if same else 'DIFFERENT'}")
sys.exit(0 if ok else 1)
PY
