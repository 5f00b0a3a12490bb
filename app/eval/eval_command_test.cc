#include "app/eval/eval_command.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <fstream>
#include <sstream>
#include <string>

#include "app/eval/plot.h"
#include "blender/geotiff_io.h"
#include "core/base/input_error.h"
#include "core/geometry/geodesy.h"
#include "app/sim/procedural_ground.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

const Geodetic kOrigin{27.08, 112.78, 50.0};

// A flight folder with truth/ (ortho, 20 s of poses at 10 Hz, scenario with t_vg 0.25 s) and
// a result folder whose mosaic is shifted 0.3 m east, 0.4 m south and whose keyframes sit
// 1 m east of the truth, with an estimated t_vg of 0.40 s.
class EvalCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("eval_command");
    flight_ = dir_ + "/flight";
    result_ = dir_ + "/result";
    ProceduralGroundOptions o;
    o.width_px = 512;
    o.height_px = 384;
    o.seed = 3;
    const cv::Mat ground = MakeProceduralGround(o);
    RasterGrid grid{32649, 25.6 * 19532, 25.6 * 117188, 0.1, 512, 384};
    fs::create_directories(flight_ + "/truth");
    fs::create_directories(result_);
    WriteGeoTiff(flight_ + "/truth/ortho.tif", ground, grid);
    grid.x_min_m += 0.3;
    grid.y_max_m -= 0.4;
    WriteGeoTiff(result_ + "/mosaic.tif", ground, grid);
    testing::WriteFile(flight_ + "/truth/scenario.yaml",
                       "world: {origin_lat_deg: 27.08, origin_lon_deg: 112.78, origin_alt_m: 50}\n"
                       "gps: {t_vg_s: 0.25}\n");
    WritePoses();
    testing::WriteFile(result_ + "/sync.json", "{\"t_vg_s\": 0.40, \"t_vg_sigma_s\": 0.01}\n");
  }

  // 20 s of truth at 10 Hz along `path` (ENU about kOrigin); a keyframe every second, at
  // t = 0.5, 1.5, ..., `keyframe_east_m(t)` east of the truth.
  void WritePoses(
      const std::function<Eigen::Vector3d(double)>& path =
          [](double t) { return Eigen::Vector3d(6.0 * t, 20.0 * std::sin(0.2 * t), 80.0 + t); },
      const std::function<double(double)>& keyframe_east_m = [](double) { return 1.0; }) {
    const LocalEnu enu(kOrigin);
    std::ostringstream truth, kf;
    truth << "time,x_east,y_north,z_up,qw,qx,qy,qz,lat,lon,alt\n";
    kf << "time,lat,lon,alt,qw,qx,qy,qz\n";
    truth.precision(12);
    kf.precision(12);
    for (int i = 0; i <= 200; ++i) {
      const double t = 0.1 * i;
      const Eigen::Vector3d p = path(t);
      const Geodetic g = enu.Reverse(p);
      truth << t << "," << p.x() << "," << p.y() << "," << p.z() << ",0,1,0,0," << g.lat_deg
            << "," << g.lon_deg << "," << g.alt_m << "\n";
      if (i % 10 == 5) {
        const Geodetic k = enu.Reverse(p + Eigen::Vector3d(keyframe_east_m(t), 0.0, 0.0));
        kf << t << "," << k.lat_deg << "," << k.lon_deg << "," << k.alt_m << ",0,1,0,0\n";
      }
    }
    testing::WriteFile(flight_ + "/truth/poses.csv", truth.str());
    testing::WriteFile(result_ + "/keyframes.csv", kf.str());
  }

  EvalArgs Args() const { return EvalArgs{flight_, result_, "", dir_ + "/out"}; }

  std::string dir_, flight_, result_;
};

