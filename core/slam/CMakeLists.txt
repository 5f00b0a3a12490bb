# The monocular feature SLAM (ORB, matching, two-view initialisation, bundle adjustment,
# tracking, local mapping) and the photo aligner. internal/ holds the headers only this
# library's own files may include (cmake/CheckPrivateHeaders.cmake enforces it).
orthofuse_add_library(
  NAME orthofuse_slam
  SRCS bundle_adjuster.cc feature_matcher.cc local_mapper.cc orb_extractor.cc photo_aligner.cc
       position_prior.cc slam_map.cc slam_system.cc slam_tracking.cc two_view_initializer.cc
  PUBLIC_LINK orthofuse_sources Ceres::ceres
)
orthofuse_add_test(NAME core/slam/orb_extractor SRCS orb_extractor_test.cc LINK orthofuse_slam)
orthofuse_add_test(NAME core/slam/feature_matcher SRCS feature_matcher_test.cc LINK orthofuse_slam)
orthofuse_add_test(NAME core/slam/two_view_initializer SRCS two_view_initializer_test.cc LINK orthofuse_slam)
orthofuse_add_test(NAME core/slam/photo_aligner SRCS photo_aligner_test.cc LINK orthofuse_slam)
orthofuse_add_test(NAME core/slam/bundle_adjuster SRCS bundle_adjuster_test.cc LINK orthofuse_slam)
orthofuse_add_test(NAME core/slam/bundle_adjuster_cost SRCS bundle_adjuster_cost_test.cc LINK orthofuse_slam)
orthofuse_add_test(NAME core/slam/bundle_adjuster_abort SRCS bundle_adjuster_abort_test.cc LINK orthofuse_slam)
orthofuse_add_test(NAME core/slam/slam_map SRCS slam_map_test.cc LINK orthofuse_slam)
