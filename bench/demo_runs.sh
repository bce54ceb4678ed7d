#!/usr/bin/env bash
# The main job as a new user runs it, N times: each run a fresh `git clone` of this checkout's
# HEAD (new venv, every numba cache cold: the clone has none and NUMBA_CACHE_DIR is unset),
# `make venv` then `make demo`, timed apart; with HOGS > 0 that many busy loops
# (`yes > /dev/null`) compete for the cores. Before each run, the bare rclpy pair's lockstep
# steps/s is measured with this checkout's .venv (bench/bench_study.py --bare-only), so each
# run's figures come with a baseline of the same moment. Prints one line a run, keeps the logs.
#   bash bench/demo_runs.sh 3         # quiet machine
#   bash bench/demo_runs.sh 2 2       # two busy loops
set -u
runs=${1:-3}
hogs=${2:-0}
src=$(git -C "$(dirname "$0")/.." rev-parse --show-toplevel)
work=$(mktemp -d /tmp/rov_demo_runs.XXXXXX)
python=$src/.venv/bin/python
pids=()
for _ in $(seq 1 "$hogs"); do yes > /dev/null & pids+=($!); done
trap 'for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done' EXIT
unset NUMBA_CACHE_DIR ROS_DOMAIN_ID
echo "main job runs of $(git -C "$src" rev-parse --short HEAD) on $(nproc) CPUs" \
     "($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)), $hogs busy loop(s)," \
     "logs in $work"
seconds() { python3 -c "import time; print(f'{time.time() - $1:.0f}')"; }
pass=0
for i in $(seq 1 "$runs"); do
    clone="$work/run$i"
    bare=$(PYTHONPATH=$src "$python" -m bench.bench_study --bare-only 2>/dev/null || echo nan)
    git clone -q "$src" "$clone"
    start=$(date +%s.%N)
    (cd "$clone" && make venv) > "$work/run$i.log" 2>&1
    venv=$(seconds "$start")
    study_start=$(date +%s.%N)
    (cd "$clone" && make demo) >> "$work/run$i.log" 2>&1
    code=$?
    demo=$(seconds "$study_start")
    total=$(seconds "$start")
    claims=$(grep -o '[0-9]*/[0-9]* claims PASS' "$work/run$i.log" | tail -1)
    ratio=$("$python" - "$clone/study/results.json" "$bare" <<'EOF'
import json, sys
try:
    r = json.load(open(sys.argv[1]))
    steps = sum(run['steps'] for run in r['ros_runs'].values())
    fleet = steps / r['timing_s']['ros_s']
    print(f'fleet {fleet:.0f} steps/s = {fleet / float(sys.argv[2]):.2f} x the bare pair')
except Exception as error:  # noqa: BLE001 - a failed run has no results
    print(f'no results ({error})')
EOF
)
    if [ "$code" = 0 ]; then pass=$((pass + 1)); verdict=pass; else verdict="FAIL ($code)"; fi
    load=$(cut -d' ' -f1-3 /proc/loadavg)
    echo "run $i: $verdict; make venv ${venv} s + make demo ${demo} s = ${total} s;" \
         "${claims:-$(tail -1 "$work/run$i.log")}; bare pair ${bare} steps/s, $ratio; load $load"
    rm -rf "$clone/.venv" "$clone/study/bags"
done
echo "$pass of $runs passed"
