orthofuse_add_library(
  NAME orthofuse_core
  SRCS
    bundle_adjuster.cc
    camera.cc
    camera_io.cc
    config.cc
    feature_matcher.cc
    frame_folder_source.cc
    ground_plane.cc
    height_grid.cc
    frame_source.cc
    frame_source_options.cc
    image_metadata.cc
    input_error.cc
    lattice.cc
    live_video_source.cc
    npu_dataset.cc
    orb_extractor.cc
    photo_aligner.cc
    photo_folder_source.cc
    position_prior.cc
    rigid3.cc
    sim3.cc
    local_mapper.cc
    slam_map.cc
    slam_system.cc
    slam_tracking.cc
    text.cc
    time.cc
    trajectory_eval.cc
    two_view_initializer.cc
    video_source.cc
    video_streamer.cc
  PUBLIC_LINK
    Eigen3::Eigen
    ${OpenCV_LIBS}
    yaml-cpp
    glog::glog
    Ceres::ceres
  PRIVATE_LINK
    exiv2lib
)

orthofuse_add_test(NAME core/time SRCS time_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/config SRCS config_test.cc LINK orthofuse_core)

# Geometry and cameras.
orthofuse_add_test(NAME core/rigid3 SRCS rigid3_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/sim3 SRCS sim3_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/camera SRCS camera_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/camera_io SRCS camera_io_test.cc LINK orthofuse_core)

# Frame sources.
orthofuse_add_test(NAME core/frame_source_options SRCS frame_source_options_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/frame_folder_source SRCS frame_folder_source_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/video_source SRCS video_source_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/live_video_source SRCS live_video_source_test.cc LINK orthofuse_core TIMEOUT 120)
orthofuse_add_test(NAME core/photo_folder_source SRCS photo_folder_source_test.cc LINK orthofuse_core exiv2lib)
orthofuse_add_test(NAME core/npu_dataset SRCS npu_dataset_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/frame_source SRCS frame_source_test.cc LINK orthofuse_core)

# Feature SLAM front end.
orthofuse_add_test(NAME core/orb_extractor SRCS orb_extractor_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/feature_matcher SRCS feature_matcher_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/two_view_initializer SRCS two_view_initializer_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/photo_aligner SRCS photo_aligner_test.cc LINK orthofuse_core)

# Evaluation against simulated ground truth.
orthofuse_add_test(NAME core/trajectory_eval SRCS trajectory_eval_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/ground_plane SRCS ground_plane_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/height_grid SRCS height_grid_test.cc LINK orthofuse_core)

# Feature SLAM.
orthofuse_add_test(NAME core/bundle_adjuster SRCS bundle_adjuster_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/bundle_adjuster_cost SRCS bundle_adjuster_cost_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/bundle_adjuster_abort SRCS bundle_adjuster_abort_test.cc LINK orthofuse_core)
orthofuse_add_test(NAME core/slam_map SRCS slam_map_test.cc LINK orthofuse_core)
