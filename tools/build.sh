#!/usr/bin/env bash
# Builds satloc in a catkin workspace under build/ws whose src/satloc links back to this
# repository, and writes build/env.sh, the environment for running and testing it.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
ws=$repo/build/ws
mkdir -p "$ws/src" "$repo/build/ros_home"
# src/satloc is a folder of links to the repository's top-level entries, not one link to
# the repository: that would make a loop (build/ws/src/satloc/build/...) that rosrun's
# and rospack's crawlers walk into.
pkg=$ws/src/satloc
[ -L "$pkg" ] && rm "$pkg"
mkdir -p "$pkg"
find "$pkg" -maxdepth 1 -type l ! -exec test -e {} \; -delete
for entry in "$repo"/* "$repo"/.ci; do
  name=$(basename "$entry")
  case "$name" in build|data|results|devel|install|logs) continue ;; esac
  [ -e "$pkg/$name" ] || ln -s "$entry" "$pkg/$name"
done

cat > "$repo/build/env.sh" <<ENV
# satloc environment, written by 'make build'. Source it: . build/env.sh
if [ -f /opt/ros/noetic/setup.bash ]; then . /opt/ros/noetic/setup.bash; fi
export PYENV_VERSION=system                  # python3 -> /usr/bin/python3, which sees rospy
export ROS_HOME=$repo/build/ros_home         # logs stay in the build tree
export ROSCONSOLE_STDOUT_LINE_BUFFERED=1     # keep roscpp output when stdout is a pipe
export PYTHONUNBUFFERED=1
export SATLOC_REPO=$repo
if [ -f $ws/devel/setup.bash ]; then . $ws/devel/setup.bash; fi
ENV

set +u  # the ROS setup scripts read unset variables
# shellcheck disable=SC1091
source "$repo/build/env.sh"
set -u
jobs=${JOBS:-$(nproc)}
log=$repo/build/catkin_make.log
# This build runs where it is built and is the one make test checks: warnings are errors and
# the simulator is compiled for this CPU (both off in a user's own workspace, CMakeLists.txt).
python=/usr/bin/python3
[ -x "$python" ] || python=$(command -v python3)
if ! catkin_make -C "$ws" -j"$jobs" \
      -DPYTHON_EXECUTABLE="$python" -DPython3_EXECUTABLE="$python" \
      -DCMAKE_BUILD_TYPE=Release -DSATLOC_WERROR="${SATLOC_WERROR:-ON}" \
      -DSATLOC_NATIVE_SIM="${SATLOC_NATIVE_SIM:-ON}" "$@" >"$log" 2>&1; then
  grep -E "error|Error|CMake Error" -A3 "$log" | head -60 >&2
  echo "satloc build: FAILED; the full log is $log" >&2
  exit 1
fi
echo "satloc build: ok (log: $log)"
