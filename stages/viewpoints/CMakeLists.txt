# Stage viewpoints (SPEC §2.2): viewtour-viewpoints and its library.
file(GLOB lib_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER lib_sources EXCLUDE REGEX "(_test|main)\\.cpp$")
add_library(viewtour_viewpoints_lib STATIC ${lib_sources})
target_link_libraries(viewtour_viewpoints_lib PUBLIC viewtour_common)
# PROJ: lat/lon homes (SPEC 2.7) into the mesh frame; without it only local homes work.
find_package(PROJ CONFIG QUIET)
if(PROJ_FOUND)
  target_link_libraries(viewtour_viewpoints_lib PRIVATE PROJ::proj)
  target_compile_definitions(viewtour_viewpoints_lib PRIVATE VIEWTOUR_HAVE_PROJ)
endif()

add_executable(viewtour-viewpoints main.cpp)
target_link_libraries(viewtour-viewpoints PRIVATE viewtour_viewpoints_lib)

add_executable(viewpoints_test viewpoints_test.cpp)
target_link_libraries(viewpoints_test PRIVATE viewtour_viewpoints_lib GTest::gtest_main)
if(PROJ_FOUND)
  target_link_libraries(viewpoints_test PRIVATE PROJ::proj)
  target_compile_definitions(viewpoints_test PRIVATE VIEWTOUR_HAVE_PROJ)
endif()
target_compile_definitions(viewpoints_test PRIVATE
  VIEWTOUR_DATASETS_DIR="${VIEWTOUR_DATASETS_DIR}"
  VIEWPOINTS_EXE="$<TARGET_FILE:viewtour-viewpoints>")
gtest_discover_tests(viewpoints_test DISCOVERY_TIMEOUT 60)
