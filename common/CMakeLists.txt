# viewtour_common: errors, logging, options, artifact I/O, hashing, the Embree wrapper, and
# (from the optimize work) the instance and the one evaluator. Heavy headers stay in .cpp files.
file(GLOB common_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER common_sources EXCLUDE REGEX "_test\\.cpp$")
add_library(viewtour_common STATIC ${common_sources})
target_include_directories(viewtour_common PUBLIC ${CMAKE_SOURCE_DIR} ${HDF5_INCLUDE_DIRS})
find_package(Eigen3 REQUIRED)
target_link_libraries(viewtour_common PUBLIC
  spdlog::spdlog nlohmann_json::nlohmann_json TBB::tbb Eigen3::Eigen
  PRIVATE ${HDF5_C_LIBRARIES} OpenSSL::Crypto embree)
target_compile_definitions(viewtour_common PUBLIC VIEWTOUR_VERSION="${PROJECT_VERSION}")

file(GLOB common_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
if(common_tests)
  add_executable(common_test ${common_tests})
  target_link_libraries(common_test PRIVATE viewtour_common GTest::gtest_main ${HDF5_C_LIBRARIES})
  gtest_discover_tests(common_test DISCOVERY_TIMEOUT 60)
endif()
