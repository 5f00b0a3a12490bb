# Benchmarks: speed and memory, written down in docs/benchmarks.md (never timed assertions).

# orthofuse's incremental tiled multiband blender vs cv::detail::MultiBandBlender (issue 4);
# driven by scripts/bench-blender.sh.
add_executable(blender_benchmark blender_benchmark.cc)
target_link_libraries(blender_benchmark PRIVATE orthofuse_blender orthofuse_eval orthofuse_sources benchmark::benchmark
                      opencv_stitching)
orthofuse_set_warnings(blender_benchmark)

# Peak RSS of a large lawnmower survey through MosaicSession under the memory budget (issue 4);
# driven by scripts/bench-survey.sh.
add_executable(survey_benchmark survey_benchmark.cc)
target_link_libraries(survey_benchmark PRIVATE orthofuse_sim orthofuse_blender)
orthofuse_set_warnings(survey_benchmark)

# Loopback latency of the live inputs: video through ffmpeg + LiveVideoSource, telemetry
# through UdpTelemetrySender + TelemetrySource (issue 20); driven by scripts/bench-live-inputs.sh.
add_executable(live_inputs_benchmark live_inputs_benchmark.cc)
target_link_libraries(live_inputs_benchmark PRIVATE orthofuse_gps_sync)
orthofuse_set_warnings(live_inputs_benchmark)
