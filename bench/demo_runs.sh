#!/usr/bin/env bash
# The main job as a new user runs it, N times: each run a fresh `git clone` of this checkout's
# HEAD (new venv, cold numba cache) and `make demo`; with HOGS > 0 that many busy loops compete
# for the cores. Prints one line a run (pass/fail, wall seconds) and keeps each run's log.
#   bash bench/demo_runs.sh 10        # quiet machine
#   bash bench/demo_runs.sh 5 2       # two busy loops
set -u
runs=${1:-10}
hogs=${2:-0}
src=$(git -C "$(dirname "$0")/.." rev-parse --show-toplevel)
work=$(mktemp -d /tmp/rov_demo_runs.XXXXXX)
pids=()
for _ in $(seq 1 "$hogs"); do python3 -c 'while 1: pass' & pids+=($!); done
trap 'for p in "${pids[@]}"; do kill "$p" 2>/dev/null; done' EXIT
echo "main job runs of $(git -C "$src" rev-parse --short HEAD), $hogs busy loop(s), logs in $work"
pass=0
for i in $(seq 1 "$runs"); do
    clone="$work/run$i"
    git clone -q "$src" "$clone"
    start=$(date +%s.%N)
    (cd "$clone" && make demo) > "$work/run$i.log" 2>&1
    code=$?
    wall=$(python3 -c "import time; print(f'{time.time() - $start:.0f}')")
    study=$(grep -o 'done in [0-9.]* s: [0-9]*/[0-9]* claims PASS' "$work/run$i.log" | tail -1)
    if [ "$code" = 0 ]; then pass=$((pass + 1)); verdict=pass; else verdict="FAIL ($code)"; fi
    load=$(cut -d' ' -f1-3 /proc/loadavg)
    echo "run $i: $verdict, make demo ${wall} s wall; ${study:-$(tail -1 "$work/run$i.log")}; load $load"
    rm -rf "$clone/.venv" "$clone/study/bags"
done
echo "$pass of $runs passed"
