#!/bin/bash
# The node test files, RUNS (10) times in a row, each run with a CPU-bound process beside it
# (issue 14: "pass 10 runs in a row with another CPU-bound process running"); test_loop*.py
# is the loop work's. One line per run in $OUT/summary.txt, each run's output in run_<i>.log.
#   ROS_DOMAIN_ID=<id> bash bench/repeat_node_tests.sh     (docs/reliability.md)
cd "$(dirname "$0")/.." || exit 1
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST PYTHONPATH=$PWD
PY=${PY:-/work/main/.venv/bin/python}
OUT=${OUT:-/tmp/node_tests_$$}
mkdir -p "$OUT"
FILES="test/test_planner_node.py test/test_planner_node_inputs.py test/test_mock_robot.py
  test/test_robustness.py test/test_mcap.py test/test_fuzz_entry_points.py test/test_demo.py
  test/test_options.py"
passed=0
for i in $(seq 1 "${RUNS:-10}"); do
  python3 -c 'while True: pass' & hog=$!
  start=$(date +%s)
  # shellcheck disable=SC2086
  "$PY" -m pytest -q -p no:cacheprovider $FILES > "$OUT/run_$i.log" 2>&1
  rc=$?
  kill "$hog"; wait "$hog" 2>/dev/null
  [ $rc -eq 0 ] && passed=$((passed + 1))
  echo "run $i rc=$rc $(( $(date +%s) - start )) s load $(cut -d' ' -f1 /proc/loadavg)" \
    "$(git log --oneline -1 | cut -c1-7) $(grep -E '[0-9]+ (passed|failed)' "$OUT/run_$i.log" \
    | tail -1)" >> "$OUT/summary.txt"
done
echo "passed $passed of ${RUNS:-10}" >> "$OUT/summary.txt"
[ "$passed" -eq "${RUNS:-10}" ]
