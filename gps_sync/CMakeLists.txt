# GPS fixes, their readers and writers, and the GPS-video time sync + georeference. Links
# the SLAM only for BundleAdjustmentExtension (the GPS term in local BA).
orthofuse_add_library(
  NAME orthofuse_gps_sync
  SRCS
    csv_gps_reader.cc
    exif_gps_reader.cc
    gps_alignment_extension.cc
    gps_fix.cc
    gps_log.cc
    gps_reader_options.cc
    gpmf_reader.cc
    gps_reader_util.cc
    gps_track.cc
    gps_writers.cc
    gpx_reader.cc
    mavlink.cc
    mavlink_gps.cc
    nmea_reader.cc
    offset_search.cc
    nmea_sentence.cc
    nmea_stream.cc
    srt_reader.cc
    sync_json.cc
    telemetry_decoder.cc
    telemetry_gpsd.cc
    telemetry_links.cc
    telemetry_sender.cc
    telemetry_source.cc
    time_sync.cc
    time_sync_coarse.cc
    time_sync_estimate.cc
    video_telemetry.cc
    time_sync_explain.cc
  PUBLIC_LINK
    orthofuse_slam
    Ceres::ceres
    Threads::Threads
  PRIVATE_LINK
    PkgConfig::TINYXML2
    PkgConfig::LIBAV
    nlohmann_json::nlohmann_json
    # gpsd's client library: the gpsd:// telemetry source (telemetry_gpsd.cc).
    PkgConfig::LIBGPS
)

orthofuse_add_test(NAME gps_sync/gps_reader_options SRCS gps_reader_options_test.cc
                   LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/csv_gps_reader SRCS csv_gps_reader_test.cc
                   LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/nmea_reader SRCS nmea_reader_test.cc LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/srt_reader SRCS srt_reader_test.cc LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/gpx_reader SRCS gpx_reader_test.cc LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/exif_gps_reader SRCS exif_gps_reader_test.cc
                   LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/gps_log SRCS gps_log_test.cc LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/time_sync SRCS time_sync_test.cc time_sync_testing.cc LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/time_sync_publish SRCS time_sync_publish_test.cc time_sync_testing.cc
                   LINK orthofuse_gps_sync nlohmann_json::nlohmann_json)
orthofuse_add_test(NAME gps_sync/time_sync_coarse SRCS time_sync_coarse_test.cc time_sync_testing.cc
                   LINK orthofuse_gps_sync nlohmann_json::nlohmann_json)
orthofuse_add_test(NAME gps_sync/gps_track SRCS gps_track_test.cc LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/gps_alignment_extension SRCS gps_alignment_extension_test.cc
                   LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/gpmf_reader SRCS gpmf_reader_test.cc LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/video_telemetry SRCS video_telemetry_test.cc
                   LINK orthofuse_gps_sync PkgConfig::LIBAV)

# Live telemetry (issue 20): codecs, the stream parsers, and the sources/sender on 127.0.0.1.
orthofuse_add_test(NAME gps_sync/mavlink SRCS mavlink_test.cc LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/nmea_stream SRCS nmea_stream_test.cc LINK orthofuse_gps_sync)
orthofuse_add_test(NAME gps_sync/telemetry_source SRCS telemetry_source_test.cc
                   LINK orthofuse_gps_sync TIMEOUT 60)
orthofuse_add_test(NAME gps_sync/telemetry_sender SRCS telemetry_sender_test.cc
                   LINK orthofuse_gps_sync TIMEOUT 60)
