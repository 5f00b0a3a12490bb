#include "app/eval/raster_eval.h"

#include <gdal_priv.h>
#include <gdal_utils.h>
#include <gtest/gtest.h>
#include <ogr_spatialref.h>
#include <opencv2/imgproc.hpp>

#include <chrono>
#include <cmath>
#include <functional>
#include <string>

#include "blender/gdal_env.h"
#include "app/eval/raster_eval_metrics.h"
#include "core/base/input_error.h"
#include "app/sim/procedural_ground.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

// On the tile grid: 25.6 m tiles at 0.1 m GSD, so tile borders fall on multiples of 256 px.
constexpr double kX0 = 25.6 * 19532;   // easting of the truth's left edge (UTM 49N)
constexpr double kY0 = 25.6 * 175782;  // northing of its top edge
constexpr double kGsd = 0.1;

const cv::Mat& Ground() {
  static const cv::Mat ground = [] {
    ProceduralGroundOptions o;
    o.width_px = 1024;
    o.height_px = 768;
    o.gsd_m = kGsd;
    o.seed = 7;
    return MakeProceduralGround(o);
  }();
  return ground;
}

// Writes BGR (+ optional alpha) as a GeoTIFF with its top-left corner at (x0, y0) metres;
// epsg 0 writes no georeference at all.
std::string WriteTiff(const std::string& path, const cv::Mat& bgr, double x0, double y0,
                      int epsg = 32649, const cv::Mat& alpha = cv::Mat()) {
  EnsureGdalRegistered();
  const int bands = alpha.empty() ? 3 : 4;
  GDALDriver* gtiff = GetGDALDriverManager()->GetDriverByName("GTiff");
  GDALDatasetUniquePtr ds(gtiff->Create(path.c_str(), bgr.cols, bgr.rows, bands, GDT_Byte, nullptr));
  EXPECT_TRUE(ds);
  if (epsg != 0) {
    double gt[6] = {x0, kGsd, 0, y0, 0, -kGsd};
    ds->SetGeoTransform(gt);
    OGRSpatialReference srs;
    srs.importFromEPSG(epsg);
    ds->SetSpatialRef(&srs);
  }
  int map[3] = {3, 2, 1};
  EXPECT_EQ(ds->RasterIO(GF_Write, 0, 0, bgr.cols, bgr.rows, bgr.data, bgr.cols, bgr.rows, GDT_Byte,
                         3, map, 3, static_cast<GSpacing>(bgr.step), 1, nullptr),
            CE_None);
  if (!alpha.empty()) {
    GDALRasterBand* a = ds->GetRasterBand(4);
    a->SetColorInterpretation(GCI_AlphaBand);
    EXPECT_EQ(a->RasterIO(GF_Write, 0, 0, alpha.cols, alpha.rows, alpha.data, alpha.cols,
                          alpha.rows, GDT_Byte, 0, static_cast<GSpacing>(alpha.step), nullptr),
              CE_None);
  }
  return path;
}

cv::Mat WithNoise(const cv::Mat& bgr, double sigma, uint64_t seed) {
  cv::Mat noise(bgr.size(), CV_16SC3);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, sigma);
  cv::Mat out;
  cv::add(bgr, noise, out, cv::noArray(), CV_8UC3);
  return out;
}

class RasterEvalTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("raster_eval");
    truth_ = WriteTiff(dir_ + "/ortho.tif", Ground(), kX0, kY0);
  }
  std::string dir_, truth_;
};

