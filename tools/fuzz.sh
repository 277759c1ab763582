#!/usr/bin/env bash
# make fuzz: builds the fuzzing harnesses of test/fuzz (libFuzzer for the C++ parsers,
# atheris for the Python ones), runs each target for FUZZ_SECONDS seconds, one at a time
# under nice, and writes results/fuzz/fuzz.json (per target: executions, seconds,
# coverage, crashes) and a summary line. Not part of make test or CI: the regression
# inputs it leads to (test/fuzz/regressions/) are replayed there instead.
#
# Usage: tools/fuzz.sh [TARGET...]     (default: all; see test/fuzz/README.md)
#   FUZZ_SECONDS=N  seconds per target (default 60); FUZZ_SECONDS_<target>=N for one target
#   SATLOC_SHARED_DATA=DIR  the real data the seeds come from (default ../shared/data)
# Installs what it needs itself: clang-14 and libclang-rt-14-dev (apt), atheris (a venv
# with --system-site-packages under build/venv-fuzz).
# Exits 1 if a target found a crash (its input is in build/fuzz/crashes/<target>/).
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
seconds=${FUZZ_SECONDS:-60}
cxx_targets=(map_bundle cloud_msg image_msg)
py_targets=(roads_geojson roads_osm mapbundle_yaml world_yaml)
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=("${cxx_targets[@]}" "${py_targets[@]}")
out=$repo/build/fuzz
shared=${SATLOC_SHARED_DATA:-$repo/../shared/data}
venv=$repo/build/venv-fuzz
mkdir -p "$out/bin" "$out/logs" "$out/tmp" "$repo/results/fuzz"

as_root() {
  if [ "$(id -u)" -eq 0 ]; then "$@"
  elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then sudo "$@"
  else echo "satloc fuzz: '$*' needs root" >&2; exit 1; fi
}

install_tools() {
  if ! command -v clang++-14 >/dev/null ||
     [ ! -f /usr/lib/llvm-14/lib/clang/14.0.6/lib/linux/libclang_rt.fuzzer-x86_64.a ]; then
    echo "satloc fuzz: installing clang-14 and libclang-rt-14-dev"
    as_root apt-get install -y --no-install-recommends clang-14 libclang-rt-14-dev >"$out/logs/apt.log" 2>&1 ||
      { echo "satloc fuzz: apt-get failed, see $out/logs/apt.log" >&2; exit 1; }
  fi
  if ! "$venv/bin/python" -c 'import atheris' 2>/dev/null; then
    echo "satloc fuzz: creating $venv with atheris"
    /usr/bin/python3 -m venv --system-site-packages "$venv"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check "atheris>=3,<4" \
      >"$out/logs/pip.log" 2>&1 || { echo "satloc fuzz: pip install atheris failed, see $out/logs/pip.log" >&2; exit 1; }
  fi
}

# The sources each C++ harness is linked with: the parser's own files, built with the
# sanitizers (the system libraries, GDAL, yaml-cpp, cv_bridge, are not instrumented).
sources_of() {
  case $1 in
    map_bundle) echo src/core/maps/map_bundle.cpp src/core/maps/raster_io.cpp src/core/geo/*.cpp ;;
    cloud_msg) echo src/ros/common/cloud_msg.cpp ;;
    image_msg) echo src/ros/common/image_msg.cpp ;;
  esac
}

build_cxx() {
  local t=$1 bin=$out/bin/fuzz_$1
  # shellcheck disable=SC2046
  local srcs=(test/fuzz/fuzz_$t.cpp $(sources_of "$t"))
  local newer
  newer=$(cd "$repo" && find "${srcs[@]}" test/fuzz/fuzz_inputs.h include -newer "$bin" 2>/dev/null | head -1 || true)
  if [ -x "$bin" ] && [ -z "$newer" ]; then return; fi
  echo "satloc fuzz: building $bin"
  # shellcheck disable=SC2046
  (cd "$repo" && nice -n 10 clang++-14 -std=c++17 -g -O1 -fno-omit-frame-pointer \
     -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
     -Iinclude -Itest/fuzz -isystem /usr/include/eigen3 -isystem /usr/include/gdal \
     $(pkg-config --cflags opencv4) "${srcs[@]}" -o "$bin" \
     -lyaml-cpp -lgdal -lGeographicLib -lcv_bridge -lrostime -lroscpp_serialization \
     $(pkg-config --libs opencv4)) >"$out/logs/build_$t.log" 2>&1 ||
    { tail -30 "$out/logs/build_$t.log" >&2; echo "satloc fuzz: building $t failed" >&2; exit 1; }
}

# Runs one target; its corpus grows in build/fuzz/corpus/<t> (kept between runs).
run_target() {
  local t=$1 log=$out/logs/run_$1.log
  local corpus=$out/corpus/$t crashes=$out/crashes/$t
  mkdir -p "$corpus" "$crashes"
  local cmd
  if [[ " ${cxx_targets[*]} " == *" $t "* ]]; then
    cmd=("$out/bin/fuzz_$t")
  else
    cmd=("$venv/bin/python" "$repo/test/fuzz/fuzz_python.py" "$t")
  fi
  local extra=()
  case $t in  # dictionaries of the formats' tokens and keys
    map_bundle|mapbundle_yaml|world_yaml) extra=(-dict="$repo/test/fuzz/yaml.dict") ;;
    roads_geojson) extra=(-dict="$repo/test/fuzz/json.dict") ;;
    roads_osm) extra=(-dict="$repo/test/fuzz/osm.dict") ;;
  esac
  local var=FUZZ_SECONDS_$t
  local secs=${!var:-$seconds}
  echo "satloc fuzz: $t for $secs s"
  local start end
  start=$(date +%s)
  # -timeout: 10 s on one input is a hang; -rss_limit_mb: 2 GB is an out-of-memory.
  TMPDIR=$out/tmp PYTHONPATH=$repo/src:${PYTHONPATH:-} \
  ASAN_OPTIONS=detect_leaks=0:allocator_may_return_null=1 UBSAN_OPTIONS=print_stacktrace=1 \
    nice -n 10 "${cmd[@]}" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 \
      -max_len=65536 -print_final_stats=1 -artifact_prefix="$crashes/" "${extra[@]}" \
      "$corpus" "$out/seeds/$t" >"$log" 2>&1 || true
  end=$(date +%s)
  echo "$t $((end - start))" >>"$out/logs/durations"
}

install_tools
rm -rf "$out/seeds" "$out/tmp"/*
: >"$out/logs/durations"
/usr/bin/python3 "$repo/test/fuzz/make_seeds.py" --shared "$shared" --out "$out/seeds"
for t in "${targets[@]}"; do
  if [[ " ${cxx_targets[*]} " == *" $t "* ]]; then build_cxx "$t"
  elif [[ " ${py_targets[*]} " != *" $t "* ]]; then
    echo "satloc fuzz: unknown target '$t' (known: ${cxx_targets[*]} ${py_targets[*]})" >&2; exit 2
  fi
done
for t in "${targets[@]}"; do
  rm -f "$out/crashes/$t"/* 2>/dev/null || true
  run_target "$t"
done
/usr/bin/python3 "$repo/tools/fuzz_summary.py" --logs "$out/logs" --crashes "$out/crashes" \
  --out "$repo/results/fuzz/fuzz.json" "${targets[@]}"
