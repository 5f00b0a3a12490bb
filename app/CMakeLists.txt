# The `orthofuse` executable: subcommands, configuration, wiring of stages.
orthofuse_add_library(
  NAME orthofuse_app
  SRCS
    app_config.cc
    config_command.cc
    eval_command.cc
    flight_streamer.cc
    footprint_coverage.cc
    gps_synth_command.cc
    info_command.cc
    input_summary.cc
    listen_command.cc
    map_command.cc
    plot.cc
    run_command.cc
    session_files.cc
    sim_flight.cc
    sim_gps.cc
    sim_imaging.cc
    sim_relief.cc
    sim_scenario.cc
    sim_truth.cc
    simulate_command.cc
    slam_command.cc
    stream_command.cc
  PUBLIC_LINK
    orthofuse_render
)
target_compile_definitions(orthofuse_app PRIVATE
  ORTHOFUSE_SOURCE_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")

add_executable(orthofuse main.cc)
target_link_libraries(orthofuse PRIVATE orthofuse_app CLI11::CLI11)
orthofuse_set_warnings(orthofuse)

orthofuse_add_test(NAME app/app_config SRCS app_config_test.cc LINK orthofuse_app)
orthofuse_add_test(NAME app/footprint_coverage SRCS footprint_coverage_test.cc LINK orthofuse_app)
orthofuse_add_test(NAME app/cli SRCS cli_test.cc LINK orthofuse_app)
if(ORTHOFUSE_BUILD_TESTS)
  set_tests_properties(app/cli PROPERTIES ENVIRONMENT
    "ORTHOFUSE_SOURCE_DIR=${PROJECT_SOURCE_DIR};ORTHOFUSE_BIN=$<TARGET_FILE:orthofuse>")
endif()
orthofuse_add_test(NAME app/simulate SRCS simulate_test.cc LINK orthofuse_app)
orthofuse_add_test(NAME app/map SRCS map_test.cc LINK orthofuse_app)
orthofuse_add_test(NAME app/eval_command SRCS eval_command_test.cc LINK orthofuse_app)
orthofuse_add_test(NAME app/slam SRCS slam_test.cc LINK orthofuse_app TIMEOUT 600)
orthofuse_add_test(NAME app/run SRCS run_test.cc LINK orthofuse_app TIMEOUT 600)
orthofuse_add_test(NAME app/stream SRCS stream_test.cc LINK orthofuse_app TIMEOUT 120)
