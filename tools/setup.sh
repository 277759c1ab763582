#!/usr/bin/env bash
# Installs what satloc needs and is missing. Idempotent, silent when nothing is missing,
# never asks a question.
#  - ROS Noetic under /opt/ros/noetic: rosdep, with the keys of package.xml.
#  - Debian 12: one apt line (the ROS 1 that Debian packages, under /usr).
#  - Anywhere else: a message listing what is needed, and exit 1.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)

debian_packages=(
  build-essential cmake catkin rosbash ros-base-dev python3-rospy python3-rosbag
  python3-roslaunch python3-rostest python3-rosunit librostest-dev libgtest-dev
  libroscpp-dev libopencv-dev libpcl-dev libeigen3-dev libcv-bridge-dev python3-cv-bridge
  libimage-transport-dev libmessage-filters-dev libtf2-ros-dev python3-tf2-ros
  libtf2-eigen-dev libtf2-geometry-msgs-dev libpcl-conversions-dev libsensor-msgs-dev
  libnav-msgs-dev libgeometry-msgs-dev libstereo-msgs-dev libvisualization-msgs-dev
  libstd-srvs-dev python3-std-srvs librosbag-dev
  python3-sensor-msgs python3-nav-msgs python3-geometry-msgs python3-stereo-msgs
  python3-std-msgs python3-diagnostic-msgs python3-rosgraph-msgs python3-tf2-msgs libtf2-msgs-dev
  python3-numpy python3-yaml python3-matplotlib python3-tqdm python3-opencv python3-pytest python3-distributed
  python3-venv rviz libgl1-mesa-dri xvfb xauth imagemagick
  libgdal-dev libpng-dev python3-gdal libgeographiclib-dev libyaml-cpp-dev libosmium2-dev python3-pyosmium
  pybind11-dev libnodeletlib-dev libdiagnostic-updater-dev
  libdynamic-reconfigure-config-init-mutex-dev python3-dynamic-reconfigure
  ros-stereo-image-proc libstereo-image-proc-dev libimage-proc-dev
)

as_root() {
  if [ "$(id -u)" -eq 0 ]; then "$@"
  elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then sudo "$@"
  else
    echo "satloc setup: '$*' needs root; run it as root or with sudo, then retry." >&2
    exit 1
  fi
}

if [ -f /opt/ros/noetic/setup.bash ]; then
  # shellcheck disable=SC1091
  source /opt/ros/noetic/setup.bash
  if ! command -v rosdep >/dev/null; then
    echo "satloc setup: ROS Noetic found but rosdep is missing: apt install python3-rosdep" >&2
    exit 1
  fi
  [ -d /etc/ros/rosdep/sources.list.d ] || as_root rosdep init >/dev/null
  [ -d "${ROS_HOME:-$HOME/.ros}/rosdep/sources.cache" ] || rosdep update >/dev/null
  if ! rosdep check --from-paths "$repo" --ignore-src -q >/dev/null 2>&1; then
    rosdep install --from-paths "$repo" --ignore-src -y -r -q
  fi
  # Python modules whose rosdep key a rosdep database may lack: Ubuntu's package directly.
  extra=()
  python3 -c 'import osmium' 2>/dev/null || extra+=(python3-pyosmium)
  python3 -c 'import distributed' 2>/dev/null || extra+=(python3-distributed)
  if [ ${#extra[@]} -gt 0 ]; then
    echo "satloc setup: installing ${extra[*]}"
    export DEBIAN_FRONTEND=noninteractive
    as_root apt-get install -y -q --no-install-recommends "${extra[@]}" >/dev/null
  fi
  exit 0
fi

if grep -q '^VERSION_CODENAME=bookworm' /etc/os-release 2>/dev/null; then
  missing=()
  status=$(dpkg-query -W -f='${Package} ${db:Status-Abbrev}\n' "${debian_packages[@]}" 2>/dev/null || true)
  for p in "${debian_packages[@]}"; do
    grep -q "^$p ii" <<<"$status" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && exit 0
  echo "satloc setup: installing ${#missing[@]} Debian packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  as_root apt-get update -q >/dev/null
  as_root apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
  echo "satloc setup: done"
  exit 0
fi

cat >&2 <<MSG
satloc setup: this is neither Debian 12 nor a machine with ROS Noetic in /opt/ros/noetic.
Install ROS 1 (roscpp, rospy, rosbag, rostest, cv_bridge, tf2_ros, image_transport,
message_filters, stereo_image_proc, nodelet, dynamic_reconfigure, diagnostic_updater,
rviz) and these libraries: OpenCV 4, PCL, Eigen 3, GDAL (C++ and Python), GeographicLib,
yaml-cpp, libosmium and pyosmium, pybind11, GoogleTest; and the Python modules numpy,
yaml, matplotlib, tqdm, cv2, pytest. Debian 12's package names are:
  ${debian_packages[*]}
MSG
exit 1
