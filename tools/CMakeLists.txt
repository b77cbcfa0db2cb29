# The runner `viewtour` (links viewtour_common for hashing, errors and logging only: it runs the
# stages as processes) and its tests.
file(GLOB runner_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/runner/*.cpp)
list(FILTER runner_sources EXCLUDE REGEX "(_test|main)\\.cpp$")
add_library(viewtour_runner_lib STATIC ${runner_sources})
target_link_libraries(viewtour_runner_lib PUBLIC viewtour_common yaml-cpp ${HDF5_C_LIBRARIES}
                      Threads::Threads)
add_executable(viewtour runner/main.cpp)
target_link_libraries(viewtour PRIVATE viewtour_runner_lib)
