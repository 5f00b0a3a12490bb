#include "app/report/session_server.h"

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "app/report/report.h"
#include "app/report/report_fixture.h"
#include "blender/tile_grid.h"
#include "core/base/input_error.h"
#include "core/geometry/geodesy.h"
#include "tests/testing.h"
// Last: httplib pulls in <resolv.h>, whose _res macro breaks Eigen headers included after it.
#include <httplib.h>

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// The web tile (x, y) at zoom z holding a WGS84 point.
std::pair<int, int> WebTileOf(double lat_deg, double lon_deg, int z) {
  const double n = std::ldexp(1.0, z), lat = lat_deg * M_PI / 180.0;
  return {static_cast<int>((lon_deg + 180.0) / 360.0 * n),
          static_cast<int>((1.0 - std::log(std::tan(lat) + 1.0 / std::cos(lat)) / M_PI) / 2.0 * n)};
}

TEST(SessionServer, ServesFilesTilesVersionAndRendersMissingTiles) {
  const std::string dir = testing::WriteFixtureSession(testing::MakeTempDir("serve"), false);
  WriteReport(dir);
  SessionServer server({dir, "127.0.0.1", 0});
  const int port = server.Start();
  ASSERT_GT(port, 0);
  httplib::Client client("127.0.0.1", port);
  client.set_read_timeout(10, 0);
  auto index = client.Get("/");
  ASSERT_TRUE(index);
  EXPECT_EQ(index->status, 200);
  EXPECT_NE(index->body.find("leaflet.js"), std::string::npos) << "the session's index.html";
  auto report = client.Get("/report.html");
  ASSERT_TRUE(report);
  EXPECT_EQ(report->status, 200);
  auto geojson = client.Get("/footprints.geojson");
  ASSERT_TRUE(geojson);
  EXPECT_EQ(json::parse(geojson->body)["features"].size(), testing::kFixtureKeyframes);

  auto v1 = client.Get("/tiles-version");
  ASSERT_TRUE(v1);
  const json a = json::parse(v1->body);
  EXPECT_EQ(a["tiles"], testing::kFixtureTiles);
  // A tile rewritten (newer mtime): the version moves.
  const fs::path tile = fs::directory_iterator(dir + "/tiles/L3")->path();
  fs::last_write_time(tile, fs::file_time_type::clock::now() + std::chrono::seconds(30));
  const json b = json::parse(client.Get("/tiles-version")->body);
  EXPECT_GT(b["version"].get<int64_t>(), a["version"].get<int64_t>());

  // No xyz/ on disk: rendered from mosaic.vrt. A zoom-20 tile inside the west (red) column is
  // mostly red; one far away is transparent.
  const UtmProjection utm = UtmProjection::FromEpsg(testing::kFixtureEpsg);
  const Eigen::Vector2d en = utm.Forward(testing::kFixtureOrigin.lat_deg, testing::kFixtureOrigin.lon_deg);
  const TileBoundsM red_tile = TileGrid().TileBounds(TileGrid().TileOf(3, en.x(), en.y()));
  const LatLon inside = utm.Reverse(red_tile.x_min_m + 25.0, red_tile.y_min_m + 25.0);
  const auto [x, y] = WebTileOf(inside.lat_deg, inside.lon_deg, 20);
  auto png = client.Get(("/xyz/20/" + std::to_string(x) + "/" + std::to_string(y) + ".png").c_str());
  ASSERT_TRUE(png);
  ASSERT_EQ(png->status, 200);
  EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
  const cv::Mat t = cv::imdecode(std::vector<uint8_t>(png->body.begin(), png->body.end()), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(t.type(), CV_8UC4);
  int red = 0;
  for (int r = 0; r < 256; ++r) {
    for (int c = 0; c < 256; ++c) red += t.at<cv::Vec4b>(r, c) == cv::Vec4b(0, 0, 255, 255) ? 1 : 0;
  }
  EXPECT_GT(red, 256 * 256 / 4);
  auto empty = client.Get("/xyz/19/1/1.png");
  ASSERT_TRUE(empty);
  EXPECT_EQ(empty->status, 200);
  const cv::Mat e = cv::imdecode(std::vector<uint8_t>(empty->body.begin(), empty->body.end()), cv::IMREAD_UNCHANGED);
  std::vector<cv::Mat> ch;
  cv::split(e, ch);
  EXPECT_EQ(cv::countNonZero(ch[3]), 0);
  auto outside = client.Get("/../../etc/passwd");
  ASSERT_TRUE(outside);
  EXPECT_NE(outside->status, 200);

  const auto t0 = std::chrono::steady_clock::now();
  server.Stop();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 3.0);
  EXPECT_FALSE(client.Get("/tiles-version")) << "stopped";
}

TEST(SessionServer, AFolderOfSessionsGetsAListAndPerSessionVersions) {
  const std::string root = testing::MakeTempDir("sessions");
  fs::create_directories(root + "/flight-a");
  WriteReport(testing::WriteFixtureSession(root + "/flight-a", false));
  SessionServer server({root, "127.0.0.1", 0});
  httplib::Client client("127.0.0.1", server.Start());
  auto list = client.Get("/");
  ASSERT_TRUE(list);
  EXPECT_NE(list->body.find("flight-a/index.html"), std::string::npos);
  auto v = client.Get("/flight-a/tiles-version");
  ASSERT_TRUE(v);
  EXPECT_EQ(json::parse(v->body)["tiles"], testing::kFixtureTiles);
  EXPECT_EQ(client.Get("/nope/tiles-version")->status, 404);
  EXPECT_THROW(SessionServer({root + "/missing", "127.0.0.1", 0}).Start(), InputError);
}

}  // namespace
}  // namespace orthofuse
