// A short hilly simulated flight replayed through the pipeline (what `orthofuse run` does), then what a user opens after it (issue 23):
// dsm.tif against the simulator's truth/dem.tif, points.ply, track.geojson and
// footprints.geojson through OGR (and ogrinfo when installed), stats.json's figures against
// sync.json, and report.html / index.html in headless Chromium (skipped where it is absent).
// ORTHOFUSE_SCREENSHOT_DIR=DIR keeps the report's screenshot there.
#include <gdal_priv.h>
#include <gtest/gtest.h>
#include <ogrsf_frmts.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "app/pipeline/app_config.h"
#include "app/pipeline/flight_replay.h"
#include "app/report/browser_check.h"
#include "app/report/report.h"
#include "app/sim/simulate.h"
#include "blender/gdal_env.h"
#include "blender/geotiff_io.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// One flight and one run for every test here (the run is the expensive part).
class RunProducts : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    flight_ = new std::string(testing::MakeTempDir("products_flight"));
    SimulateArgs sim;
    sim.out_dir = *flight_;
    sim.force = true;
    // Two lanes and a turn at 5 frames/s over hills of ±12 m; GPS 5 Hz, t_vg = 0.8 s.
    sim.sets = {"flight.duration_s=36",  "flight.lane_length_m=100", "flight.fps=5",
                "world.margin_m=60",     "world.relief=hills",       "world.relief_amplitude_m=12",
                "gps.formats=[csv]",     "gps.t_vg_s=0.8"};
    ASSERT_EQ(RunSimulate(sim), 0);
    session_ = new std::string(testing::MakeTempDir("products_session"));
    ReplayRequest args;
    args.input = *flight_;
    args.out_dir = *session_;
    args.force = true;
    args.deterministic = true;
    const ReplayResult r = ReplayFlight(args, DefaultAppConfig(), [](const PipelineEvent&) {});
    ASSERT_GT(r.pipeline.keyframes_in_mosaic, 0);
  }
  static void TearDownTestSuite() {
    delete flight_;
    delete session_;
  }
  static std::string* flight_;
  static std::string* session_;
};
std::string* RunProducts::flight_ = nullptr;
std::string* RunProducts::session_ = nullptr;

TEST_F(RunProducts, DsmAgreesWithTheTruthDemWhereTheMapHasPoints) {
  ASSERT_TRUE(fs::exists(*session_ + "/dsm.tif"));
  const FloatRaster dsm = ReadFloatRaster(*session_ + "/dsm.tif");
  const FloatRaster dem = ReadFloatRaster(*flight_ + "/truth/dem.tif");
  ASSERT_EQ(dsm.grid.epsg, dem.grid.epsg) << "both in the session's UTM zone";
  double sum2 = 0, sum = 0;
  int known = 0;
  for (int row = 0; row < dsm.values.rows; ++row) {
    for (int col = 0; col < dsm.values.cols; ++col) {
      const float z = dsm.values.at<float>(row, col);
      if (std::isnan(z)) continue;
      const double x = dsm.grid.ColToX(col), y = dsm.grid.RowToY(row);
      const int dc = static_cast<int>(std::floor((x - dem.grid.x_min_m) / dem.grid.gsd_m));
      const int dr = static_cast<int>(std::floor((dem.grid.y_max_m - y) / dem.grid.gsd_m));
      if (dc < 0 || dr < 0 || dc >= dem.values.cols || dr >= dem.values.rows) continue;
      const float truth = dem.values.at<float>(dr, dc);
      if (std::isnan(truth)) continue;
      sum2 += (z - truth) * (z - truth);
      sum += z - truth;
      ++known;
    }
  }
  ASSERT_GT(known, 100) << "cells with a height";
  const double rmse = std::sqrt(sum2 / known);
  std::printf("dsm.tif vs truth/dem.tif: %d cells of %.1f m, RMSE %.3f m, mean %+.3f m\n", known, dsm.grid.gsd_m, rmse,
              sum / known);
  EXPECT_LT(rmse, 1.0) << "within 1 m where the map has points";
  const json stats = json::parse(ReadAll(*session_ + "/stats.json"));
  EXPECT_GE(known, 0.9 * stats["products"]["dsm"]["cells_known"].get<double>()) << "the DSM lies on the DEM";
}

