# The runner `viewtour` (links viewtour_common for hashing, errors and logging only: it runs the
# stages as processes) and its tests.
file(GLOB runner_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/runner/*.cpp)
list(FILTER runner_sources EXCLUDE REGEX "(_test|main)\\.cpp$")
add_library(viewtour_runner_lib STATIC ${runner_sources})
target_link_libraries(viewtour_runner_lib PUBLIC viewtour_common yaml-cpp ${HDF5_C_LIBRARIES}
                      Threads::Threads)
add_executable(viewtour runner/main.cpp)
target_link_libraries(viewtour PRIVATE viewtour_runner_lib)

add_executable(runner_test runner/runner_test.cpp)
target_link_libraries(runner_test PRIVATE GTest::gtest_main)
add_dependencies(runner_test viewtour)
target_compile_definitions(runner_test PRIVATE
  VIEWTOUR_EXE="$<TARGET_FILE:viewtour>"
  VIEWTOUR_BIN_DIR="$<TARGET_FILE_DIR:viewtour>"
  VIEWTOUR_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  FAKE_STAGE_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/runner/testdata/fake_stage.sh")
gtest_discover_tests(runner_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)


# make-city, the issue-15 test city (tools/city, docs/city.md).
add_subdirectory(city)
