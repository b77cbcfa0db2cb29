# make-city (issue 15, docs/city.md): the >= 10 km^2 test city built from datasets/.
add_library(viewtour_city_lib STATIC city.cpp)
target_link_libraries(viewtour_city_lib PUBLIC viewtour_common)
add_executable(make-city make_city_main.cpp)
target_link_libraries(make-city PRIVATE viewtour_city_lib)
target_compile_definitions(make-city PRIVATE VIEWTOUR_DATASETS_DIR="${CMAKE_SOURCE_DIR}/datasets")

add_executable(city_test city_test.cpp)
target_link_libraries(city_test PRIVATE viewtour_city_lib GTest::gtest_main)
add_dependencies(city_test make-city viewtour-surface)
target_compile_definitions(city_test PRIVATE
  VIEWTOUR_DATASETS_DIR="${CMAKE_SOURCE_DIR}/datasets"
  MAKE_CITY_EXE="$<TARGET_FILE:make-city>"
  SURFACE_EXE="$<TARGET_FILE:viewtour-surface>")
gtest_discover_tests(city_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