TEST_F(RunProducts, GeoJsonLayersOpenInOgrAndPlyStatesItsOffset) {
  EnsureGdalRegistered();
  for (const char* name : {"track.geojson", "footprints.geojson"}) {
    GDALDatasetUniquePtr ds(GDALDataset::Open((*session_ + "/" + name).c_str(), GDAL_OF_VECTOR));
    ASSERT_TRUE(ds) << name;
    ASSERT_EQ(ds->GetLayerCount(), 1);
    EXPECT_GT(ds->GetLayer(0)->GetFeatureCount(), 10) << name;
    const OGRSpatialReference* srs = ds->GetLayer(0)->GetSpatialRef();
    ASSERT_NE(srs, nullptr);
    EXPECT_TRUE(srs->IsGeographic()) << name << ": WGS84";
  }
  GDALDatasetUniquePtr fp(GDALDataset::Open((*session_ + "/footprints.geojson").c_str(), GDAL_OF_VECTOR));
  OGRLayer* layer = fp->GetLayer(0);
  for (const char* field : {"id", "t_v_s", "order", "map_id"}) EXPECT_GE(layer->GetLayerDefn()->GetFieldIndex(field), 0) << field;
  int last_order = -1;
  for (const auto& f : *layer) {
    EXPECT_EQ(wkbFlatten(f->GetGeometryRef()->getGeometryType()), wkbPolygon);
    EXPECT_GT(f->GetFieldAsInteger("order"), last_order) << "written in blend order";
    last_order = f->GetFieldAsInteger("order");
  }
  if (std::system("command -v ogrinfo >/dev/null 2>&1") == 0) {
    for (const char* name : {"track.geojson", "footprints.geojson"}) {
      const std::string cmd = "ogrinfo -ro -so -al '" + *session_ + "/" + name + "' >/dev/null 2>&1";
      EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
    }
  }
  // points.ply: binary, with the CRS and offset in the header, as many vertices as stats.json says.
  std::ifstream ply(*session_ + "/points.ply", std::ios::binary);
  std::string line, header;
  while (std::getline(ply, line) && line != "end_header") header += line + "\n";
  const json stats = json::parse(ReadAll(*session_ + "/stats.json"));
  EXPECT_NE(header.find("comment crs EPSG:" + std::to_string(stats["products"]["points"]["epsg"].get<int>())), std::string::npos);
  EXPECT_NE(header.find("comment offset_e_m "), std::string::npos);
  const int64_t n = stats["products"]["points"]["count"];
  EXPECT_GT(n, 500);
  EXPECT_NE(header.find("element vertex " + std::to_string(n) + "\n"), std::string::npos) << header;
  const auto body_start = ply.tellg();
  ply.seekg(0, std::ios::end);
  EXPECT_EQ(static_cast<int64_t>(ply.tellg() - body_start), n * 15) << "3 floats + 3 bytes per vertex";
  EXPECT_EQ(stats["products"]["points"]["colour"], "mosaic.vrt");
}

