#include "blender/tiled_blender.h"

#include <chrono>
#include <cstring>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>

#include <Eigen/Geometry>

#include <glog/logging.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace orthofuse {
namespace {

// Deterministic texture (seeded blurred noise) with a per-patch brightness shift, so that
// overlapping patches disagree and the blend has real seams to hide.
cv::Mat Texture(cv::Size size, uint64_t seed, double shift) {
  cv::Mat noise(size, CV_32FC3);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
  cv::Mat out;
  noise.convertTo(out, CV_8UC3, 255.0 * 2.0, -255.0 * 0.5 + shift);
  return out;
}

// Looking straight down: camera x = east, y = south, z = down (world ENU).
Eigen::Matrix3d NadirWorldRCam() {
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  return r;
}

Eigen::Matrix3d Intrinsics(cv::Size size, double f) {
  Eigen::Matrix3d k;
  k << f, 0, (size.width - 1) / 2.0, 0, f, (size.height - 1) / 2.0, 0, 0, 1;
  return k;
}

// Smooth weight falling to 0 at the borders (the nadir KeyframeWeight).
cv::Mat SmoothWeight(cv::Size size) {
  return KeyframeWeight(size, Intrinsics(size, 500.0), NadirWorldRCam(), 25.0,
                        KeyframeWeightOptions());
}

struct Patch {
  cv::Mat bgr, weight;
  cv::Point offset;
};

std::vector<Patch> ThreePatches() {
  std::vector<Patch> patches;
  const cv::Size sa(500, 420), sb(520, 480), sc(600, 400);
  patches.push_back({Texture(sa, 11, 0.0), SmoothWeight(sa), cv::Point(-20, 10)});
  patches.push_back({Texture(sb, 12, 40.0), SmoothWeight(sb), cv::Point(250, 203)});
  patches.push_back({Texture(sc, 13, -30.0), SmoothWeight(sc), cv::Point(97, 380)});
  return patches;
}

// The 3x3 tiles at (0..2, 0..2) assembled into one 768x768 BGRA image.
cv::Mat Assemble(const TiledBlender& blender) {
  cv::Mat canvas(768, 768, CV_8UC4);
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) {
      blender.CollapseTile(col, row).copyTo(canvas(cv::Rect(col * 256, row * 256, 256, 256)));
    }
  }
  return canvas;
}

int MaxDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  double max_value = 0.0;
  cv::minMaxLoc(diff.reshape(1), nullptr, &max_value);
  return static_cast<int>(max_value);
}

// Max difference over all tiles of two blenders (the union of their tiles).
int MaxTileDiff(const TiledBlender& a, const TiledBlender& b) {
  std::vector<TileKey> keys = a.Tiles();
  const std::vector<TileKey> more = b.Tiles();
  keys.insert(keys.end(), more.begin(), more.end());
  int worst = 0;
  for (const TileKey& k : keys) {
    worst = std::max(worst, MaxDiff(a.CollapseTile(k.col, k.row), b.CollapseTile(k.col, k.row)));
  }
  return worst;
}

// (a) The tiled mosaic equals one untiled 768x768 canvas, tile borders included.
TEST(TiledBlenderTest, TilesAreSeamless) {
  TiledBlender blender{TiledBlender::Options()};
  MultibandTile::Options canvas_options;
  canvas_options.tile_size_px = 768;
  MultibandTile canvas(canvas_options, cv::Point(0, 0));
  int64_t id = 0;
  for (const Patch& p : ThreePatches()) {
    ASSERT_FALSE(blender.AddKeyframe(id++, p.bgr, p.weight, p.offset).empty());
    ASSERT_TRUE(canvas.AddContribution(p.bgr, p.weight, p.offset));
  }
  const cv::Mat tiled = Assemble(blender), single = canvas.Collapse();
  const int max_diff = MaxDiff(tiled, single);
  EXPECT_LE(max_diff, 1);
  LOG(INFO) << "tiled vs single canvas: max difference " << max_diff;
  std::printf("tiled vs single canvas: max difference %d\n", max_diff);
  // The rows and columns on both sides of every inner tile border, explicitly.
  for (int border : {255, 256, 511, 512}) {
    EXPECT_LE(MaxDiff(tiled.col(border), single.col(border)), 1) << "col " << border;
    EXPECT_LE(MaxDiff(tiled.row(border), single.row(border)), 1) << "row " << border;
  }
  // Most of the 3x3 tiles are covered (the patches leave two corners empty).
  EXPECT_GT(cv::countNonZero(tiled.reshape(1, 768 * 768).col(3)), 650 * 650);
  EXPECT_EQ(blender.num_keyframes(), 3u);
}

