cmake_minimum_required(VERSION 3.16)
project(satloc)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
# Warnings as errors in satloc's own code: on in the repository's own build (tools/build.sh,
# which make test runs), off for a user who builds the package in a workspace of their own,
# where another compiler's new warning must not stop the build.
option(SATLOC_WERROR "Treat warnings in satloc's own code as errors" OFF)

set(SATLOC_ROS_DEPS roscpp nodelet std_msgs std_srvs sensor_msgs nav_msgs geometry_msgs
  stereo_msgs cv_bridge image_transport message_filters tf2 tf2_ros tf2_eigen tf2_geometry_msgs
  diagnostic_msgs diagnostic_updater rosbag tf2_msgs dynamic_reconfigure)
find_package(catkin REQUIRED COMPONENTS ${SATLOC_ROS_DEPS})
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs calib3d features2d video)
find_package(Eigen3 REQUIRED)
find_package(GDAL REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(PNG REQUIRED)
# The nodelets' PLUGINLIB_EXPORT_CLASS. Noetic's (catkin) pluginlib gives its headers through
# pluginlib_INCLUDE_DIRS; Debian 12 packages the ament pluginlib, whose headers come through its
# CMake target pluginlib::pluginlib only.
find_package(pluginlib REQUIRED)
# GeographicLib ships a Find module outside CMake's default path on Debian and Ubuntu.
find_path(GeographicLib_INCLUDE_DIR GeographicLib/LocalCartesian.hpp REQUIRED)
find_library(GeographicLib_LIBRARY NAMES GeographicLib Geographic REQUIRED)

catkin_python_setup()
# The nodes' run-time parameters (<Node>Config.h in the devel space).
generate_dynamic_reconfigure_options(cfg/PfLocalizer.cfg cfg/StereoDepth.cfg cfg/TopviewBuilder.cfg
  cfg/VisualOdometry.cfg)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES satloc_core
  CATKIN_DEPENDS ${SATLOC_ROS_DEPS}
)

set(SATLOC_WARNINGS -Wall -Wextra)
if(SATLOC_WERROR)
  list(APPEND SATLOC_WARNINGS -Werror)
endif()

