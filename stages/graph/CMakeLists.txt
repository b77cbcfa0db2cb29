# Stage graph (SPEC §2.4): viewtour-graph and its library.
file(GLOB lib_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER lib_sources EXCLUDE REGEX "(_test|main|bench_fixture)\\.cpp$")
add_library(viewtour_graph_lib STATIC ${lib_sources})
target_link_libraries(viewtour_graph_lib PUBLIC viewtour_common)

add_executable(viewtour-graph main.cpp)
target_link_libraries(viewtour-graph PRIVATE viewtour_graph_lib)

# A stand-in for viewtour-surface, used by tools/bench-graph only when that stage is not built.
add_executable(graph-bench-surface bench_fixture.cpp)
target_link_libraries(graph-bench-surface PRIVATE viewtour_common)

file(GLOB graph_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
if(graph_tests)
  add_executable(graph_test ${graph_tests})
  target_link_libraries(graph_test PRIVATE viewtour_graph_lib GTest::gtest_main)
  target_compile_definitions(graph_test PRIVATE
    VIEWTOUR_GRAPH_EXE="$<TARGET_FILE:viewtour-graph>")
  add_dependencies(graph_test viewtour-graph)
  gtest_discover_tests(graph_test DISCOVERY_TIMEOUT 60)
endif()
