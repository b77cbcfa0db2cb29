# Stage surface (SPEC §2.1): viewtour-surface and its library (tinyxml2 + zlib: CityGML). CGAL stays in
# polygon_triangulation.cpp, mesh_cleaning.cpp and poisson_sampling.cpp; Embree in
# enclosed_samples.cpp.
find_package(CGAL REQUIRED)
find_package(assimp REQUIRED)
find_package(tinyxml2 CONFIG REQUIRED)
find_package(ZLIB REQUIRED)

file(GLOB lib_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER lib_sources EXCLUDE REGEX "(_test|main)\\.cpp$")
add_library(viewtour_surface_lib STATIC ${lib_sources})
target_link_libraries(viewtour_surface_lib PUBLIC viewtour_common PRIVATE CGAL::CGAL assimp::assimp embree TBB::tbb
                      tinyxml2::tinyxml2 ZLIB::ZLIB)

add_executable(viewtour-surface main.cpp)
target_link_libraries(viewtour-surface PRIVATE viewtour_surface_lib)

# Issue 13 tools: reconstruction-like test meshes, and the geometric ground tags against labels.
add_executable(reconstruct-like reconstruct_like_main.cpp)
target_link_libraries(reconstruct-like PRIVATE viewtour_surface_lib)
add_executable(ground-check ground_check_main.cpp)
target_link_libraries(ground-check PRIVATE viewtour_surface_lib)

file(GLOB surface_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
if(surface_tests)
  add_executable(surface_test ${surface_tests})
  target_link_libraries(surface_test PRIVATE viewtour_surface_lib GTest::gtest_main)
  target_compile_definitions(surface_test PRIVATE
    VIEWTOUR_DEMO_DIR="${CMAKE_SOURCE_DIR}/datasets/demo"
    SURFACE_EXE="$<TARGET_FILE:viewtour-surface>")
  add_dependencies(surface_test viewtour-surface)
  gtest_discover_tests(surface_test DISCOVERY_TIMEOUT 60)
endif()
