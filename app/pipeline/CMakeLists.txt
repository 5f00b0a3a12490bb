# The mapping pipeline: the seam every front end (run, live, a window, a report) drives.
# Push-based input (frames, GPS fixes), events out, the session folder written.
orthofuse_add_library(
  NAME orthofuse_pipeline
  SRCS app_config.cc flight_replay.cc footprint_coverage.cc input_summary.cc known_poses.cc mapping_pipeline.cc session_record.cc
       mapping_pipeline_photos.cc mosaic_backend.cc mosaic_backend_policy.cc pipeline_options.cc session_files.cc
  PUBLIC_LINK orthofuse_blender orthofuse_gps_sync
  # known_poses (`map`) reads a simulated flight's truth poses and scores the alignment of
  # neighbouring keyframes with the evaluator's readers and metrics.
  PRIVATE_LINK orthofuse_eval nlohmann_json::nlohmann_json
)

orthofuse_add_test(NAME app/pipeline/app_config SRCS app_config_test.cc LINK orthofuse_pipeline)
orthofuse_add_test(NAME app/pipeline/footprint_coverage SRCS footprint_coverage_test.cc LINK orthofuse_pipeline)
orthofuse_add_test(NAME app/pipeline/mapping_pipeline SRCS mapping_pipeline_test.cc
                   LINK orthofuse_pipeline orthofuse_sim nlohmann_json::nlohmann_json TIMEOUT 600)
orthofuse_add_test(NAME app/pipeline/known_poses SRCS known_poses_test.cc LINK orthofuse_pipeline orthofuse_sim orthofuse_eval)
orthofuse_add_test(NAME app/pipeline/run SRCS run_test.cc LINK orthofuse_pipeline orthofuse_sim orthofuse_eval TIMEOUT 600)
