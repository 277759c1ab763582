#!/usr/bin/env bash
# Runs the three test tiers (gtest for the core, rostest for the nodes, pytest for the
# tools) on the workspace that tools/build.sh made, and sums them up. Exits non-zero on
# any failure, and on a test file that produced no result.
set -uo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
ws=$repo/build/ws
results=$ws/build/test_results/satloc
set +u
# shellcheck disable=SC1091
source "$repo/build/env.sh"
set -u
jobs=${JOBS:-$(nproc)}
log=$repo/build/test.log
: >"$log"

# The real public data (../shared/data, or SATLOC_SHARED_DATA) is part of the test
# suite: without it, the tests that read it would only skip, so stop here instead.
shared=${SATLOC_SHARED_DATA:-$repo/../shared/data}
if [ ! -d "$shared" ] && [ -z "${SATLOC_ALLOW_MISSING_DATA:-}" ]; then
  echo "satloc test: the shared test data folder $shared is missing; set SATLOC_SHARED_DATA" \
       "(or SATLOC_ALLOW_MISSING_DATA=1 to run without the tests that read it)" >&2
  exit 1
fi
export SATLOC_STRICT_TESTS=1  # a test that would skip for want of a built part fails
# Every tier (and the rostests' launch files) reads the data from here.
[ -d "$shared" ] && export SATLOC_SHARED_DATA=$(cd "$shared" && pwd)

rm -rf "$results"
echo "satloc test: building the tests and fixtures"
if ! catkin_make -C "$ws" -j"$jobs" tests >>"$log" 2>&1; then
  grep -E "error|Error" -A3 "$log" | head -60 >&2
  echo "satloc test: building the tests FAILED; the full log is $log" >&2
  exit 1
fi

if [ -x "$repo/tools/evo_venv.sh" ] && "$repo/tools/evo_venv.sh" >>"$log" 2>&1; then
  export SATLOC_EVO_VENV=$repo/build/venv-evo
else
  echo "satloc test: the evo venv could not be made (see $log); its cross-check will fail" >&2
  export SATLOC_EVO_VENV=$repo/build/venv-evo
fi

echo "satloc test: gtest"
make -C "$ws/build" -j"$jobs" run_tests_satloc_gtest >>"$log" 2>&1
echo "satloc test: rostest"
make -C "$ws/build" -j"$jobs" run_tests_satloc_rostest >>"$log" 2>&1
echo "satloc test: pytest"
mkdir -p "$results"
(cd "$repo" && /usr/bin/python3 -m pytest test/python -q -p no:cacheprovider \
   --junitxml="$results/pytest-python.xml") >>"$log" 2>&1

expect=()
for f in "$repo"/test/core/test_*.cpp "$repo"/test/ros/test_*.cpp; do expect+=("gtest-$(basename "${f%.cpp}").xml"); done
rostests=$(ls "$repo"/test/ros/*.test 2>/dev/null | wc -l)
echo
"$repo/tools/test_summary.py" "$results" --expect "${expect[@]}" --rostests "$rostests"
status=$?
[ $status -eq 0 ] || echo "satloc test: FAILED; details in $log and $results" >&2
exit $status
