# Tests that cross stages (docs/DEVELOPING.md, "Tests"): the real datasets in datasets/, the real
# stages as processes end to end, the runner with them, the Slurm test, and the clean-clone
# check. Unit tests of one stage stay beside its code.
file(GLOB cross_stage_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(cross_stage_test ${cross_stage_tests})
# datasets_test.cpp loads the meshes with the surface stage's library, unseen_reason_test.cpp uses the
# viewpoints stage's ground model; the others run processes.
target_link_libraries(cross_stage_test PRIVATE viewtour_surface_lib viewtour_viewpoints_lib GTest::gtest_main)
target_compile_definitions(cross_stage_test PRIVATE
  VIEWTOUR_DATASETS_DIR="${VIEWTOUR_DATASETS_DIR}"
  VIEWTOUR_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  VIEWTOUR_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}"
  VIEWTOUR_EXE="$<TARGET_FILE:viewtour>")
set(cross_stage_exes viewtour viewtour-surface viewtour-viewpoints viewtour-visibility
    viewtour-graph viewtour-optimize)
if(TARGET viewtour-export)
  list(APPEND cross_stage_exes viewtour-export)
endif()
add_dependencies(cross_stage_test ${cross_stage_exes})
gtest_discover_tests(cross_stage_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# The runner against a real one-node Slurm (skipped, exit 77, when slurm/munge are absent or
# when not root: tools/install-deps --with-test-extras installs them).
add_test(NAME runner_slurm COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm-test $<TARGET_FILE:viewtour>)
set_tests_properties(runner_slurm PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 RUN_SERIAL TRUE)
# ... with optimize decomposed into regions: an array of region tasks + a merge job (also
# skipped while viewtour-optimize has no --region_task).
add_test(NAME runner_slurm_regions
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm-test-regions $<TARGET_FILE:viewtour>)
set_tests_properties(runner_slurm_regions PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600 RUN_SERIAL TRUE)

# A clone with nothing beside it carries its data and configures on its own (a few seconds).
add_test(NAME clean_clone COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/clean_clone_test ${CMAKE_SOURCE_DIR})
set_tests_properties(clean_clone PROPERTIES TIMEOUT 300)
