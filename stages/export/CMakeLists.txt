# Stage export (SPEC §4): flight plans for ground stations, geo-reference through PROJ, a 3D
# scene and a self-contained HTML report. Needs PROJ and libzip; the tests also use tinyxml2.
find_package(PROJ CONFIG QUIET)
# libzip's CMake config refers to tools Debian does not ship (zipcmp): use pkg-config.
pkg_check_modules(LIBZIP QUIET IMPORTED_TARGET libzip)
find_package(tinyxml2 CONFIG QUIET)
if(NOT PROJ_FOUND OR NOT LIBZIP_FOUND)
  message(WARNING "viewtour-export skipped: PROJ or libzip not found (run tools/install-deps)")
  return()
endif()

file(GLOB lib_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER lib_sources EXCLUDE REGEX "(_test|main)\\.cpp$")
add_library(viewtour_export_lib STATIC ${lib_sources})
target_include_directories(viewtour_export_lib PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(viewtour_export_lib PUBLIC viewtour_common PRIVATE PROJ::proj PkgConfig::LIBZIP)
include(${CMAKE_CURRENT_SOURCE_DIR}/report/report.cmake)  # report.html's assets and browser tests

add_executable(viewtour-export main.cpp)
target_link_libraries(viewtour-export PRIVATE viewtour_export_lib)

if(tinyxml2_FOUND AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/export_test.cpp)
  add_executable(export_test export_test.cpp)
  target_link_libraries(export_test PRIVATE viewtour_export_lib GTest::gtest_main PROJ::proj
                        PkgConfig::LIBZIP tinyxml2::tinyxml2)
  target_compile_definitions(export_test PRIVATE
    VIEWTOUR_DATASETS_DIR="${VIEWTOUR_DATASETS_DIR}"
    VIEWTOUR_EXPORT_EXE="$<TARGET_FILE:viewtour-export>"
    VIEWTOUR_EXPORT_TESTDATA="${CMAKE_CURRENT_SOURCE_DIR}/testdata"
    VIEWTOUR_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(export_test viewtour-export)
  gtest_discover_tests(export_test DISCOVERY_TIMEOUT 60)
endif()
