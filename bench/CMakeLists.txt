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
