# Frame sources (video, frame folder, photo folder, NPU dataset), image metadata (exiv2), and the
# live inputs: LiveVideoSource / LiveFrameSource (streams, V4L2) and FfmpegVideoStreamer (issue 20).
orthofuse_add_library(
  NAME orthofuse_sources
  SRCS exif_camera.cc frame_folder_source.cc frame_source.cc frame_source_options.cc image_metadata.cc npu_dataset.cc
       live_video_source.cc photo_folder_source.cc video_container.cc video_source.cc video_streamer.cc
  PUBLIC_LINK orthofuse_geometry ${OpenCV_LIBS} Threads::Threads
  PRIVATE_LINK exiv2lib PkgConfig::LIBAV
)
orthofuse_add_test(NAME core/sources/frame_source_options SRCS frame_source_options_test.cc LINK orthofuse_sources)
orthofuse_add_test(NAME core/sources/frame_folder_source SRCS frame_folder_source_test.cc LINK orthofuse_sources)
orthofuse_add_test(NAME core/sources/video_source SRCS video_source_test.cc LINK orthofuse_sources)
orthofuse_add_test(NAME core/sources/video_container SRCS video_container_test.cc LINK orthofuse_sources)
orthofuse_add_test(NAME core/sources/photo_folder_source SRCS photo_folder_source_test.cc
                   LINK orthofuse_sources exiv2lib)
orthofuse_add_test(NAME core/sources/exif_camera SRCS exif_camera_test.cc LINK orthofuse_sources)
orthofuse_add_test(NAME core/sources/npu_dataset SRCS npu_dataset_test.cc LINK orthofuse_sources)
orthofuse_add_test(NAME core/sources/frame_source SRCS frame_source_test.cc LINK orthofuse_sources)
orthofuse_add_test(NAME core/sources/live_video_source SRCS live_video_source_test.cc LINK orthofuse_sources
                   TIMEOUT 120)