// The number after "key": in a JSON text (NaN when absent or null).
double JsonNumber(const std::string& json, const std::string& key) {
  const size_t at = json.find("\"" + key + "\": ");
  if (at == std::string::npos) return NAN;
  double v = NAN;
  if (std::sscanf(json.c_str() + at + key.size() + 4, "%lf", &v) != 1) return NAN;
  return v;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST_F(EvalCommandTest, WritesJsonAndPlotsWithTheKnownErrors) {
  ASSERT_EQ(RunEval(Args()), 0);
  const std::string json = ReadText(dir_ + "/out/eval.json");
  EXPECT_NEAR(JsonNumber(json, "abs_shift_m"), 0.5, 0.02) << json;
  EXPECT_NEAR(JsonNumber(json, "abs_shift_east_m"), 0.3, 0.02);
  EXPECT_NEAR(JsonNumber(json, "abs_shift_north_m"), -0.4, 0.02);
  EXPECT_GT(JsonNumber(json, "ssim_index"), 0.99);
  EXPECT_EQ(JsonNumber(json, "keyframes_matched_count"), 20);
  EXPECT_NEAR(JsonNumber(json, "abs_horizontal_rmse_m"), 1.0, 1e-3);
  EXPECT_NEAR(JsonNumber(json, "abs_vertical_max_m"), 0.0, 1e-3);
  EXPECT_NEAR(JsonNumber(json, "ate_rmse_m"), 0.0, 1e-3);
  EXPECT_NEAR(JsonNumber(json, "rpe_time_translation_rmse_m"), 0.0, 1e-3);
  EXPECT_NEAR(JsonNumber(json, "t_vg_error_s"), 0.15, 1e-9);
  for (const char* png : {"eval_shift_field.png", "eval_error_vs_time.png", "eval_error_cdf.png"}) {
    const cv::Mat img = cv::imread(dir_ + "/out/" + png);
    EXPECT_FALSE(img.empty()) << png;
  }
}

TEST_F(EvalCommandTest, LocalDistortionReachesTheJson) {
  ProceduralGroundOptions o;
  o.width_px = 512;
  o.height_px = 384;
  o.seed = 3;
  cv::Mat ground = MakeProceduralGround(o), moved;
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, 3, 0, 1, 0);
  cv::warpAffine(ground, moved, m, ground.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  moved(cv::Rect(256, 0, 256, 192)).copyTo(ground(cv::Rect(256, 0, 256, 192)));
  WriteGeoTiff(result_ + "/mosaic.tif", ground,
               RasterGrid{32649, 25.6 * 19532, 25.6 * 117188, 0.1, 512, 384});
  ASSERT_EQ(RunEval(Args()), 0);
  const std::string json = ReadText(dir_ + "/out/eval.json");
  EXPECT_NEAR(JsonNumber(json, "local_max_px"), 3.0, 0.2);
  EXPECT_NEAR(JsonNumber(json, "abs_shift_m"), 0.0, 0.02);
  EXPECT_FALSE(cv::imread(dir_ + "/out/eval_shift_field.png").empty());
}

// A GPS dropout splits the errors: keyframes and mosaic patches flown inside it are scored
// apart from the rest. The flight goes east over the ortho; the dropout covers t in [10, 21) s
// of the truth clock (dropouts are seconds since the log start, lead_s = 5 s before the first
// frame). Keyframes are 1 m off outside it and 3 m inside; the mosaic's eastern half, flown
// after t = 9.3 s, is 3 px (0.3 m) off.
TEST_F(EvalCommandTest, GpsOutageSplitsKeyframesAndMosaic) {
  const UtmProjection utm = UtmProjection::FromEpsg(32649);
  Eigen::Vector2d origin_en;
  ASSERT_TRUE(utm.TryForward(LatLon{kOrigin.lat_deg, kOrigin.lon_deg}, &origin_en));
  WritePoses([](double t) { return Eigen::Vector3d(6.0 * t, 0.0, 80.0); },
             [](double t) { return t >= 10.0 ? 3.0 : 1.0; });
  testing::WriteFile(flight_ + "/truth/scenario.yaml",
                     "world: {origin_lat_deg: 27.08, origin_lon_deg: 112.78, origin_alt_m: 50}\n"
                     "gps: {t_vg_s: 0.25, lead_s: 5, dropouts: [15, 26]}\n"
                     "truth: {map_epsg: 32649}\n");
  ProceduralGroundOptions o;
  o.width_px = 512;
  o.height_px = 384;
  o.seed = 3;
  cv::Mat ground = MakeProceduralGround(o), moved;
  const RasterGrid grid{32649, origin_en.x() + 30.0, origin_en.y() + 19.2, 0.1, 512, 384};
  WriteGeoTiff(flight_ + "/truth/ortho.tif", ground, grid);
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, 3, 0, 1, 0);
  cv::warpAffine(ground, moved, m, ground.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  moved(cv::Rect(256, 0, 256, 384)).copyTo(ground(cv::Rect(256, 0, 256, 384)));
  WriteGeoTiff(result_ + "/mosaic.tif", ground, grid);
  ASSERT_EQ(RunEval(Args()), 0);
  const std::string json = ReadText(dir_ + "/out/eval.json");
  EXPECT_EQ(JsonNumber(json, "spans_count"), 1) << json;
  EXPECT_NEAR(JsonNumber(json, "span0_start_s"), 10.0, 1e-9);
  EXPECT_NEAR(JsonNumber(json, "span0_end_s"), 21.0, 1e-9);
  EXPECT_EQ(JsonNumber(json, "keyframes_outside_count"), 10);
  EXPECT_EQ(JsonNumber(json, "keyframes_inside_count"), 10);
  EXPECT_NEAR(JsonNumber(json, "abs_horizontal_outside_rmse_m"), 1.0, 1e-3);
  EXPECT_NEAR(JsonNumber(json, "abs_horizontal_inside_rmse_m"), 3.0, 1e-3);
  EXPECT_EQ(JsonNumber(json, "mosaic_patches_outside_count"), 6);
  EXPECT_EQ(JsonNumber(json, "mosaic_patches_inside_count"), 6);
  EXPECT_NEAR(JsonNumber(json, "mosaic_abs_outside_rmse_m"), 0.0, 0.03);
  EXPECT_NEAR(JsonNumber(json, "mosaic_abs_inside_rmse_m"), 0.3, 0.03);
}

// The offset floor: a noise-free gps.csv written 50 ms late against the truth (a fix at
// t_g shows the truth at t_g - t_vg - 0.05 s) is what an offset 50 ms too large pairs up.
TEST_F(EvalCommandTest, OffsetFloorFromTheGpsLogAgainstTheTruth) {
  const LocalEnu enu(kOrigin);
  std::ostringstream gps;
  gps << "time,lat,lon,alt,hacc,vacc\n";
  gps.precision(12);
  for (int i = 0; i <= 100; ++i) {
    const double t = 0.2 * i;
    const Geodetic g = enu.Reverse(Eigen::Vector3d(6.0 * t, 20.0 * std::sin(0.2 * t), 80.0 + t));
    gps << t + 0.25 + 0.05 << "," << g.lat_deg << "," << g.lon_deg << "," << g.alt_m << ",2,4\n";
  }
  testing::WriteFile(flight_ + "/gps.csv", gps.str());
  ASSERT_EQ(RunEval(Args()), 0);
  const std::string json = ReadText(dir_ + "/out/eval.json");
  EXPECT_NEAR(JsonNumber(json, "t_vg_floor_error_s"), 0.05, 0.002) << json;
  // 2 m per axis over ~90 fixes at 6-7 m/s: tens of ms.
  EXPECT_GT(JsonNumber(json, "t_vg_floor_sigma_s"), 0.01);
  EXPECT_LT(JsonNumber(json, "t_vg_floor_sigma_s"), 0.1);
  EXPECT_GT(JsonNumber(json, "t_vg_floor_fixes_count"), 85);
}

TEST_F(EvalCommandTest, NoDropoutsNoOutageSection) {
  ASSERT_EQ(RunEval(Args()), 0);
  EXPECT_EQ(ReadText(dir_ + "/out/eval.json").find("gps_outages"), std::string::npos);
}

void ExpectInputError(const EvalArgs& args, const std::string& needle) {
  try {
    RunEval(args);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST_F(EvalCommandTest, TruthWithoutOrthoIsAnError) {
  fs::remove(flight_ + "/truth/ortho.tif");
  ExpectInputError(Args(), "truth folder has no ortho.tif");
}

TEST_F(EvalCommandTest, KeyframesWithAMissingColumnNameFileAndLine) {
  testing::WriteFile(result_ + "/keyframes.csv", "time,lat,lon,alt,qw,qx,qy\n1,27,112,50,1,0,0\n");
  ExpectInputError(Args(), "keyframes.csv:1: missing column 'qz'");
}

TEST_F(EvalCommandTest, ScenarioWithoutOriginNamesTheKey) {
  testing::WriteFile(flight_ + "/truth/scenario.yaml", "world: {origin_lat_deg: 27.08}\n");
  ExpectInputError(Args(), "origin_lon_deg");
}

TEST_F(EvalCommandTest, SyncWithoutOffsetNamesTheKey) {
  testing::WriteFile(result_ + "/sync.json", "{\"t_vg_sigma_s\": 0.01}\n");
  ExpectInputError(Args(), "t_vg_s");
}

TEST_F(EvalCommandTest, MosaicWithoutGeoreferenceIsAnError) {
  cv::imwrite(result_ + "/plain.png", cv::Mat(64, 64, CV_8UC3, cv::Scalar(1, 2, 3)));
  EvalArgs a = Args();
  a.mosaic = result_ + "/plain.png";
  ExpectInputError(a, "plain.png: mosaic: no georeference");
}

}  // namespace
}  // namespace orthofuse

namespace orthofuse {
namespace {

// Smoke test on a real `orthofuse simulate` output (not run by default): the truth scored
// against itself. ORTHOFUSE_EVAL_FLIGHT=/path/to/flight ./app_eval_command
//   --gtest_also_run_disabled_tests --gtest_filter=*Simulated*
// "How many runs were better than x": a staircase that steps by the number of runs at each value.
TEST(Plot, BetterThanSeriesCountsRunsBetterThanX) {
  const PlotSeries errors = BetterThanSeries({0.3, 0.1, NAN, 0.2, 0.2}, true, "shift", cv::Scalar());
  EXPECT_EQ(errors.x, (std::vector<double>{0.1, 0.1, 0.2, 0.2, 0.3, 0.3}));
  EXPECT_EQ(errors.y, (std::vector<double>{0, 1, 1, 3, 3, 4}));  // 4 finite runs; two at 0.2
  const PlotSeries psnr = BetterThanSeries({28, 30, 25}, false, "psnr", cv::Scalar());
  EXPECT_EQ(psnr.x, (std::vector<double>{30, 30, 28, 28, 25, 25}));
  EXPECT_EQ(psnr.y, (std::vector<double>{0, 1, 1, 2, 2, 3}));  // runs with PSNR >= x
  EXPECT_TRUE(BetterThanSeries({NAN}, true, "none", cv::Scalar()).x.empty());
}

// The suite summary from eval.json files: one row per run, its group from the run's truth
// scenario, the plots for the metrics that have values, and no plot for those that have none.
TEST(EvalSuite, TableGroupsAndCumulativePlotsFromEvalJsonFiles) {
  const std::string dir = testing::MakeTempDir("eval_suite");
  struct Run { const char* name; const char* scenario; double shift, psnr, tvg; };
  for (const Run& r : {Run{"flat1", "world: {relief: none}\nflight: {reverse: false}\n", 0.5, 30.0, 0.2},
                       Run{"hills1", "world: {relief: hills}\nflight: {reverse: false}\n", 1.5, 25.0, -0.4},
                       Run{"hills_rev", "world: {relief: hills}\nflight: {reverse: true}\n", 2.5, 20.0, NAN}}) {
    const std::string run_dir = dir + "/" + r.name;
    fs::create_directories(run_dir + "/flight/truth");
    fs::create_directories(run_dir + "/result");
    testing::WriteFile(run_dir + "/flight/truth/scenario.yaml", r.scenario);
    std::ostringstream json;
    json << "{\n  \"truth_dir\": \"" << run_dir << "/flight/truth\",\n  \"mosaic\": {\n    \"abs_shift_m\": " << r.shift
         << ",\n    \"psnr_db\": " << r.psnr << ",\n    \"ssim_index\": null\n  }";
    if (std::isfinite(r.tvg)) json << ",\n  \"sync\": {\"t_vg_error_s\": " << r.tvg << "}";
    json << "\n}\n";
    testing::WriteFile(run_dir + "/result/eval.json", json.str());
  }
  EvalSuiteArgs args;
  args.inputs = {dir};
  ASSERT_EQ(RunEvalSuite(args), 0);
  std::ifstream md(dir + "/suite.md");
  std::stringstream text;
  text << md.rdbuf();
  const std::string table = text.str();
  EXPECT_NE(table.find("| flat1 | flat forward | - | 0.500 | - | 30.00 | - |"), std::string::npos) << table;
  EXPECT_NE(table.find("| hills_rev | hilly reversed | - | 2.500 |"), std::string::npos) << table;
  EXPECT_NE(table.find("| -0.400 |"), std::string::npos) << table;
  for (const char* key : {"abs_shift_m", "psnr_db", "t_vg_error_s"})
    EXPECT_TRUE(fs::exists(dir + "/suite_better_than_" + std::string(key) + ".png")) << key;
  EXPECT_FALSE(fs::exists(dir + "/suite_better_than_ssim_index.png"));  // only nulls
  EXPECT_FALSE(fs::exists(dir + "/suite_better_than_ate_rmse_m.png"));  // absent
  const cv::Mat plot = cv::imread(dir + "/suite_better_than_abs_shift_m.png");
  EXPECT_EQ(plot.cols, 900);
  const SuiteRun run = ReadSuiteRun(dir + "/hills1/result/eval.json", "hills1");
  EXPECT_EQ(run.group, "hilly forward");
  EXPECT_DOUBLE_EQ(run.values[1], 1.5);  // kSuiteMetrics[1] is mosaic.abs_shift_m
  testing::WriteFile(dir + "/bad.json", "{\"mosaic\": {\"psnr_db\": [1, 2]}}\n");
  EXPECT_THROW(ReadSuiteRun(dir + "/bad.json", "bad"), InputError);
  testing::WriteFile(dir + "/broken.json", "{\"mosaic\": \n");
  EXPECT_THROW(ReadSuiteRun(dir + "/broken.json", "broken"), InputError);
  EvalSuiteArgs empty;
  empty.inputs = {testing::MakeTempDir("eval_suite_empty")};
  EXPECT_THROW(RunEvalSuite(empty), InputError);
}

TEST(EvalCommandSimulated, DISABLED_TruthAgainstItself) {
  const char* flight = std::getenv("ORTHOFUSE_EVAL_FLIGHT");
  if (flight == nullptr) GTEST_SKIP() << "ORTHOFUSE_EVAL_FLIGHT not set";
  const std::string out = testing::MakeTempDir("eval_simulated");
  EvalArgs a{flight, out, std::string(flight) + "/truth/ortho.tif", out};
  // The truth poses as keyframes: every 10th frame.
  std::ifstream in(std::string(flight) + "/truth/poses.csv");
  std::ofstream kf(out + "/keyframes.csv");
  std::string line;
  std::getline(in, line);
  kf << "time,lat,lon,alt,qw,qx,qy,qz\n";
  for (int i = 0; std::getline(in, line); ++i) {
    if (i % 10 != 0) continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
    kf << f[0] << "," << f[8] << "," << f[9] << "," << f[10] << "," << f[4] << "," << f[5] << ","
       << f[6] << "," << f[7] << "\n";
  }
  kf.close();
  ASSERT_EQ(RunEval(a), 0);
  const std::string json = ReadText(out + "/eval.json");
  EXPECT_LT(JsonNumber(json, "abs_shift_m"), 0.01);
  EXPECT_GE(JsonNumber(json, "ssim_index"), 0.999);
  EXPECT_LT(JsonNumber(json, "abs_position_max_m"), 0.01);
}

}  // namespace
}  // namespace orthofuse
