# The evaluator: trajectory errors (ATE, RPE, absolute), the mosaic metrics against a truth
# raster, plots, `eval` / `eval-suite`. Reads rasters through GDAL (private).
orthofuse_add_library(
  NAME orthofuse_eval
  SRCS eval_command.cc plot.cc raster_eval.cc raster_eval_metrics.cc trajectory_eval.cc
  PUBLIC_LINK orthofuse_blender orthofuse_gps_sync
  PRIVATE_LINK GDAL::GDAL nlohmann_json::nlohmann_json
)
orthofuse_add_test(NAME app/eval/trajectory_eval SRCS trajectory_eval_test.cc LINK orthofuse_eval)
orthofuse_add_test(NAME app/eval/raster_eval SRCS raster_eval_test.cc
  LINK orthofuse_eval orthofuse_sim GDAL::GDAL TIMEOUT 600)
orthofuse_add_test(NAME app/eval/eval_command SRCS eval_command_test.cc LINK orthofuse_eval orthofuse_sim)
