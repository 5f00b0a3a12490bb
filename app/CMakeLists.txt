# The `orthofuse` executable: the command line over the libraries below. No test links it
# (app/cli runs the built binary); the libraries have their own tests.
add_subdirectory(sim)
add_subdirectory(eval)
add_subdirectory(pipeline)
add_subdirectory(live)

add_executable(orthofuse
  config_command.cc console_events.cc gps_synth_command.cc info_command.cc listen_command.cc live_command.cc
  main.cc run_command.cc slam_command.cc stream_command.cc)
target_link_libraries(orthofuse PRIVATE orthofuse_live orthofuse_pipeline orthofuse_sim orthofuse_eval orthofuse_render
                      CLI11::CLI11)
orthofuse_set_warnings(orthofuse)

orthofuse_add_test(NAME app/cli SRCS cli_test.cc LINK orthofuse_base)
if(ORTHOFUSE_BUILD_TESTS)
  set_tests_properties(app/cli PROPERTIES ENVIRONMENT
    "ORTHOFUSE_SOURCE_DIR=${PROJECT_SOURCE_DIR};ORTHOFUSE_BIN=$<TARGET_FILE:orthofuse>")
endif()