# ---------------------------------------------------------------------------
# satloc_core: the ROS-free library. Every module lives in src/core/<module>/ with its
# headers in include/satloc/<module>/; it links OpenCV, Eigen, GDAL, yaml-cpp and
# GeographicLib but never roscpp. Sources are globbed per module so that adding a
# module needs no edit here.
file(GLOB_RECURSE SATLOC_CORE_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/core/*.cpp)
set(SATLOC_SKIP_MODULES "" CACHE STRING
  "Core modules (folders of src/core) to leave out, with their gtests; for development only")
foreach(module ${SATLOC_SKIP_MODULES})
  list(FILTER SATLOC_CORE_SOURCES EXCLUDE REGEX "/src/core/${module}/")
endforeach()
add_library(satloc_core ${SATLOC_CORE_SOURCES})
target_include_directories(satloc_core PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_include_directories(satloc_core SYSTEM PUBLIC
  ${OpenCV_INCLUDE_DIRS} ${GeographicLib_INCLUDE_DIR} ${YAML_CPP_INCLUDE_DIR})
target_link_libraries(satloc_core PUBLIC
  ${OpenCV_LIBS} Eigen3::Eigen GDAL::GDAL PNG::PNG ${YAML_CPP_LIBRARIES} ${GeographicLib_LIBRARY})
target_compile_options(satloc_core PRIVATE ${SATLOC_WARNINGS})
# The SGM kernels pass 32-byte vectors between inlined functions of their AVX2 and baseline
# copies (src/core/stereo/sgm_kernels.h); GCC's warning that such a call would change the
# ABI does not apply to calls that never cross the copies.
set_source_files_properties(src/core/stereo/sgm_kernels_base.cpp src/core/stereo/sgm_kernels_avx2.cpp
  PROPERTIES COMPILE_OPTIONS -Wno-psabi)

# ---------------------------------------------------------------------------
# ROS layer: one class per node in src/ros/<node>.cpp (a library, so that a nodelet can
# wrap it), and a tiny main() in src/ros/<node>_node.cpp.
# Pieces shared by the nodes' ROS layers (parameter readers, message conversions).
file(GLOB SATLOC_ROS_COMMON_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/ros/common/*.cpp)
add_library(satloc_ros ${SATLOC_ROS_COMMON_SOURCES})
target_include_directories(satloc_ros SYSTEM PUBLIC ${catkin_INCLUDE_DIRS})
target_link_libraries(satloc_ros PUBLIC satloc_core ${catkin_LIBRARIES})
target_compile_options(satloc_ros PRIVATE ${SATLOC_WARNINGS})
install(TARGETS satloc_ros
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})

# A node that also runs as a nodelet adds src/ros/<node>_nodelet.cpp to its library and
# lists it in nodelet_plugins.xml.
function(satloc_add_node name)
  set(sources src/ros/${name}.cpp)
  if(EXISTS ${PROJECT_SOURCE_DIR}/src/ros/${name}_output.cpp)  # its publishers and files, when split off
    list(APPEND sources src/ros/${name}_output.cpp)
  endif()
  if(EXISTS ${PROJECT_SOURCE_DIR}/src/ros/${name}_nodelet.cpp)
    list(APPEND sources src/ros/${name}_nodelet.cpp)
  endif()
  add_library(satloc_${name} ${sources})
  target_include_directories(satloc_${name} SYSTEM PUBLIC ${catkin_INCLUDE_DIRS})
  # The dynamic_reconfigure headers (cfg/*.cfg) are generated into the devel space.
  add_dependencies(satloc_${name} ${PROJECT_NAME}_gencfg)
  target_include_directories(satloc_${name} PRIVATE ${CATKIN_DEVEL_PREFIX}/${CATKIN_GLOBAL_INCLUDE_DESTINATION})
  target_link_libraries(satloc_${name} PUBLIC satloc_ros satloc_core ${catkin_LIBRARIES})
  target_compile_options(satloc_${name} PRIVATE ${SATLOC_WARNINGS})
  if(EXISTS ${PROJECT_SOURCE_DIR}/src/ros/${name}_nodelet.cpp)
    target_include_directories(satloc_${name} SYSTEM PUBLIC ${pluginlib_INCLUDE_DIRS})
    if(TARGET pluginlib::pluginlib)
      target_link_libraries(satloc_${name} PUBLIC pluginlib::pluginlib)
    endif()
  endif()
  add_executable(${name} src/ros/${name}_node.cpp)
  target_link_libraries(${name} satloc_${name})
  target_compile_options(${name} PRIVATE ${SATLOC_WARNINGS})
  install(TARGETS satloc_${name} ${name}
    ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
endfunction()

satloc_add_node(map_server)
satloc_add_node(visual_odometry)
satloc_add_node(stereo_depth)
satloc_add_node(topview_builder)
satloc_add_node(pf_localizer)
satloc_add_node(cloud_mapper)
# build_map (DESIGN §5): the offline cloud + overlay of a dataset, a C++ tool reading the bag.
add_executable(build_map src/ros/build_map_tool.cpp)
target_link_libraries(build_map satloc_ros)
target_compile_options(build_map PRIVATE ${SATLOC_WARNINGS})
install(TARGETS build_map RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
# Benchmark programs (DESIGN §9): plain core programs, run by bench/<name>.sh.
function(satloc_add_bench target source)
  add_executable(${target} ${source})
  target_link_libraries(${target} satloc_core)
  target_compile_options(${target} PRIVATE ${SATLOC_WARNINGS})
  install(TARGETS ${target} RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
endfunction()
satloc_add_bench(satloc_bench_stereo bench/stereo_bench.cpp)     # SGBM against MR-SGBM (stereo.json)
satloc_add_bench(satloc_bench_topview bench/topview_bench.cpp)   # point cloud vs homography (topview.json)
satloc_add_bench(satloc_vo_replay bench/vo_replay.cpp)           # offline VO on extracted pairs (vo.json checks)
satloc_add_bench(satloc_bench_pf bench/pf_bench.cpp)             # one PF frame on a 2 km map (pf.json)
satloc_add_bench(satloc_pf_replay bench/pf_replay.cpp)          # the PF on recorded inputs (tuning, ablations)
target_link_libraries(satloc_pf_replay satloc_ros)
install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

# Python bindings of the core, where a tool needs them (the simulator).
include(${PROJECT_SOURCE_DIR}/cmake/sim.cmake OPTIONAL)

# ---------------------------------------------------------------------------
# Install
install(TARGETS satloc_core
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/satloc/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
# launch files, the nodes' YAML and rviz/satloc.rviz
install(DIRECTORY launch config rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
file(GLOB SATLOC_SCRIPTS ${PROJECT_SOURCE_DIR}/scripts/*)
catkin_install_python(PROGRAMS ${SATLOC_SCRIPTS} DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# ---------------------------------------------------------------------------
# Tests: gtest for the core (test/core/test_*.cpp), rostest for the nodes
# (test/ros/*.test). The Python tools' tests (test/python) run under pytest from
# tools/run_tests.sh, which also sums up the three tiers.
if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  include(cmake/test_fixtures.cmake)
  if(TARGET GTest::gtest_main)
    set(SATLOC_GTEST_MAIN GTest::gtest_main)
  else()
    set(SATLOC_GTEST_MAIN gtest_main)
  endif()
  file(GLOB SATLOC_CORE_TESTS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/test/core/test_*.cpp)
  foreach(module ${SATLOC_SKIP_MODULES})
    list(FILTER SATLOC_CORE_TESTS EXCLUDE REGEX "/test_${module}[^/]*$")
  endforeach()
  foreach(test_source ${SATLOC_CORE_TESTS})
    get_filename_component(test_name ${test_source} NAME_WE)
    catkin_add_gtest(${test_name} ${test_source}
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    target_link_libraries(${test_name} satloc_core ${SATLOC_GTEST_MAIN})
    target_compile_options(${test_name} PRIVATE ${SATLOC_WARNINGS})
    target_compile_definitions(${test_name} PRIVATE
      SATLOC_SHARED_DATA="${SATLOC_SHARED_DATA}"
      SATLOC_FIXTURES="${SATLOC_FIXTURES}")
    add_dependencies(${test_name} satloc_test_fixtures)
  endforeach()
  # The fuzzing harnesses' regression inputs (test/fuzz), replayed through the harnesses'
  # entry points; the message converters need the ROS message types, hence satloc_ros.
  catkin_add_gtest(test_fuzz_regressions test/ros/test_fuzz_regressions.cpp
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  target_include_directories(test_fuzz_regressions PRIVATE ${PROJECT_SOURCE_DIR}/test/fuzz)
  target_link_libraries(test_fuzz_regressions satloc_ros satloc_core ${SATLOC_GTEST_MAIN})
  target_compile_options(test_fuzz_regressions PRIVATE ${SATLOC_WARNINGS})
  target_compile_definitions(test_fuzz_regressions PRIVATE
    SATLOC_SHARED_DATA="${SATLOC_SHARED_DATA}" SATLOC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  file(GLOB SATLOC_ROS_TESTS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/test/ros/*.test)
  foreach(rostest_file ${SATLOC_ROS_TESTS})
    add_rostest(${rostest_file} ARGS fixtures:=${SATLOC_FIXTURES}
      DEPENDENCIES satloc_test_fixtures)
  endforeach()
endif()
