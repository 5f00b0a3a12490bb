# The `orthofuse` executable: the command line over the libraries below. No test links it
# (app/cli runs the built binary); the libraries have their own tests.
add_subdirectory(sim)
add_subdirectory(eval)
add_subdirectory(report)
add_subdirectory(pipeline)
add_subdirectory(live)

add_executable(orthofuse
  config_command.cc console_events.cc gps_synth_command.cc info_command.cc listen_command.cc live_command.cc
  main.cc merge_command.cc render_command.cc report_command.cc run_command.cc slam_command.cc stream_command.cc
  view_events.cc)
target_link_libraries(orthofuse PRIVATE orthofuse_live orthofuse_pipeline orthofuse_report orthofuse_sim orthofuse_eval orthofuse_render
                      CLI11::CLI11)
orthofuse_set_warnings(orthofuse)

orthofuse_add_test(NAME app/cli SRCS cli_test.cc LINK orthofuse_base)
if(ORTHOFUSE_BUILD_TESTS)
  set_tests_properties(app/cli PROPERTIES ENVIRONMENT
    "ORTHOFUSE_SOURCE_DIR=${PROJECT_SOURCE_DIR};ORTHOFUSE_BIN=$<TARGET_FILE:orthofuse>")
endif()
# `orthofuse render` / `view` as a user runs them: the built binary (links orthofuse_render
# for its test session writer, never the executable).
orthofuse_add_test(NAME app/render SRCS render_test.cc LINK orthofuse_render)
if(ORTHOFUSE_BUILD_TESTS)
  set_tests_properties(app/render PROPERTIES ENVIRONMENT
    "ORTHOFUSE_SOURCE_DIR=${PROJECT_SOURCE_DIR};ORTHOFUSE_BIN=$<TARGET_FILE:orthofuse>")
endif()
# The adapter from pipeline events to a MapScene (a live window's feed): compiled into the
# executable and into its test, which links pipeline + render (+ sim for a tiny real run).
orthofuse_add_test(NAME app/view_events SRCS view_events.cc view_events_test.cc
                   LINK orthofuse_pipeline orthofuse_render orthofuse_sim TIMEOUT 600)
# The cluster scripts (issue 24): the local pipeline always (three short simulated flights,
# parallel tile ranges, finish, a second pass that redoes nothing); the one-node Slurm cluster
# where slurm-wlm and munge are installed (skipped otherwise).
if(ORTHOFUSE_BUILD_TESTS)
  add_test(NAME scripts/slurm-local COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/slurm/test-slurm.sh --local-only)
  add_test(NAME scripts/slurm COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/slurm/test-slurm.sh)
  set_tests_properties(scripts/slurm-local scripts/slurm PROPERTIES
    ENVIRONMENT "ORTHOFUSE_BIN=$<TARGET_FILE:orthofuse>" SKIP_RETURN_CODE 77 TIMEOUT 1800 RUN_SERIAL TRUE)
endif()
