#include "app/report/report.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "app/report/report_fixture.h"
#include "app/report/session_data.h"
#include "app/report/session_figures.h"
#include "core/base/input_error.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(ReportSession, ReadsEveryFileOfTheSession) {
  const std::string dir = testing::WriteFixtureSession(testing::MakeTempDir("session"), /*with_eval=*/false);
  const SessionData s = ReadSessionData(dir);
  EXPECT_EQ(s.keyframes.size(), testing::kFixtureKeyframes);
  EXPECT_EQ(s.frames.size(), testing::kFixtureFrames);
  EXPECT_EQ(s.frames[210].state, "lost");
  EXPECT_EQ(s.frames[300].map_id, 1);
  EXPECT_EQ(s.footprints.size(), testing::kFixtureKeyframes);
  EXPECT_EQ(s.footprints[7].id, 7);
  EXPECT_EQ(s.footprints[7].ring_lon_lat.size(), 5u);
  EXPECT_EQ(s.fixes.size(), 196u);
  ASSERT_EQ(s.tiles.count(3), 1u);
  EXPECT_EQ(s.tiles.at(3).count, testing::kFixtureTiles);
  EXPECT_TRUE(s.has_vrt);
  EXPECT_TRUE(s.has_dsm);
  EXPECT_FALSE(s.has_ply);
  EXPECT_TRUE(s.eval.is_null());
  EXPECT_EQ(JsonAt<double>(s.stats, "timings_s/slam", 0.0), 8.0);
  EXPECT_EQ(JsonAt<double>(s.stats, "timings_s/none", -1.0), -1.0);
  EXPECT_NE(std::find(s.missing.begin(), s.missing.end(), "eval.json"), s.missing.end());
}

TEST(ReportSession, BrokenFilesAreNamedWithTheirLine) {
  const std::string dir = testing::WriteFixtureSession(testing::MakeTempDir("broken"), false);
  testing::WriteFile(dir + "/keyframes.csv", "time,lat,lon,alt\n1,27.0,112.0,100\n2,27.0,oops,100\n");
  try {
    ReadSessionData(dir);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("keyframes.csv:3"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("oops"), std::string::npos) << e.what();
  }
  testing::WriteFile(dir + "/keyframes.csv", "t,lat,lon,alt\n");
  EXPECT_THROW(ReadSessionData(dir), InputError);  // no column 'time'
  fs::remove(dir + "/keyframes.csv");
  testing::WriteFile(dir + "/sync.json", "{\"t_vg_s\": ");
  EXPECT_THROW(ReadSessionData(dir), InputError);
  EXPECT_THROW(ReadSessionData(dir + "/nope"), InputError);
}

TEST(ReportFigures, CoverageCountsOverlapsExactly) {
  // Two 100 m squares overlapping by 40 m (east-west), in UTM metres through their lon/lat.
  const UtmProjection utm = UtmProjection::FromEpsg(32649);
  auto square = [&](double x0, double y0, double size) {
    FootprintRow f;
    for (const auto& [dx, dy] : {std::pair{0.0, 0.0}, {size, 0.0}, {size, size}, {0.0, size}, {0.0, 0.0}}) {
      const LatLon ll = utm.Reverse(x0 + dx, y0 + dy);
      f.ring_lon_lat.emplace_back(ll.lon_deg, ll.lat_deg);
    }
    return f;
  };
  const CoverageGrid g = ComputeCoverage({square(400000, 3000000, 100), square(400060, 3000000, 100)}, 0.5, 32649);
  EXPECT_NEAR(g.area_m2, 160.0 * 100.0, 160 + 100);  // one cell row/column of discretisation
  ASSERT_GE(g.histogram.size(), 3u);
  EXPECT_NEAR(g.histogram[2] * 0.25, 40.0 * 100.0, 40 + 100);
  EXPECT_EQ(g.max_overlap, 2);
  EXPECT_NEAR(g.AreaAtLeast(2), 4000.0, 140);
  const cv::Mat img = CoverageImage(g, 10);
  ASSERT_EQ(img.type(), CV_8UC4);
  EXPECT_EQ(img.size(), g.counts.size());
}

TEST(ReportFigures, ResidualsStateSegmentsAndKeyframeRate) {
  const std::string dir = testing::WriteFixtureSession(testing::MakeTempDir("figures"), false);
  SessionData s = ReadSessionData(dir);
  int unknown = 0;
  for (const FixRow& f : s.fixes) unknown += f.residual_m < 0 ? 1 : 0;
  EXPECT_EQ(unknown, 20);
  EXPECT_EQ(FillResiduals(s.keyframes, testing::kFixtureTvgS, 5.0, &s.fixes), 20);
  for (const FixRow& f : s.fixes) EXPECT_NEAR(f.residual_m, f.used ? testing::kFixtureFixOffsetM : 8.0, 0.01) << f.t_g_s;
  const std::vector<StateSegment> seg = StateSegments(s.frames);
  ASSERT_EQ(seg.size(), 5u);
  EXPECT_EQ(seg[2].state, "lost");
  EXPECT_EQ(seg[2].frames, 15);
  EXPECT_NEAR(seg[2].t0_s, 20.0, 1e-9);
  EXPECT_EQ(seg[3].map_id, 1);
  const auto rate = KeyframeRate(s.keyframes, 10.0);
  ASSERT_EQ(rate.size(), 4u);
  EXPECT_EQ(rate[0].second, 10);
  EXPECT_EQ(rate[3].second, 10);
}

