# satloc._sim: pybind11 binding of the simulator's renderer (core module satloc::sim),
# used by scripts/simulate. Built into the devel space's Python package folder so that
# it imports as satloc._sim next to the catkin-generated package shim.
# catkin has already found Python3 (interpreter only), which makes pybind11 take the
# FindPython3 path; that path needs the Development.Module component for python3_add_library.
find_package(Python3 COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG)
if(pybind11_FOUND)
  pybind11_add_module(_sim ${PROJECT_SOURCE_DIR}/src/python/sim_module.cpp)
  target_link_libraries(_sim PRIVATE satloc_core)
  target_compile_options(_sim PRIVATE ${SATLOC_WARNINGS})
  set_target_properties(_sim PROPERTIES
    LIBRARY_OUTPUT_DIRECTORY ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_PYTHON_DESTINATION})
  install(TARGETS _sim LIBRARY DESTINATION ${CATKIN_PACKAGE_PYTHON_DESTINATION})
else()
  message(WARNING "satloc: pybind11 not found (Debian package pybind11-dev); the simulator is not built")
endif()

# The simulator's per-point loops (ground and object textures, sky, exposure) vectorize only when
# floating-point operations may be evaluated speculatively (they never trap here) and
# sqrt need not set errno; neither option changes a computed value.
set_source_files_properties(${PROJECT_SOURCE_DIR}/src/core/sim/ground.cpp
  ${PROJECT_SOURCE_DIR}/src/core/sim/renderer.cpp ${PROJECT_SOURCE_DIR}/src/core/sim/render_queues.cpp
  ${PROJECT_SOURCE_DIR}/src/core/sim/primitives.cpp PROPERTIES
  COMPILE_OPTIONS "-fno-trapping-math;-fno-math-errno")

# The renderer on this machine's vector units (AVX2 where the CPU has it): 9 % less CPU a
# stereo pair on a 2-core EPYC (0.197-0.202 against 0.220-0.223 s, paper_2km, same session).
# Two flags keep it safe. -ffp-contract=off forbids fused multiply-adds, so the images are bit
# for bit those of a portable build (paper_2km pairs 100 and 900 hash the same). And Eigen's
# fixed-size objects keep the 16-byte alignment of the rest of satloc_core, which shares them
# (the simulator has no dynamic-size Eigen objects; capping EIGEN_MAX_ALIGN_BYTES instead cost
# 25 %). Only for builds that run where they are built, so it is an opt-in: tools/build.sh (the
# repository's own build) turns it on; a package built for other machines leaves it off.
option(SATLOC_NATIVE_SIM "Compile the simulator for the building machine's CPU (-march=native)" OFF)
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-march=native SATLOC_HAVE_MARCH_NATIVE)
if(SATLOC_NATIVE_SIM AND SATLOC_HAVE_MARCH_NATIVE)
  file(GLOB satloc_sim_sources ${PROJECT_SOURCE_DIR}/src/core/sim/*.cpp)
  set_property(SOURCE ${satloc_sim_sources} APPEND PROPERTY COMPILE_OPTIONS
    -march=native -ffp-contract=off -DEIGEN_MAX_STATIC_ALIGN_BYTES=16)
endif()