TEST_F(RasterEvalTest, TruthAgainstItselfIsPerfect) {
  const MosaicEval e = EvaluateMosaic(truth_, truth_, MosaicEvalOptions());
  EXPECT_NEAR(e.abs_shift_px.x, 0.0, 0.01);
  EXPECT_NEAR(e.abs_shift_px.y, 0.0, 0.01);
  EXPECT_NEAR(e.abs_shift_m, 0.0, 0.001);
  EXPECT_DOUBLE_EQ(e.coverage_fraction, 1.0);
  EXPECT_GE(e.psnr_db, 60.0);
  EXPECT_LE(e.psnr_db, MosaicEval::kMaxPsnrDb);
  EXPECT_GE(e.ssim, 0.999);
  EXPECT_GT(e.patches_valid, 30);
  EXPECT_LT(e.local_rmse_px, 0.01);
  EXPECT_NEAR(e.seam_score, 1.0, 1e-6);
  EXPECT_NEAR(e.gsd_m, 0.1, 1e-12);
  EXPECT_EQ(e.width_px, 1024);
}

TEST_F(RasterEvalTest, KnownGeoreferenceShiftIsMeasuredInMetres) {
  // The same ground drawn 1.2 m east and 0.9 m north of where it is: |shift| = 1.5 m.
  const std::string mosaic = WriteTiff(dir_ + "/shifted.tif", Ground(), kX0 + 1.2, kY0 + 0.9);
  const MosaicEval e = EvaluateMosaic(mosaic, truth_, MosaicEvalOptions());
  EXPECT_NEAR(e.abs_shift_m, 1.50, 0.05);
  EXPECT_NEAR(e.abs_shift_east_m, 1.20, 0.02);
  EXPECT_NEAR(e.abs_shift_north_m, 0.90, 0.02);
  EXPECT_NEAR(e.abs_shift_px.x, 12.0, 0.1);
  EXPECT_NEAR(e.abs_shift_px.y, -9.0, 0.1);
  EXPECT_NEAR(e.coverage_fraction, (1.0 - 12.0 / 1024) * (1.0 - 9.0 / 768), 0.005);
  EXPECT_LT(e.local_rmse_px, 0.1);  // a pure shift has no local distortion
  EXPECT_NEAR(e.abs_rmse_m, 1.50, 0.05);  // every patch is off by the shift
  EXPECT_GT(e.psnr_db, 40.0);       // aligned back, only interpolation differs
  EXPECT_GT(e.ssim, 0.99);
}

TEST_F(RasterEvalTest, SubpixelShiftIsRecovered) {
  // 0.37 px east, 0.55 px south, through GDAL's bilinear resampling.
  const std::string mosaic =
      WriteTiff(dir_ + "/subpx.tif", Ground(), kX0 + 0.037, kY0 - 0.055);
  const MosaicEval e = EvaluateMosaic(mosaic, truth_, MosaicEvalOptions());
  EXPECT_NEAR(e.abs_shift_px.x, 0.37, 0.05);
  EXPECT_NEAR(e.abs_shift_px.y, 0.55, 0.05);
}

TEST_F(RasterEvalTest, LocalDistortionShowsOnlyInTheWarpedQuadrant) {
  cv::Mat distorted = Ground().clone();
  const cv::Rect quadrant(0, 0, 512, 384);
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, 3, 0, 1, 0);  // 3 px right
  cv::Mat moved;
  cv::warpAffine(Ground(), moved, m, Ground().size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  moved(quadrant).copyTo(distorted(quadrant));
  const std::string mosaic = WriteTiff(dir_ + "/distorted.tif", distorted, kX0, kY0);
  const MosaicEval e = EvaluateMosaic(mosaic, truth_, MosaicEvalOptions());
  EXPECT_LT(e.abs_shift_m, 0.02);
  const double inside = LocalShiftRmsePx(e.patches, quadrant);
  const double right = LocalShiftRmsePx(e.patches, cv::Rect(512, 0, 512, 768));
  const double below = LocalShiftRmsePx(e.patches, cv::Rect(0, 384, 1024, 384));
  EXPECT_GT(inside, 1.0);
  EXPECT_NEAR(inside, 3.0, 0.15);
  EXPECT_LT(right, 0.1);
  EXPECT_LT(below, 0.1);
  EXPECT_GT(e.local_rmse_px, 1.0);
  EXPECT_NEAR(e.local_max_px, 3.0, 0.2);
  EXPECT_NEAR(e.local_rmse_m, e.local_rmse_px * 0.1, 1e-9);
  EXPECT_NEAR(e.abs_rmse_px, e.local_rmse_px, 0.05);  // no global shift: absolute = local
}

