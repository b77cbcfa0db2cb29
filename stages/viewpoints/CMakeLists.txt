# Stage viewpoints (SPEC §2.2): viewtour-viewpoints and its library.
file(GLOB lib_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER lib_sources EXCLUDE REGEX "(_test|main)\\.cpp$")
add_library(viewtour_viewpoints_lib STATIC ${lib_sources})
target_link_libraries(viewtour_viewpoints_lib PUBLIC viewtour_common)

add_executable(viewtour-viewpoints main.cpp)
target_link_libraries(viewtour-viewpoints PRIVATE viewtour_viewpoints_lib)

add_executable(viewpoints_test viewpoints_test.cpp)
target_link_libraries(viewpoints_test PRIVATE viewtour_viewpoints_lib GTest::gtest_main)
target_compile_definitions(viewpoints_test PRIVATE
  VIEWPOINTS_EXE="$<TARGET_FILE:viewtour-viewpoints>")
gtest_discover_tests(viewpoints_test DISCOVERY_TIMEOUT 60)
