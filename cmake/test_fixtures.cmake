# Test fixtures made from the real public data in ../shared/data (never copied into
# the repository): SATLOC_SHARED_DATA can point elsewhere, from CMake or the
# environment. The fixtures are generated into the build tree by the package's own
# tools, so building them is itself a test of those tools.
# tools/build.sh links the repository's entries one by one into build/ws/src/satloc, so
# the real source folder is the one of the (linked) CMakeLists.txt, not PROJECT_SOURCE_DIR.
get_filename_component(_satloc_real_lists ${PROJECT_SOURCE_DIR}/CMakeLists.txt REALPATH)
get_filename_component(_satloc_real_source ${_satloc_real_lists} DIRECTORY)
if(DEFINED ENV{SATLOC_SHARED_DATA})
  set(_satloc_shared_default $ENV{SATLOC_SHARED_DATA})
else()
  get_filename_component(_satloc_shared_default ${_satloc_real_source}/../shared/data ABSOLUTE)
endif()
set(SATLOC_SHARED_DATA ${_satloc_shared_default} CACHE PATH "Folder of the shared real test data")
if(NOT EXISTS "${SATLOC_SHARED_DATA}" AND EXISTS "${_satloc_shared_default}")
  set(SATLOC_SHARED_DATA ${_satloc_shared_default} CACHE PATH "Folder of the shared real test data" FORCE)
endif()
if(NOT EXISTS "${SATLOC_SHARED_DATA}")
  message(WARNING "satloc: no shared test data at ${SATLOC_SHARED_DATA}; set SATLOC_SHARED_DATA. "
                  "The tests that read it will fail under 'make test'.")
endif()
set(SATLOC_FIXTURES ${CMAKE_BINARY_DIR}/satloc_fixtures)

# The devel space comes first on PYTHONPATH: it holds the compiled simulator (satloc._sim)
# next to catkin's package shim, which also finds the sources.
add_custom_target(satloc_test_fixtures
  COMMAND ${CMAKE_COMMAND} -E env
          PYTHONPATH=${CATKIN_DEVEL_PREFIX}/${CATKIN_GLOBAL_PYTHON_DESTINATION}:${_satloc_real_source}/src
          /usr/bin/python3 ${_satloc_real_source}/test/make_fixtures.py
          --shared ${SATLOC_SHARED_DATA} --out ${SATLOC_FIXTURES}
  COMMENT "satloc: test fixtures from ${SATLOC_SHARED_DATA}"
  VERBATIM)
if(TARGET tests)
  add_dependencies(tests satloc_test_fixtures)
endif()
if(TARGET _sim)
  add_dependencies(satloc_test_fixtures _sim)
endif()