TEST_F(RasterEvalTest, SeamScoreIsOneWhenSeamlessAndHighWithTileSteps) {
  const std::string seamless = WriteTiff(dir_ + "/noisy.tif", WithNoise(Ground(), 3.0, 1), kX0, kY0);
  const MosaicEval a = EvaluateMosaic(seamless, truth_, MosaicEvalOptions());
  EXPECT_NEAR(a.seam_score, 1.0, 0.1);
  EXPECT_GT(a.seam_pixels, 2000);

  cv::Mat stepped = Ground().clone();
  for (int r = 0; r * 256 < stepped.rows; ++r) {
    for (int c = 0; c * 256 < stepped.cols; ++c) {
      if ((r + c) % 2 == 0) continue;
      const cv::Rect tile = cv::Rect(c * 256, r * 256, 256, 256) & cv::Rect(0, 0, 1024, 768);
      stepped(tile) += cv::Scalar(12, 12, 12);
    }
  }
  const std::string steps = WriteTiff(dir_ + "/steps.tif", WithNoise(stepped, 3.0, 1), kX0, kY0);
  const MosaicEval b = EvaluateMosaic(steps, truth_, MosaicEvalOptions());
  EXPECT_GT(b.seam_score, 2.0);
  EXPECT_NEAR(b.abs_shift_m, 0.0, 0.01);
}

TEST_F(RasterEvalTest, AlphaIsCoverage) {
  cv::Mat alpha(Ground().size(), CV_8UC1, cv::Scalar(255));
  alpha(cv::Rect(0, 0, 512, 768)) = 0;  // left half missing
  const std::string mosaic = WriteTiff(dir_ + "/half.tif", Ground(), kX0, kY0, 32649, alpha);
  const MosaicEval e = EvaluateMosaic(mosaic, truth_, MosaicEvalOptions());
  EXPECT_NEAR(e.coverage_fraction, 0.5, 0.002);
  EXPECT_NEAR(e.covered_area_m2, 512 * 768 * 0.01, 10.0);
  EXPECT_NEAR(e.abs_shift_m, 0.0, 0.01);
  EXPECT_GE(e.ssim, 0.999);
}

TEST_F(RasterEvalTest, MosaicInAnotherCrsIsWarped) {
  // The truth reprojected to Web Mercator by GDAL: still no shift after warping back.
  EnsureGdalRegistered();
  const std::string merc = dir_ + "/merc.tif";
  GDALDatasetUniquePtr src(GDALDataset::Open(truth_.c_str(), GDAL_OF_RASTER));
  const char* argv[] = {"-t_srs", "EPSG:3857", "-r", "bilinear", "-dstalpha", nullptr};
  GDALWarpAppOptions* wo = GDALWarpAppOptionsNew(const_cast<char**>(argv), nullptr);
  GDALDatasetH in = GDALDataset::ToHandle(src.get());
  GDALDatasetH out = GDALWarp(merc.c_str(), nullptr, 1, &in, wo, nullptr);
  GDALWarpAppOptionsFree(wo);
  ASSERT_NE(out, nullptr);
  GDALClose(out);
  const MosaicEval e = EvaluateMosaic(merc, truth_, MosaicEvalOptions());
  EXPECT_LT(e.abs_shift_m, 0.02);
  EXPECT_GT(e.coverage_fraction, 0.98);
  EXPECT_GT(e.ssim, 0.9);
}