// (b) Re-blend: updating a keyframe equals blending the new version from scratch.
TEST(TiledBlenderTest, UpdateEqualsFromScratch) {
  std::vector<Patch> patches = ThreePatches();
  TiledBlender incremental{TiledBlender::Options()};
  for (int i = 0; i < 3; ++i) {
    incremental.AddKeyframe(i, patches[i].bgr, patches[i].weight, patches[i].offset);
  }
  TiledBlender original{TiledBlender::Options()};
  for (int i = 0; i < 3; ++i) {
    original.AddKeyframe(i, patches[i].bgr, patches[i].weight, patches[i].offset);
  }
  Patch moved = patches[1];
  moved.offset += cv::Point(37, -21);
  const std::vector<TileKey> dirty =
      incremental.UpdateKeyframe(1, moved.bgr, moved.weight, moved.offset);
  EXPECT_TRUE(std::is_sorted(dirty.begin(), dirty.end()));
  EXPECT_NE(std::find(dirty.begin(), dirty.end(), TileKey{1, 1}), dirty.end());
  EXPECT_EQ(std::find(dirty.begin(), dirty.end(), TileKey{-1, -1}), dirty.end());

  TiledBlender scratch{TiledBlender::Options()};
  scratch.AddKeyframe(0, patches[0].bgr, patches[0].weight, patches[0].offset);
  scratch.AddKeyframe(1, moved.bgr, moved.weight, moved.offset);
  scratch.AddKeyframe(2, patches[2].bgr, patches[2].weight, patches[2].offset);
  EXPECT_EQ(incremental.Tiles(), scratch.Tiles());
  EXPECT_LE(MaxTileDiff(incremental, scratch), 1);

  // Remove then re-add the original B: back to the original mosaic.
  incremental.RemoveKeyframe(1);
  EXPECT_EQ(incremental.num_keyframes(), 2u);
  incremental.AddKeyframe(1, patches[1].bgr, patches[1].weight, patches[1].offset);
  EXPECT_LE(MaxTileDiff(incremental, original), 1);
}

