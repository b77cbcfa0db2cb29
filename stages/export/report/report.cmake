# The report's assets (three.js bundle, viewer, style) compiled into viewtour_export_lib, and the
# browser tests of report.html (headless Chromium driven over the DevTools protocol by Node.js).
# Included from stages/export/CMakeLists.txt after viewtour_export_lib is defined.
set(report_dir ${CMAKE_CURRENT_SOURCE_DIR}/report)
set(report_assets_cpp ${CMAKE_CURRENT_BINARY_DIR}/report_assets.cpp)
add_custom_command(
  OUTPUT ${report_assets_cpp}
  COMMAND ${CMAKE_COMMAND} -DDIR=${report_dir} -DOUT=${report_assets_cpp} -P ${report_dir}/embed.cmake
  DEPENDS ${report_dir}/embed.cmake ${report_dir}/three.bundle.min.js ${report_dir}/viewer.js
          ${report_dir}/report.css
  COMMENT "Embedding the report's three.js bundle, viewer and style"
  VERBATIM)
target_sources(viewtour_export_lib PRIVATE ${report_assets_cpp})

# report_browser: plans the demo scene with the real stages, then checks report.html in headless
# Chromium (console errors, sections, a non-blank WebGL canvas, a click on a waypoint).
# report_browser_catches_breakage: the same check on copies of that report broken on purpose
# must fail (it runs after report_browser and is skipped when that left no report).
# Both are skipped (exit 77) without chromium or node.
set(report_test_dir ${CMAKE_BINARY_DIR}/report_browser_test)
add_test(NAME report_browser
         COMMAND ${report_dir}/browser-test plan $<TARGET_FILE_DIR:viewtour-export>
                 ${CMAKE_SOURCE_DIR} ${report_test_dir})
set_tests_properties(report_browser PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 400)
add_test(NAME report_browser_catches_breakage
         COMMAND ${report_dir}/browser-test break ${report_test_dir})
set_tests_properties(report_browser_catches_breakage PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 400
                     DEPENDS report_browser)
