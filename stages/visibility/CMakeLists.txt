# Stage visibility (SPEC §2.3, §3): viewtour-visibility, its library, tests and the benchmark.
file(GLOB lib_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER lib_sources EXCLUDE REGEX "(_test|main|bench_visibility|quality_report|unseen_check)\\.cpp$")
add_library(viewtour_visibility_lib STATIC ${lib_sources})
target_link_libraries(viewtour_visibility_lib PUBLIC viewtour_common PRIVATE embree)

add_executable(viewtour-visibility main.cpp)
target_link_libraries(viewtour-visibility PRIVATE viewtour_visibility_lib)

# tools/bench-visibility runs this: raw Embree occlusion throughput vs the stage's.
add_executable(bench-visibility bench_visibility.cpp)
target_link_libraries(bench-visibility PRIVATE viewtour_visibility_lib embree)

# tools/quality-coverage runs this: constrained share of all and of the open non-ground samples.
add_executable(quality-report quality_report.cpp)
target_link_libraries(quality-report PRIVATE viewtour_common)

# docs/viewpoints-visibility.md item 7: is each sample left under min_views physically hidden?
add_executable(unseen-check unseen_check.cpp)
target_link_libraries(unseen-check PRIVATE viewtour_viewpoints_lib viewtour_common)
add_executable(unseen_check_test unseen_check_test.cpp)
target_link_libraries(unseen_check_test PRIVATE viewtour_common GTest::gtest_main)
gtest_discover_tests(unseen_check_test DISCOVERY_TIMEOUT 60)

add_executable(visibility_test visibility_test.cpp)
target_link_libraries(visibility_test PRIVATE viewtour_visibility_lib GTest::gtest_main)
target_compile_definitions(visibility_test PRIVATE
  VIEWTOUR_DATASETS_DIR="${VIEWTOUR_DATASETS_DIR}"
  VISIBILITY_EXE="$<TARGET_FILE:viewtour-visibility>")
gtest_discover_tests(visibility_test DISCOVERY_TIMEOUT 60)
