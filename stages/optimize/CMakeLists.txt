# Stage optimize: the GA, the greedy baseline, and (from the exact engineer's mip*/bound* files)
# the CBC model. Every .cpp here except main.cpp and tests goes into the library.
pkg_check_modules(CBC REQUIRED IMPORTED_TARGET cbc)
file(GLOB lib_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER lib_sources EXCLUDE REGEX "(_test|main)\\.cpp$")
add_library(viewtour_optimize_lib STATIC ${lib_sources})
target_link_libraries(viewtour_optimize_lib PUBLIC viewtour_common PkgConfig::CBC)

add_executable(viewtour-optimize main.cpp)
target_link_libraries(viewtour-optimize PRIVATE viewtour_optimize_lib)

file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
if(test_sources)
  add_executable(optimize_test ${test_sources})
  target_link_libraries(optimize_test PRIVATE viewtour_optimize_lib GTest::gtest_main)
  target_compile_definitions(optimize_test PRIVATE
    VIEWTOUR_OPTIMIZE_EXE="$<TARGET_FILE:viewtour-optimize>"
    VIEWTOUR_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
    VIEWTOUR_OPTIMIZE_TESTDATA="${CMAKE_CURRENT_SOURCE_DIR}/testdata")
  gtest_discover_tests(optimize_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endif()

# Measuring tool (issue 15): re-optimizes a solution's tour alone for a long time; times the tour
# search on synthetic tours (tools/bench-tour).
add_executable(viewtour-tour-reopt tour_reopt_main.cpp)
target_link_libraries(viewtour-tour-reopt PRIVATE viewtour_optimize_lib)