void ExpectInputError(const std::string& mosaic, const std::string& truth,
                      const std::string& needle) {
  try {
    EvaluateMosaic(mosaic, truth, MosaicEvalOptions());
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST_F(RasterEvalTest, BadInputsNameTheFile) {
  const std::string bare = WriteTiff(dir_ + "/bare.tif", Ground(), 0, 0, /*epsg=*/0);
  ExpectInputError(bare, truth_, "bare.tif: mosaic: no georeference");
  ExpectInputError(truth_, bare, "bare.tif: truth ortho: no georeference");
  ExpectInputError(truth_, dir_ + "/nope/ortho.tif", "nope/ortho.tif: truth ortho not found");
  ExpectInputError(testing::WriteFile(dir_ + "/junk.tif", "not a tiff"), truth_,
                   "junk.tif: mosaic: GDAL cannot read it");
  const std::string far = WriteTiff(dir_ + "/far.tif", Ground(), kX0 + 5000, kY0);
  ExpectInputError(far, truth_, "far.tif: mosaic does not overlap");
}

TEST(MaskedSsim, IdenticalIsOneAndNoiseLowersIt) {
  cv::Mat a;
  cv::cvtColor(Ground(), a, cv::COLOR_BGR2GRAY);
  a.convertTo(a, CV_32F);
  const cv::Mat mask(a.size(), CV_8UC1, cv::Scalar(255));
  EXPECT_NEAR(MaskedSsim(a, a, mask), 1.0, 1e-6);
  cv::Mat noise(a.size(), CV_32F);
  cv::RNG(3).fill(noise, cv::RNG::NORMAL, 0.0, 20.0);
  EXPECT_LT(MaskedSsim(a, a + noise, mask), 0.8);
  EXPECT_TRUE(std::isnan(MaskedSsim(a, a, cv::Mat::zeros(a.size(), CV_8UC1))));
}

// Timing on a full 4000x3000 truth (not a unit test; run with
// --gtest_also_run_disabled_tests and read the log). Results are in docs/evaluation.md.
TEST(RasterEvalTiming, DISABLED_FullSizeOrtho) {
  const std::string dir = testing::MakeTempDir("raster_eval_timing");
  ProceduralGroundOptions o;  // 4000 x 3000 at 0.1 m
  const cv::Mat ground = MakeProceduralGround(o);
  const std::string truth = WriteTiff(dir + "/ortho.tif", ground, kX0, kY0);
  const std::string mosaic = WriteTiff(dir + "/mosaic.tif", WithNoise(ground, 3.0, 2),
                                       kX0 + 1.2, kY0 + 0.9);
  const auto t0 = std::chrono::steady_clock::now();
  const MosaicEval e = EvaluateMosaic(mosaic, truth, MosaicEvalOptions());
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("4000x3000: %.2f s; %s\n", s, e.BriefReport().c_str());
  EXPECT_NEAR(e.abs_shift_m, 1.5, 0.05);
  cv::Mat a, b;
  cv::cvtColor(ground, a, cv::COLOR_BGR2GRAY);
  a.convertTo(a, CV_32F);
  cv::GaussianBlur(a, b, cv::Size(3, 3), 0.8);
  const cv::Mat mask(a.size(), CV_8UC1, cv::Scalar(255));
  auto timed = [](const char* what, const std::function<double()>& f) {
    const auto t = std::chrono::steady_clock::now();
    const double v = f();
    std::printf("  %s = %.4f in %.3f s\n", what, v,
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count());
  };
  timed("SSIM", [&] { return MaskedSsim(a, b, mask); });
  timed("PSNR", [&] { return MaskedPsnrDb(a, b, mask); });
  timed("shift", [&] { double r; return MaskedPhaseShift(a, b, mask, 1024, &r).x; });
  timed("seam", [&] { int64_t n; return SeamScore(a, b, mask, cv::Mat::zeros(a.size(), CV_8UC1) | (cv::Mat::eye(a.size(), CV_8UC1) * 255), &n); });
}

}  // namespace
}  // namespace orthofuse