TEST(Report, WritesThePagesThePicturesAndTheStats) {
  const std::string dir = testing::WriteFixtureSession(testing::MakeTempDir("report"), /*with_eval=*/true);
  const json before = json::parse(Slurp(dir + "/stats.json"));
  const ReportSummary r = WriteReport(dir);
  EXPECT_EQ(r.sections, (std::vector<std::string>{"summary", "georeference", "slam", "mosaic", "products", "eval"}));
  EXPECT_GE(r.charts, 7);
  for (const char* f : {"report.html", "index.html", "report/overview.png", "report/coverage.png", "report/hillshade.png",
                        "report/layers.js", "assets/chart.js/chart.min.js", "assets/leaflet/leaflet.js",
                        "assets/leaflet/leaflet.css", "assets/leaflet/images/layers.png"}) {
    EXPECT_TRUE(fs::is_regular_file(dir + "/" + f)) << f;
  }
  const std::string html = Slurp(dir + "/report.html");
  EXPECT_EQ(html.find("http://"), std::string::npos) << "offline: nothing from the network";
  EXPECT_EQ(html.find("https://"), std::string::npos);
  EXPECT_NE(html.find("2.2500 s ± 0.0050 s"), std::string::npos);
  EXPECT_NE(html.find("redundant view"), std::string::npos);
  EXPECT_NE(html.find("GPS outage of 2.0 s"), std::string::npos);
  // The overview: the three colour columns, west to east.
  const cv::Mat o = cv::imread(dir + "/report/overview.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(o.cols, 768 * 1);  // 3 tiles of 256 px: smaller than overview_px, not upsampled
  EXPECT_EQ(o.rows, 512);
  EXPECT_EQ(o.at<cv::Vec4b>(10, 10), cv::Vec4b(0, 0, 255, 255));
  EXPECT_EQ(o.at<cv::Vec4b>(10, 700), cv::Vec4b(255, 0, 0, 255));

  const json stats = json::parse(Slurp(dir + "/stats.json"));
  // The pipeline's keys stay as they were; the report's sections are under "report".
  for (const auto& [key, value] : before.items()) EXPECT_EQ(stats[key], value) << key;
  EXPECT_EQ(stats["timings_s"]["slam"], 8.0);
  EXPECT_EQ(stats["slam"], "400 frames, 43 keyframes, 2 maps");
  const json& rep = stats["report"];
  int64_t bytes = 0;
  for (const auto& e : fs::directory_iterator(dir + "/tiles/L3")) bytes += static_cast<int64_t>(e.file_size());
  EXPECT_EQ(rep["mosaic"]["tiles"]["count"], testing::kFixtureTiles);
  EXPECT_EQ(rep["mosaic"]["tiles"]["bytes"], bytes);
  // Footprints: 40 m × 30 m, 6 m apart along x: the union is (234 + 40) m × 30 m.
  EXPECT_NEAR(rep["mosaic"]["coverage"]["area_m2"].get<double>(), 274.0 * 30.0, 0.03 * 274 * 30);
  EXPECT_NEAR(rep["mosaic"]["coverage"]["mean_overlap"].get<double>(), 40.0 * 40 * 30 / (274.0 * 30), 0.2);
  EXPECT_EQ(rep["georeference"]["t_vg_s"], testing::kFixtureTvgS);
  EXPECT_EQ(rep["georeference"]["fixes_rejected"], 20);
  EXPECT_NEAR(rep["georeference"]["gps_residual_rms_m"].get<double>(), testing::kFixtureFixOffsetM, 0.01);
  EXPECT_EQ(rep["slam"]["lost_episodes"], 1);
  EXPECT_EQ(rep["slam"]["frames_by_state"]["lost"], 15);
  EXPECT_EQ(stats["eval"], json::parse(Slurp(dir + "/eval.json"))) << "eval's figures, as eval wrote them";
  // The viewer's layers: the GeoJSON and the bounds.
  const std::string layers = Slurp(dir + "/report/layers.js");
  EXPECT_EQ(layers.rfind("var ORTHOFUSE_SESSION = ", 0), 0u);
  const json session = json::parse(layers.substr(24, layers.size() - 24 - 2));
  EXPECT_EQ(session["footprints"]["features"].size(), testing::kFixtureKeyframes);
  EXPECT_TRUE(session["xyz"].is_null());
  EXPECT_GE(session["native_zoom"].get<int>(), 18);
  const double south = session["bounds"][0][0], north = session["bounds"][1][0];
  EXPECT_LT(south, testing::kFixtureOrigin.lat_deg);
  EXPECT_GT(north, testing::kFixtureOrigin.lat_deg);
  // Again: idempotent (the report's own stats sections are replaced, not nested).
  WriteReport(dir);
  const json again = json::parse(Slurp(dir + "/stats.json"));
  EXPECT_EQ(again["report"]["mosaic"]["tiles"], rep["mosaic"]["tiles"]);
  EXPECT_EQ(again["mosaic"], before["mosaic"]);
}

TEST(Report, ASessionWithOnlyTilesStillGetsAReport) {
  const std::string dir = testing::WriteFixtureSession(testing::MakeTempDir("bare"), false);
  for (const char* f : {"frames.csv", "footprints.geojson", "track.geojson", "stats.json", "dsm.tif", "sync.json"}) fs::remove(dir + "/" + f);
  const ReportSummary r = WriteReport(dir);
  EXPECT_EQ(r.sections.size(), 6u);
  EXPECT_GE(r.missing.size(), 6u);
  const std::string html = Slurp(dir + "/report.html");
  EXPECT_NE(html.find("No sync.json"), std::string::npos);
  EXPECT_NE(html.find("No frames.csv"), std::string::npos);
  ReportOptions bad;
  bad.javascript_dir = dir + "/no-js";
  EXPECT_THROW(WriteReport(dir, bad), InputError);
}

}  // namespace
}  // namespace orthofuse