// Removing everything leaves no tiles; unknown ids and bad inputs change nothing.
TEST(TiledBlenderTest, RemoveAllDropsTiles) {
  TiledBlender blender{TiledBlender::Options()};
  const std::vector<Patch> patches = ThreePatches();
  for (int i = 0; i < 3; ++i) {
    blender.AddKeyframe(i, patches[i].bgr, patches[i].weight, patches[i].offset);
  }
  EXPECT_TRUE(blender.HasTile(-1, 0));  // patch A reaches x = -20 (and the apron)
  EXPECT_FALSE(blender.HasTile(5, 5));
  EXPECT_FALSE(blender.TakeDirtyTiles().empty());
  EXPECT_TRUE(blender.TakeDirtyTiles().empty());
  EXPECT_TRUE(blender.AddKeyframe(0, patches[0].bgr, patches[0].weight, cv::Point()).empty());
  EXPECT_TRUE(blender.RemoveKeyframe(42).empty());
  EXPECT_TRUE(
      blender.AddKeyframe(7, patches[0].bgr, cv::Mat(3, 3, CV_32FC1), cv::Point()).empty());
  for (int i = 0; i < 3; ++i) EXPECT_FALSE(blender.RemoveKeyframe(i).empty());
  EXPECT_EQ(blender.num_tiles(), 0u);
  EXPECT_EQ(blender.CollapseTile(1, 1).at<cv::Vec4b>(10, 10), cv::Vec4b(0, 0, 0, 0));
  EXPECT_EQ(blender.TileIndex(-1), -1);
  EXPECT_EQ(blender.TileIndex(-256), -1);
  EXPECT_EQ(blender.TileIndex(-257), -2);
  EXPECT_EQ(blender.TileIndex(256), 1);
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// The blender adds band 0 in strips (PyramidBuilder::BuildCoarse + ForEachBand0Strip): every
// tile's accumulators must equal, bit for bit, those of a tile fed the whole pyramid
// (Build), for several band counts, 8-bit and float patches, added and removed.
TEST(TiledBlenderTest, StripwiseBandZeroIsBitIdenticalToTheWholePyramid) {
  const std::string dir = ::testing::TempDir() + "/stripwise_band0";
  std::filesystem::create_directories(dir);
  std::vector<Patch> patches = ThreePatches();
  cv::Mat float_bgr;
  patches[2].bgr.convertTo(float_bgr, CV_32FC3, 1.0, 0.25);
  patches.push_back({float_bgr, patches[2].weight, cv::Point(-301, -77)});
  for (int bands : {2, 3, 5}) {
    TiledBlender::Options options;
    options.tile.num_bands = bands;
    TiledBlender blender(options);
    for (size_t i = 0; i < patches.size(); ++i) {
      blender.AddKeyframe(static_cast<int64_t>(i), patches[i].bgr, patches[i].weight, patches[i].offset);
    }
    blender.RemoveKeyframe(1);  // a subtraction too
    int compared = 0;
    for (const TileKey& key : blender.Tiles()) {
      MultibandTile whole(options.tile, cv::Point(256 * key.col, 256 * key.row));
      auto pyramid = [&](size_t i) {
        return BuildContributionPyramid(patches[i].bgr, patches[i].weight, patches[i].offset, bands);
      };
      for (size_t i = 0; i < patches.size(); ++i) whole.AddPyramid(pyramid(i), +1.0);
      whole.AddPyramid(pyramid(1), -1.0);  // no-op where patch 1 does not reach
      std::string error;
      int64_t bytes = 0;
      ASSERT_TRUE(blender.FindTile(key.col, key.row)->Serialize(dir + "/a", &error, &bytes)) << error;
      ASSERT_TRUE(whole.Serialize(dir + "/b", &error, &bytes)) << error;
      EXPECT_EQ(ReadBytes(dir + "/a"), ReadBytes(dir + "/b"))
          << bands << " bands, tile " << key.col << "," << key.row;
      ++compared;
    }
    EXPECT_GT(compared, 9) << bands << " bands";
  }
  std::filesystem::remove_all(dir);
}

TEST(TiledBlenderTest, OptionsCheckNamesTheField) {
  TiledBlender::Options options;
  std::string reason;
  EXPECT_TRUE(options.Check(&reason));
  options.tile.num_bands = 12;
  EXPECT_FALSE(options.Check(&reason));
  EXPECT_EQ(reason.rfind("tile.num_bands", 0), 0u) << reason;

  const auto expect_rejected = [](KeyframeWeightOptions o, const std::string& field) {
    std::string why;
    EXPECT_FALSE(o.Check(&why)) << field;
    EXPECT_EQ(why.rfind(field, 0), 0u) << why;
  };
  KeyframeWeightOptions w;
  EXPECT_TRUE(w.Check(&reason));
  w.centre_power = -1;
  expect_rejected(w, "centre_power");
  w = KeyframeWeightOptions();
  w.incidence_power = std::nan("");
  expect_rejected(w, "incidence_power");
  w = KeyframeWeightOptions();
  w.gsd_power = -0.5;
  expect_rejected(w, "gsd_power");
  w = KeyframeWeightOptions();
  w.gsd_ref_m = 0.0;
  expect_rejected(w, "gsd_ref_m");
  w = KeyframeWeightOptions();
  w.max_gsd_gain = 0.5;
  expect_rejected(w, "max_gsd_gain");
}

// Adaptive weights: centre > border, nadir > oblique, low > high (up to the gain cap).
TEST(KeyframeWeightTest, FollowsCentreIncidenceAndResolution) {
  const cv::Size size(640, 480);
  const Eigen::Matrix3d k = Intrinsics(size, 500.0);
  KeyframeWeightOptions options;
  options.gsd_ref_m = 0.05;  // = 25 m / 500 px at the nadir centre
  const cv::Mat w = KeyframeWeight(size, k, NadirWorldRCam(), 25.0, options);
  ASSERT_EQ(w.type(), CV_32FC1);
  const float centre = w.at<float>(240, 320);
  EXPECT_NEAR(centre, 1.0, 1e-4);
  EXPECT_LT(w.at<float>(0, 320), 0.01f);
  EXPECT_LT(w.at<float>(240, 0), 0.01f);
  EXPECT_NEAR(w.at<float>(100, 100), w.at<float>(379, 539), 1e-5);  // symmetric
  // 30 degrees of pitch: the centre ray meets the ground at 30 degrees incidence.
  const Eigen::Matrix3d pitch =
      Eigen::AngleAxisd(30.0 * M_PI / 180.0, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const cv::Mat oblique = KeyframeWeight(size, k, NadirWorldRCam() * pitch, 25.0, options);
  const double c30 = std::cos(30.0 * M_PI / 180.0);
  // cos^2 from the incidence term, cos^2 from the footprint; the pixel is 0.5 px off axis.
  EXPECT_NEAR(oblique.at<float>(240, 320), std::pow(c30, 4.0), 2e-3);
  // Half the height: twice the resolution, twice the weight; 1/20 the height: capped at 4.
  EXPECT_NEAR(KeyframeWeight(size, k, NadirWorldRCam(), 12.5, options).at<float>(240, 320),
              2.0, 1e-3);
  EXPECT_NEAR(KeyframeWeight(size, k, NadirWorldRCam(), 1.25, options).at<float>(240, 320),
              4.0, 1e-3);
  // Looking at the horizon and above: zero weight for rays that miss the ground.
  const Eigen::Matrix3d up =
      Eigen::AngleAxisd(M_PI / 2.0, Eigen::Vector3d::UnitX()).toRotationMatrix();
  EXPECT_EQ(KeyframeWeight(size, k, NadirWorldRCam() * up, 25.0, options).at<float>(0, 320),
            0.0f);
  EXPECT_TRUE(KeyframeWeight(size, k, NadirWorldRCam(), -1.0, options).empty());
}

// CollapseTile() hands out the collapse made during AddKeyframe/RemoveKeyframe/UpdateKeyframe
// (the fused collapse); it is MultibandTile::Collapse() of the tile byte for byte, also after
// a removal, after an update (whose removal part is collapsed the usual way) and on a second
// call.
TEST(TiledBlenderTest, FusedCollapseIsTheTilesCollapse) {
  std::vector<Patch> patches = ThreePatches();
  cv::Mat float_bgr;
  patches[1].bgr.convertTo(float_bgr, CV_32FC3, 1.0, 0.5);
  patches[1].bgr = float_bgr;
  // A patch whose region starts at a tile row (the row above is touched only through its
  // coarse bands' margins, no strip reaches it) and ends inside a tile row (begun by the
  // strips, finished after them): both finished after the strips, in the same columns.
  {
    const cv::Size size(700, 200);
    Patch p{Texture(size, 9, 20.0), cv::Mat(size, CV_32FC1), cv::Point(40, 256 + 70)};
    cv::randu(p.weight, 0.2, 1.0);
    patches.push_back(p);
  }
  for (int bands : {2, 3, 5}) {
    TiledBlender::Options options;
    options.tile.num_bands = bands;
    TiledBlender blender(options);
    int compared = 0;
    auto check = [&](const std::vector<TileKey>& keys, const std::string& step) {
      for (const TileKey& key : keys) {
        const MultibandTile* tile = blender.FindTile(key.col, key.row);
        const cv::Mat expected = tile ? tile->Collapse() : cv::Mat(256, 256, CV_8UC4, cv::Scalar::all(0));
        for (int call = 0; call < 2; ++call) {
          const cv::Mat actual = blender.CollapseTile(key.col, key.row);
          ASSERT_EQ(0, std::memcmp(expected.data, actual.data, expected.total() * expected.elemSize()))
              << bands << " bands, " << step << ", tile " << key.col << "," << key.row << ", call " << call;
        }
        ++compared;
      }
    };
    for (size_t i = 0; i < patches.size(); ++i) {
      check(blender.AddKeyframe(static_cast<int64_t>(i), patches[i].bgr, patches[i].weight,
                                patches[i].offset), "add " + std::to_string(i));
    }
    check(blender.UpdateKeyframe(0, patches[0].bgr, patches[0].weight, patches[0].offset + cv::Point(300, 41)),
          "update");
    check(blender.RemoveKeyframe(2), "remove");
    EXPECT_GT(compared, 30) << bands << " bands";
  }
}

// The SSE2 path of KeyframeWeight gives the scalar formula's weights exactly (odd widths for
// the scalar tail, tilted views with rays above the horizon, exponents 0, 1, 2 and 1.5).
TEST(KeyframeWeightTest, VectorPathEqualsTheScalarFormula) {
  const cv::Size size(333, 121);
  const Eigen::Matrix3d k = Intrinsics(size, 180.0);
  for (double tilt_deg : {0.0, 35.0, 80.0}) {
    const Eigen::Matrix3d r = NadirWorldRCam() *
        Eigen::AngleAxisd(tilt_deg * M_PI / 180.0, Eigen::Vector3d(0.6, 0.8, 0.0)).toRotationMatrix();
    for (const auto& [k_pow, g_pow] : {std::pair{2.0, 1.0}, {0.0, 2.0}, {1.0, 0.0}, {1.5, 1.0}}) {
      KeyframeWeightOptions o;
      o.incidence_power = k_pow;
      o.gsd_power = g_pow;
      o.gsd_ref_m = 0.07;
      const double height = 30.0;
      const cv::Mat w = KeyframeWeight(size, k, r, height, o);
      ASSERT_EQ(w.size(), size);
      const Eigen::Matrix3d m = r * k.inverse();
      const double f = 180.0;
      auto pow = [](double x, double p) { return p == 0 ? 1.0 : p == 1 ? x : p == 2 ? x * x : std::pow(x, p); };
      int mismatches = 0;
      for (int y = 0; y < size.height; ++y) {
        const double v = (y + 0.5) / size.height * 2.0 - 1.0;
        for (int x = 0; x < size.width; ++x) {
          const double u = (x + 0.5) / size.width * 2.0 - 1.0;
          const Eigen::Vector3d ray = (m.col(2) + m.col(1) * y) + m.col(0) * x;
          const double c = -ray.z() / ray.norm();
          float expected = 0.0f;
          if (c > 1e-6) {
            const double gain = std::min(o.gsd_ref_m / (height / (f * c * c)), o.max_gsd_gain);
            expected = static_cast<float>(std::max(0.0, 1.0 - u * u) * std::max(0.0, 1.0 - v * v) *
                                          pow(c, k_pow) * pow(gain, g_pow));
          }
          if (std::memcmp(&expected, &w.at<float>(y, x), sizeof(float)) != 0) ++mismatches;
        }
      }
      EXPECT_EQ(mismatches, 0) << "tilt " << tilt_deg << ", powers " << k_pow << ", " << g_pow;
    }
  }
}

// Timing of AddKeyframe for a 1920x1080 patch (run with --gtest_also_run_disabled_tests).
TEST(TiledBlenderTest, DISABLED_TimeFullHdKeyframe) {
  const cv::Size size(1920, 1080);
  const cv::Mat bgr = Texture(size, 21, 0.0);
  auto t0 = std::chrono::steady_clock::now();
  const cv::Mat weight = SmoothWeight(size);
  auto t1 = std::chrono::steady_clock::now();
  const auto ms = [](auto a, auto b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
  };
  TiledBlender blender{TiledBlender::Options()};
  const int kRuns = 6;
  double first_ms = 0.0, warm_ms = 0.0;
  for (int i = 0; i < kRuns; ++i) {
    const auto a = std::chrono::steady_clock::now();
    blender.AddKeyframe(i, bgr, weight, cv::Point(100 + 37 * i, -50 + 11 * i));
    (i == 0 ? first_ms : warm_ms) += ms(a, std::chrono::steady_clock::now());
  }
  warm_ms /= kRuns - 1;
  PyramidBuilder builder;
  builder.Build(bgr, weight, cv::Point(3, 5), 5);
  const auto b0 = std::chrono::steady_clock::now();
  builder.Build(bgr, weight, cv::Point(3, 5), 5);
  const double build_ms = ms(b0, std::chrono::steady_clock::now());
  auto t2 = std::chrono::steady_clock::now();
  for (const TileKey& key : blender.TakeDirtyTiles()) blender.CollapseTile(key.col, key.row);
  auto t3 = std::chrono::steady_clock::now();
  std::printf(
      "KeyframeWeight %.1f ms; AddKeyframe first %.1f ms (allocates tiles), warm %.1f ms "
      "(pyramid build %.1f ms); collapse %zu tiles %.1f ms\n",
      ms(t0, t1), first_ms, warm_ms, build_ms, blender.num_tiles(), ms(t2, t3));
}

}  // namespace
}  // namespace orthofuse
