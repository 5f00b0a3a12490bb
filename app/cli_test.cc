// Runs the built `orthofuse` binary as a user would and checks what it prints and returns.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "tests/testing.h"

namespace orthofuse {
namespace {

struct CliRun {
  int status;
  std::string out;  // stdout and stderr together
};

CliRun Orthofuse(const std::string& args) {
  const char* bin = std::getenv("ORTHOFUSE_BIN");
  EXPECT_NE(bin, nullptr) << "ORTHOFUSE_BIN is set by CTest";
  const std::string cmd = std::string(bin ? bin : "orthofuse") + " " + args + " 2>&1";
  CliRun run{-1, ""};
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return run;
  std::array<char, 4096> buf{};
  while (fgets(buf.data(), buf.size(), pipe) != nullptr) run.out += buf.data();
  const int status = pclose(pipe);
  run.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

bool Has(const CliRun& r, const std::string& text) { return r.out.find(text) != std::string::npos; }

TEST(Cli, HelpListsSubcommands) {
  const CliRun r = Orthofuse("--help");
  EXPECT_EQ(r.status, 0);
  for (const char* cmd : {"info", "config", "simulate", "eval", "stream", "listen"}) EXPECT_TRUE(Has(r, cmd)) << cmd;
}

TEST(Cli, BadInputIsOneLineAndExitTwo) {
  CliRun r = Orthofuse("info /nonexistent/flight");
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.out, "orthofuse: error: /nonexistent/flight: no such file or folder\n");
  const std::string dir = testing::MakeTempDir("cli");
  const std::string bad = testing::WriteFile(dir + "/bad.yaml", "frames:\n  stide: 2\n");
  r = Orthofuse("--config " + bad + " info " + dir);
  EXPECT_EQ(r.status, 2);
  EXPECT_TRUE(Has(r, "bad.yaml:2: unknown key 'frames.stide'")) << r.out;
  const std::string gps = testing::WriteFile(dir + "/gps.csv", "time,lat,lon,alt\nx,1,2,3\n");
  r = Orthofuse("info " + gps);
  EXPECT_EQ(r.status, 2);
  EXPECT_TRUE(Has(r, "gps.csv")) << r.out;
}

TEST(Cli, LiveInputCommandsRejectBadInputInOneLine) {
  const std::string dir = testing::MakeTempDir("cli_live");
  CliRun r = Orthofuse("stream " + dir + "/none --telemetry \"\"");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_TRUE(Has(r, "orthofuse: error: " + dir + "/none")) << r.out;
  r = Orthofuse("listen --telemetry ftp://127.0.0.1:1");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_TRUE(Has(r, "unknown scheme 'ftp'")) << r.out;
  r = Orthofuse("listen");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_TRUE(Has(r, "give --video URL and/or --telemetry URL")) << r.out;
  // Telemetry only, for one second, on a port nobody sends to: runs, reports, exits 1.
  r = Orthofuse("listen --telemetry udp://127.0.0.1:0 --seconds 1");
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_TRUE(Has(r, "0 fixes")) << r.out;
}

// A two-second simulated flight, made once for the tests that need a valid input.
const std::string& TinyFlight() {
  static const std::string flight = [] {
    const std::string dir = testing::MakeTempDir("cli_flight") + "/flight";
    const CliRun r = Orthofuse("simulate --out " + dir +
                               " --set flight.duration_s=2 --set flight.fps=5 --set world.margin_m=30");
    EXPECT_EQ(r.status, 0) << r.out;
    return dir;
  }();
  return flight;
}

TEST(Cli, ExitCodesSayWhoseFaultItIs) {
  // A CLI usage error is bad input (2), with CLI11's message.
  CliRun r = Orthofuse("run --no-such-option");
  EXPECT_EQ(r.status, 2) << r.out;
  r = Orthofuse("run " + TinyFlight() + " --out /tmp/x --max-frames 0");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_TRUE(Has(r, "--max-frames")) << r.out;
  // A folder that cannot be created is the machine's failure (3), not the input's.
  r = Orthofuse("run " + TinyFlight() + " --out /proc/orthofuse-cannot-write-here");
  EXPECT_EQ(r.status, 3) << r.out;
  EXPECT_TRUE(Has(r, "/proc/orthofuse-cannot-write-here")) << r.out;
}

TEST(Cli, EveryInputCommandTakesCamera) {
  // An unknown profile is named, whichever command is given it.
  for (const char* cmd : {"info", "run", "map", "slam"}) {
    const std::string out = testing::MakeTempDir("cli_camera") + "/out";
    const CliRun r = Orthofuse(std::string(cmd) + " " + TinyFlight() + " --camera no-such-camera" +
                               (std::string(cmd) == "info" ? "" : " --out " + out));
    EXPECT_EQ(r.status, 2) << cmd << "\n" << r.out;
    EXPECT_TRUE(Has(r, "no-such-camera")) << cmd << "\n" << r.out;
  }
}

TEST(Cli, ConfigChecksDefaultYaml) {
  const std::string src = std::getenv("ORTHOFUSE_SOURCE_DIR");
  const CliRun r = Orthofuse("config " + src + "/config/default.yaml");
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(Has(r, "default.yaml: valid")) << r.out;
}

TEST(Cli, InfoOnPhantom3Village) {
  ORTHOFUSE_REQUIRE_DATA(data);
  const CliRun r = Orthofuse("info " + data + "/phantom3-village");
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(Has(r, "NPU Drone-Map dataset")) << r.out;
  EXPECT_TRUE(Has(r, "frames:       406, 960x540 px")) << r.out;
  EXPECT_TRUE(Has(r, "1455008966.000000000 .. 1455009631.680000000")) << r.out;
  EXPECT_TRUE(Has(r, "pinhole 960x540, fx 610.00 fy 610.00, cx 480.00 cy 270.00 (config.cfg)")) << r.out;
  EXPECT_TRUE(Has(r, "UTM zone 49N (EPSG:32649)")) << r.out;
}

TEST(Cli, InfoOnBrightonPhotos) {
  ORTHOFUSE_REQUIRE_DATA(data);
  const CliRun r = Orthofuse("info " + data + "/brighton-beach/images");
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(Has(r, "photo folder")) << r.out;
  EXPECT_TRUE(Has(r, "frames:       18, 2000x1125 px")) << r.out;
  EXPECT_TRUE(Has(r, "fixes:      18")) << r.out;
  EXPECT_TRUE(Has(r, "dji_fc300s_2000x1125.yaml")) << r.out;
  EXPECT_TRUE(Has(r, "UTM zone 15N (EPSG:32615)")) << r.out;
}

// Every SRT sample: its fix count (or its error) as the reader tests establish them.
TEST(Cli, InfoOnEverySrtSample) {
  ORTHOFUSE_REQUIRE_DATA(data);
  const std::pair<const char*, const char*> expected[] = {
      {"broken_empty.SRT", "error:      "},      {"broken_empty2.SRT", "error:      "},
      {"broken_incomplete.SRT", "fixes:      19,"}, {"broken_incomplete2.SRT", "fixes:      4,"},
      {"m2zoom.SRT", "fixes:      7113,"},     {"mavic_2_style.SRT", "fixes:      463,"},
      {"mavic_2pro_new.SRT", "fixes:      8952,"}, {"mavic_air.SRT", "error:      "},
      {"mavic_mini.SRT", "fixes:      117,"},    {"mavic_pro.SRT", "fixes:      463,"},
      {"mavic_pro_buggy.SRT", "fixes:      527,"}, {"old_format.SRT", "fixes:      463,"},
      {"p4_rtk.SRT", "fixes:      55,"},        {"p4p_sample.SRT", "fixes:      5,"}};
  for (const auto& [file, text] : expected) {
    const CliRun r = Orthofuse("info " + data + "/dji-srt/" + file);
    EXPECT_TRUE(Has(r, text)) << file << "\n" << r.out;
    EXPECT_EQ(r.status, std::string(text).rfind("error", 0) == 0 ? 2 : 0) << file << "\n" << r.out;
  }
}

// A DJI-style MP4 with its telemetry as a mov_text subtitle track, made by the ffmpeg
// program: `info` shows the track as the video's GPS log and the container's clock; a video
// without telemetry given as --gps is refused, naming it.
TEST(Cli, InfoOnVideoWithEmbeddedTelemetry) {
  if (std::system("command -v ffmpeg >/dev/null 2>&1") != 0) GTEST_SKIP() << "no ffmpeg program";
  const std::string dir = testing::MakeTempDir("cli");
  std::string srt;
  for (int k = 0; k < 3; ++k) {
    srt += std::to_string(k + 1) + "\n00:00:0" + std::to_string(k) + ",000 --> 00:00:0" +
           std::to_string(k + 1) + ",000\nF/3.2, SS 160, ISO 100, EV 0, GPS (8.209" +
           std::to_string(k) + ", 47.4692, 18), D 49.21m, H 45.60m, H.S 0.00m/s, V.S 0.00m/s\n\n";
  }
  testing::WriteFile(dir + "/t.srt", srt);
  const std::string video = dir + "/DJI_0001.MP4";
  const std::string cmd = "ffmpeg -nostdin -v error -y -f lavfi -i testsrc=s=64x48:r=10:d=3 -i " + dir +
                          "/t.srt -map 0:v -map 1:s -c:v mpeg4 -c:s mov_text -metadata "
                          "creation_time=2017-08-01T10:00:00Z " + video;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  CliRun r = Orthofuse("info " + video);
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(Has(r, video + ": video file")) << r.out;
  EXPECT_TRUE(Has(r, "gps log:      " + video + " (srt-track)")) << r.out;
  EXPECT_TRUE(Has(r, "fixes:      3,")) << r.out;
  EXPECT_TRUE(Has(r, "container:    mov,mp4,m4a,3gp,3g2,mj2, mpeg4 64x48, start 0.000 s")) << r.out;
  EXPECT_TRUE(Has(r, "created:      1501581600.000000000 s UTC")) << r.out;
  EXPECT_TRUE(Has(r, "frame times:  30 frames by PTS, t_v 0 .. 2.900 s, median interval 100.000 ms")) << r.out;

  const std::string plain = dir + "/plain.mp4";
  ASSERT_EQ(std::system(("ffmpeg -nostdin -v error -y -f lavfi -i testsrc=s=64x48:r=10:d=1 -c:v mpeg4 " + plain).c_str()), 0);
  r = Orthofuse("info " + plain);
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(Has(r, "gps log:      none found")) << r.out;
  // A flight folder (video + camera.yaml) run with that video as its GPS log.
  const char* src = std::getenv("ORTHOFUSE_SOURCE_DIR");
  ASSERT_NE(src, nullptr);
  const std::string flight = dir + "/flight";
  ASSERT_EQ(std::system(("mkdir -p " + flight + " && cp " + plain + " " + flight + "/video.mp4 && cp " +
                         std::string(src) + "/config/cameras/sim_960x540.yaml " + flight + "/camera.yaml").c_str()), 0);
  r = Orthofuse("run " + flight + " --gps " + plain + " --out " + dir + "/session");
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_TRUE(Has(r, plain + ": no telemetry track (neither a GoPro gpmd data track nor a text subtitle track)"))
      << r.out;
}

}  // namespace
}  // namespace orthofuse