TEST_F(RunProducts, StatsEqualSyncJsonAndTheReportRendersInChromium) {
  const json stats = json::parse(ReadAll(*session_ + "/stats.json"));
  const json sync = json::parse(ReadAll(*session_ + "/sync.json"));
  EXPECT_EQ(stats["report"]["georeference"]["t_vg_s"], sync["t_vg_s"]);
  EXPECT_EQ(stats["report"]["georeference"]["fixes_rejected"], sync["fixes_rejected"]);
  EXPECT_EQ(stats["report"]["georeference"]["estimates"], sync["history"].size());
  EXPECT_NEAR(sync["t_vg_s"].get<double>(), 0.8, 0.1);
  int64_t tiles = 0;
  for (const auto& e : fs::recursive_directory_iterator(*session_ + "/tiles")) tiles += e.path().extension() == ".tif" ? 1 : 0;
  EXPECT_EQ(stats["report"]["mosaic"]["tiles"]["count"].get<int64_t>(), tiles);
  // The pipeline's keys are still there beside the products' and the report's.
  EXPECT_EQ(stats["format"], "orthofuse-stats-1");
  // (stats.json "tiles" is the MosaicSession's count, which can be one less than the files
  // under tiles/ on disk: 44 against 45 on this flight; the report counts the files.)
  EXPECT_GT(stats["tiles"].get<int64_t>(), 0);
  EXPECT_TRUE(stats["timings_s"].contains("total"));
  EXPECT_EQ(stats["products"]["written"], json::array({"track.geojson", "dsm.tif", "points.ply"}));
  EXPECT_EQ(stats["report"]["slam"]["frames_by_state"], stats["frames_by_state"]) << "both read frames.csv";
  EXPECT_GT(stats["report"]["mosaic"]["coverage"]["area_m2"].get<double>(), 100.0 * 50.0) << "two 100 m lanes";
  ASSERT_TRUE(fs::exists(*session_ + "/report.html"));
  ASSERT_TRUE(fs::exists(*session_ + "/index.html"));
  if (!fs::exists(testing::kChromium)) GTEST_SKIP() << testing::kChromium << " is absent: headless browser check skipped";
  const std::string work = testing::MakeTempDir("products_browser");
  std::string console;
  const std::string url = "file://" + fs::absolute(*session_).string() + "/report.html";
  const std::string dom = testing::RunChromium(url, "--dump-dom", work, &console);
  ASSERT_FALSE(dom.empty()) << console;
  EXPECT_EQ(testing::BodyAttribute(dom, "data-errors"), "0") << console;
  const std::string total = testing::BodyAttribute(dom, "data-charts-total");
  EXPECT_GE(std::atoi(total.c_str()), 5) << "convergence, residuals over time and as a map, keyframe rate, overlap";
  EXPECT_EQ(testing::BodyAttribute(dom, "data-charts-drawn"), total) << "every canvas has painted pixels";
  for (const char* id : {"summary", "georeference", "slam", "mosaic", "products", "eval"}) {
    EXPECT_NE(dom.find("data-section=\"" + std::string(id) + "\""), std::string::npos) << id;
  }
  const std::vector<std::string> errors = testing::ConsoleErrors(console);
  EXPECT_TRUE(errors.empty()) << errors.front();
  testing::RunChromium(url, "--screenshot=" + work + "/report.png", work, &console, 2400);
  EXPECT_TRUE(fs::exists(work + "/report.png")) << console;
  if (const char* keep = std::getenv("ORTHOFUSE_SCREENSHOT_DIR")) {
    fs::copy_file(work + "/report.png", fs::path(keep) / "report-simulated.png", fs::copy_options::overwrite_existing);
  }
  // The viewer from file:// (no xyz/): the overview picture and the layers, no script error.
  const std::string viewer = testing::RunChromium("file://" + fs::absolute(*session_).string() + "/index.html", "--dump-dom",
                                                  work, &console);
  EXPECT_EQ(testing::BodyAttribute(viewer, "data-ready"), "yes") << console;
}

// Brighton Beach (18 DJI photos, real data): run writes every product, and its report opens
// in headless Chromium with every chart drawn and no script error.
TEST(RunProductsBrighton, PhotoGridGetsProductsAndARenderedReport) {
  ORTHOFUSE_REQUIRE_DATA(data);
  const std::string out = testing::MakeTempDir("products_brighton");
  ReplayRequest args;
  args.input = data + "/brighton-beach/images";
  args.out_dir = out;
  args.force = true;
  const ReplayResult r = ReplayFlight(args, DefaultAppConfig(), [](const PipelineEvent&) {});
  ASSERT_GT(r.pipeline.keyframes_in_mosaic, 0);
  for (const char* f : {"track.geojson", "footprints.geojson", "dsm.tif", "points.ply", "report.html", "index.html"}) {
    EXPECT_TRUE(fs::exists(out + "/" + f)) << f;
  }
  const json stats = json::parse(ReadAll(out + "/stats.json"));
  EXPECT_EQ(stats["footprints"], 18);
  // Each photo's residual against its own aligned position: within the sync's fit.
  const json sync = json::parse(ReadAll(out + "/sync.json"));
  EXPECT_LT(stats["report"]["georeference"]["gps_residual_rms_m"].get<double>(), 2.0 * sync["residual_rms_m"].get<double>() + 0.5);
  if (!fs::exists(testing::kChromium)) GTEST_SKIP() << testing::kChromium << " is absent: headless browser check skipped";
  const std::string work = testing::MakeTempDir("products_brighton_browser");
  std::string console;
  const std::string dom = testing::RunChromium("file://" + fs::absolute(out).string() + "/report.html", "--dump-dom", work, &console);
  EXPECT_EQ(testing::BodyAttribute(dom, "data-errors"), "0") << console;
  const std::string total = testing::BodyAttribute(dom, "data-charts-total");
  EXPECT_GE(std::atoi(total.c_str()), 4);
  EXPECT_EQ(testing::BodyAttribute(dom, "data-charts-drawn"), total);
  const std::vector<std::string> errors = testing::ConsoleErrors(console);
  EXPECT_TRUE(errors.empty()) << errors.front();
}

}  // namespace
}  // namespace orthofuse
