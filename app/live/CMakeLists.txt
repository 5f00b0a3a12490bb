# Live mapping (issue 20): a flight played as a live drone (`stream`), and the live driver
# (`live`) that feeds a MappingPipeline from a live video + telemetry source.
orthofuse_add_library(
  NAME orthofuse_live
  SRCS flight_streamer.cc live_session.cc
  PUBLIC_LINK orthofuse_pipeline
  PRIVATE_LINK nlohmann_json::nlohmann_json
)
orthofuse_add_test(NAME app/live/stream SRCS stream_test.cc LINK orthofuse_live TIMEOUT 120)
# stream -> live on 127.0.0.1: a 36 s simulated flight (180 frames) streamed at 2x. 174 s
# measured on 2 cores at load 22 (68 s of it simulating the flight); the bound is 400 s.
orthofuse_add_test(NAME app/live/live SRCS live_test.cc LINK orthofuse_live orthofuse_sim nlohmann_json::nlohmann_json
                   TIMEOUT 400)
