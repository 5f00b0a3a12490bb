// End to end on 127.0.0.1: a short simulated flight played by StreamFlight (H.264 MPEG-TS
// through ffmpeg + NMEA over UDP, both at the flight's clock) into RunLiveSession (the
// LiveFrameSource + TelemetrySource feeding a MappingPipeline), then the session checked:
// tiles, mosaic.vrt, sync.json with t_vg near the truth, latency.json.
#include "app/live/live_session.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "app/live/flight_streamer.h"
#include "app/sim/simulate.h"
#include "core/base/input_error.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

int FreeUdpPort() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
  socklen_t len = sizeof(addr);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  ::close(fd);
  return ntohs(addr.sin_port);
}

bool HaveFfmpeg() { return std::system("ffmpeg -version > /dev/null 2>&1") == 0; }

// Two lanes and a turn at 5 frames/s, GPS 5 Hz, t_vg = -1.3 s (as app/pipeline's test).
constexpr double kTrueTvg = -1.3;
std::string SimulateShortFlight() {
  SimulateArgs args;
  args.out_dir = testing::MakeTempDir("live_flight") + "/flight";
  args.sets = {"flight.duration_s=36", "flight.lane_length_m=100", "flight.fps=5", "world.margin_m=60",
               "gps.t_vg_s=-1.3"};
  EXPECT_EQ(RunSimulate(args), 0);
  return args.out_dir;
}

TEST(Live, StreamedFlightGivesAGeoreferencedSessionWithLatencies) {
  if (!HaveFfmpeg()) GTEST_SKIP() << "the ffmpeg program is not installed (scripts/install-deps.sh)";
  const std::string flight = SimulateShortFlight();
  const std::string session = testing::MakeTempDir("live_session") + "/session";
  const int video_port = FreeUdpPort(), telemetry_port = FreeUdpPort();

  LiveRequest request;
  request.video_url = "udp://127.0.0.1:" + std::to_string(video_port);
  request.telemetry_url = "udp://127.0.0.1:" + std::to_string(telemetry_port);
  request.format = "nmea";
  request.out_dir = session;
  request.camera = flight + "/camera.yaml";
  request.max_seconds = 50;  // the bound: the stream below lasts ~18 s
  request.idle_stop_s = 2.0;

  // The streamer starts once the receivers listen (the video's UDP port is bound by the
  // reader thread when it opens; the telemetry port when RunLiveSession opens it).
  std::atomic<bool> stop{false};
  FlightStreamStats sent;
  std::thread streamer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    FlightStreamOptions o;
    o.flight = flight;
    o.video_url = request.video_url;
    o.telemetry_url = request.telemetry_url;
    o.format = "nmea";
    o.speed = 2.0;
    sent = StreamFlight(o, DefaultAppConfig(), &stop);
  });
  LiveResult r;
  try {
    r = RunLiveSession(request, DefaultAppConfig(), [](const PipelineEvent&) {}, nullptr);
  } catch (...) {
    stop = true;
    streamer.join();
    throw;
  }
  streamer.join();

  EXPECT_GT(sent.frames_sent, 100);  // of 180: a starved sender skips frames it could only send late
  EXPECT_EQ(r.stop_reason, "video idle");
  // The receiver's probe window (1 s) and the last ~3 frames held by the demuxer are never
  // delivered (docs/benchmarks.md "Live inputs"); on a loaded machine more go late.
  EXPECT_GT(r.frames_received, sent.frames_sent / 2);
  EXPECT_EQ(r.frames_received, r.frames_processed + r.frames_dropped);
  EXPECT_GT(r.fixes_pushed, 100);
  ASSERT_TRUE(r.pipeline.georeferenced) << r.pipeline.no_georeference_reason;
  // Fix times are re-based to the wall clock keeping the true t_vg; frames are stamped on
  // arrival, so the estimate is the truth minus the video's latency: never above the truth,
  // and about three frame periods below it on a quiet loopback (10 frames/s here: ~0.3 s;
  // docs/benchmarks.md "Live inputs"), more when the encoder and decoder are starved.
  const double t_vg = r.pipeline.georeference.t_vg_s;
  EXPECT_LE(t_vg, kTrueTvg + 0.05);
  EXPECT_GE(t_vg, kTrueTvg - 1.0);  // 0.55 s measured at load 22 on 2 cores
  std::printf("live test: t_vg %.3f s (true %.3f s: video latency %.0f ms), frame arrival -> pose %s\n", t_vg,
              kTrueTvg, 1e3 * (kTrueTvg - t_vg), r.frame_to_pose.BriefReport().c_str());
  // 27 on a run at load 21 at 1x, 4 at 2x at load 22 (49 frames processed): newest-frame drops.
  EXPECT_GT(r.pipeline.keyframes_in_mosaic, 0);
  EXPECT_GT(r.pipeline.tiles, 0);
  EXPECT_TRUE(fs::exists(session + "/mosaic.vrt"));
  EXPECT_TRUE(fs::exists(session + "/keyframes.csv"));
  EXPECT_TRUE(fs::exists(session + "/tiles"));

  std::ifstream sync_file(session + "/sync.json");
  ASSERT_TRUE(sync_file.good());
  const nlohmann::json sync = nlohmann::json::parse(sync_file);
  EXPECT_FALSE(sync.empty());

  std::ifstream latency_file(session + "/latency.json");
  ASSERT_TRUE(latency_file.good());
  const nlohmann::json latency = nlohmann::json::parse(latency_file);
  EXPECT_EQ(latency["frames"]["processed"].get<int64_t>(), r.frames_processed);
  const auto& tiles = latency["latency"]["keyframe_arrival_to_tiles"];
  EXPECT_GT(tiles["count"].get<int64_t>(), 0);
  // Causality, not speed: a keyframe's tiles are on disk after its pose.
  EXPECT_GE(tiles["p50_s"].get<double>(), latency["latency"]["keyframe_arrival_to_pose"]["p50_s"].get<double>());
  // Every frame processed got its pose event (the pipeline drops none of those it takes).
  EXPECT_EQ(r.frame_to_pose.count, r.frames_processed);
  EXPECT_GT(r.frames_processed, 30);
  EXPECT_GT(r.frame_to_pose.p50_s, 0.0);
}

TEST(Live, BadRequestsAreNamedBeforeAnythingRuns) {
  LiveRequest request;
  request.video_url = "udp://127.0.0.1:1";
  request.telemetry_url = "ftp://127.0.0.1:1";
  request.out_dir = testing::MakeTempDir("live_bad") + "/s";
  request.camera = "no-such-camera";
  EXPECT_THROW(RunLiveSession(request, DefaultAppConfig(), nullptr, nullptr), InputError);
  request.camera = "";
  request.telemetry_url = "";
  try {
    RunLiveSession(request, DefaultAppConfig(), nullptr, nullptr);
    ADD_FAILURE() << "no throw";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--telemetry"), std::string::npos) << e.what();
  }
}

TEST(Live, PercentilesAreNearestRank) {
  const LatencyStats s = LatencyStats::Of({0.5, 0.1, 0.2, 0.3, 0.4, 0.6, 0.7, 0.8, 0.9, 1.0});
  EXPECT_EQ(s.count, 10);
  EXPECT_DOUBLE_EQ(s.p50_s, 0.5);
  EXPECT_DOUBLE_EQ(s.p90_s, 0.9);
  EXPECT_DOUBLE_EQ(s.p95_s, 1.0);
  EXPECT_DOUBLE_EQ(s.max_s, 1.0);
  EXPECT_EQ(LatencyStats::Of({}).count, 0);
}

}  // namespace
}  // namespace orthofuse
