#include "blender/multiband_tile.h"

#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "blender/internal/collapsed_tile_pool.h"
#include "blender/internal/multiband_kernels.h"
#include "blender/tiled_blender.h"

namespace orthofuse {
namespace {

// Deterministic texture: seeded uniform noise, blurred, stretched to about 20..235.
cv::Mat Texture(cv::Size size, uint64_t seed) {
  cv::Mat noise(size, CV_32FC3);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
  cv::Mat u8;
  noise.convertTo(u8, CV_8UC3, 255.0 * 3.0, -255.0);  // blurred noise sits near 0.5
  cv::Mat out;
  u8.convertTo(out, CV_8UC3, 215.0 / 255.0, 20.0);
  return out;
}

// Max |a - b| over the BGR channels of two BGRA tiles within `roi` (tile px).
int MaxBgrDiff(const cv::Mat& bgra, const cv::Mat& bgr, const cv::Rect& roi) {
  cv::Mat colour;
  cv::cvtColor(bgra(roi), colour, cv::COLOR_BGRA2BGR);
  cv::Mat diff;
  cv::absdiff(colour, bgr(roi), diff);
  double max_value = 0.0;
  cv::minMaxLoc(diff.reshape(1), nullptr, &max_value);
  return static_cast<int>(max_value);
}

TEST(MultibandTileTest, OptionsCheckNamesTheField) {
  MultibandTile::Options options;
  std::string reason;
  EXPECT_TRUE(options.Check(&reason));
  options.num_bands = 0;
  EXPECT_FALSE(options.Check(&reason));
  EXPECT_EQ(reason.rfind("num_bands", 0), 0u) << reason;
  options.num_bands = 9;
  EXPECT_FALSE(options.Check(&reason));
  EXPECT_EQ(reason.rfind("num_bands", 0), 0u) << reason;
  options = MultibandTile::Options();
  options.tile_size_px = 100;  // not a multiple of 16 for 5 bands
  EXPECT_FALSE(options.Check(&reason));
  EXPECT_EQ(reason.rfind("tile_size_px", 0), 0u) << reason;
  options = MultibandTile::Options();
  options.alpha_weight_eps = 0.0;
  EXPECT_FALSE(options.Check(&reason));
  EXPECT_EQ(reason.rfind("alpha_weight_eps", 0), 0u) << reason;
}

TEST(MultibandTileTest, ApronFollowsTheCollapseFootprint) {
  EXPECT_EQ(MultibandTile::ApronPx(1), 0);
  EXPECT_EQ(MultibandTile::ApronPx(2), 2);
  EXPECT_EQ(MultibandTile::ApronPx(3), 8);
  EXPECT_EQ(MultibandTile::ApronPx(5), 32);
  EXPECT_EQ(MultibandTile::ApronPx(8), 256);
  MultibandTile tile(MultibandTile::Options(), cv::Point(256, -512));
  EXPECT_EQ(tile.ExtendedRegion(), cv::Rect(224, -544, 320, 320));
  EXPECT_EQ(tile.CoreRegion(), cv::Rect(256, -512, 256, 256));
  // Each band stores only what the collapse of the core reads.
  EXPECT_EQ(tile.BandRegion(0), cv::Rect(256, -512, 256, 256));
  EXPECT_EQ(tile.BandRegion(1), cv::Rect(127, -257, 130, 130));
  EXPECT_EQ(tile.BandRegion(2), cv::Rect(62, -130, 68, 68));
  EXPECT_EQ(tile.BandRegion(4), cv::Rect(14, -34, 20, 20));
  EXPECT_LT(tile.MemoryBytes(), size_t{1500} << 10);  // 88 756 px of 16 bytes
}

TEST(MultibandTileTest, CollapsedTileBuffersAreReused) {
  const uchar* first = nullptr;
  {
    cv::Mat a = NewCollapsedTile(256);
    ASSERT_EQ(a.size(), cv::Size(256, 256));
    ASSERT_EQ(a.type(), CV_8UC4);
    first = a.data;
    cv::Mat held = a;  // a second reference: the buffer is not free yet
    a.release();
    cv::Mat b = NewCollapsedTile(256);
    EXPECT_NE(b.data, first);
  }
  // Both released: the next tile gets one of the two buffers back.
  cv::Mat c = NewCollapsedTile(256);
  cv::Mat d = NewCollapsedTile(256);
  EXPECT_TRUE(c.data == first || d.data == first);
  // Another size comes from the heap and is freed normally.
  cv::Mat other = NewCollapsedTile(64);
  EXPECT_EQ(other.size(), cv::Size(64, 64));
}

// (c) One contribution with constant weight reproduces its image, for every band count.
TEST(MultibandTileTest, ConstantWeightReproducesTheInput) {
  for (int bands = 1; bands <= 8; ++bands) {
    MultibandTile::Options options;
    options.num_bands = bands;
    const cv::Point origin(512, 256);
    MultibandTile tile(options, origin);
    // A patch larger than the tile and one inside it.
    const cv::Mat big = Texture(cv::Size(400, 380), 1);
    const cv::Point big_offset = origin - cv::Point(70, 61);
    ASSERT_TRUE(tile.AddContribution(big, cv::Mat(big.size(), CV_32FC1, cv::Scalar(1.0)),
                                     big_offset));
    const cv::Mat bgra = tile.Collapse();
    ASSERT_EQ(bgra.type(), CV_8UC4);
    ASSERT_EQ(bgra.size(), cv::Size(256, 256));
    EXPECT_LE(MaxBgrDiff(bgra, big(cv::Rect(70, 61, 256, 256)), cv::Rect(0, 0, 256, 256)), 1)
        << bands << " bands";
    EXPECT_EQ(cv::countNonZero(bgra.reshape(1, 256 * 256).col(3)), 256 * 256);

    MultibandTile small_tile(options, origin);
    const cv::Mat small = Texture(cv::Size(150, 101), 2);
    const cv::Point small_offset = origin + cv::Point(40, 77);
    ASSERT_TRUE(small_tile.AddContribution(
        small, cv::Mat(small.size(), CV_32FC1, cv::Scalar(0.5)), small_offset));
    const cv::Mat small_bgra = small_tile.Collapse();
    cv::Mat expected(256, 256, CV_8UC3, cv::Scalar::all(0));
    small.copyTo(expected(cv::Rect(40, 77, 150, 101)));
    EXPECT_LE(MaxBgrDiff(small_bgra, expected, cv::Rect(40, 77, 150, 101)), 1) << bands;
    EXPECT_EQ(small_bgra.at<cv::Vec4b>(77 + 50, 40 + 70)[3], 255);
    EXPECT_EQ(small_bgra.at<cv::Vec4b>(10, 10)[3], 0);
    EXPECT_EQ(small_bgra.at<cv::Vec4b>(250, 250)[3], 0);
  }
}

// (d) Weights are normalised: overlapping consistent patches never brighten the result.
TEST(MultibandTileTest, WeightsAreNormalised) {
  const cv::Point origin(0, 0);
  const cv::Mat ground = Texture(cv::Size(320, 320), 3);  // the tile's extended area
  MultibandTile one(MultibandTile::Options(), origin), two(MultibandTile::Options(), origin);
  const cv::Rect roi(-32, -32, 320, 320);
  const cv::Mat w1(ground.size(), CV_32FC1, cv::Scalar(1.0));
  cv::Mat w2(ground.size(), CV_32FC1);
  for (int y = 0; y < w2.rows; ++y) {
    for (int x = 0; x < w2.cols; ++x) w2.at<float>(y, x) = 0.1f + 3.0f * x / w2.cols;
  }
  ASSERT_TRUE(one.AddContribution(ground, w1, roi.tl()));
  ASSERT_TRUE(two.AddContribution(ground, w1, roi.tl()));
  ASSERT_TRUE(two.AddContribution(ground, w2, roi.tl()));
  EXPECT_EQ(two.num_contributions(), 2);
  const cv::Mat a = one.Collapse(), b = two.Collapse();
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  double max_diff = 0.0;
  cv::minMaxLoc(diff.reshape(1), nullptr, &max_diff);
  EXPECT_LE(max_diff, 1.0);

  // Two shifted crops of one ground with different weights: the blend is the ground.
  MultibandTile crops(MultibandTile::Options(), origin);
  const cv::Rect left(0, 0, 200, 320), right(110, 0, 210, 320);
  ASSERT_TRUE(crops.AddContribution(ground(left), w1(left), roi.tl() + left.tl()));
  ASSERT_TRUE(crops.AddContribution(ground(right), w2(right) * 0.25, roi.tl() + right.tl()));
  // Far (> 2^B px) from the crop edges the bands agree exactly; near them the two crops'
  // bands differ (multiband blending, as in cv::detail::MultiBandBlender), but without bias.
  const cv::Mat blended = crops.Collapse();
  const cv::Mat truth = ground(cv::Rect(32, 32, 256, 256));
  // Crop edges in tile px: 110 - 32 = 78 (right crop starts), 200 - 32 = 168 (left ends).
  EXPECT_LE(MaxBgrDiff(blended, truth, cv::Rect(0, 0, 78 - 34, 256)), 1);
  EXPECT_LE(MaxBgrDiff(blended, truth, cv::Rect(78 + 34, 0, 168 - 78 - 68, 256)), 1);
  EXPECT_LE(MaxBgrDiff(blended, truth, cv::Rect(168 + 34, 0, 256 - 168 - 34, 256)), 1);
  cv::Mat colour, signed_diff;
  cv::cvtColor(blended, colour, cv::COLOR_BGRA2BGR);
  cv::subtract(colour, truth, signed_diff, cv::noArray(), CV_32F);
  const cv::Scalar bias = cv::mean(signed_diff);
  const cv::Scalar mean_abs = cv::mean(cv::abs(signed_diff));
  for (int c = 0; c < 3; ++c) {
    EXPECT_LT(std::abs(bias[c]), 0.1) << c;
    EXPECT_LT(mean_abs[c], 0.5) << c;
  }
  EXPECT_LE(MaxBgrDiff(blended, truth, cv::Rect(0, 0, 256, 256)), 10);
}

// sign = -1 removes a contribution; AddContribution equals AddPyramid.
TEST(MultibandTileTest, RemoveRestoresAndPyramidPathMatches) {
  const cv::Point origin(-256, 0);
  MultibandTile tile(MultibandTile::Options(), origin);
  MultibandTile via_pyramid(MultibandTile::Options(), origin);
  const cv::Mat a = Texture(cv::Size(300, 200), 4), b = Texture(cv::Size(200, 280), 5);
  const cv::Mat wa(a.size(), CV_32FC1, cv::Scalar(1.0)), wb(b.size(), CV_32FC1, cv::Scalar(2.0));
  const cv::Point oa = origin + cv::Point(-20, 10), ob = origin + cv::Point(100, -30);
  ASSERT_TRUE(tile.AddContribution(a, wa, oa));
  const cv::Mat only_a = tile.Collapse();
  ASSERT_TRUE(tile.AddContribution(b, wb, ob));
  ASSERT_TRUE(via_pyramid.AddPyramid(BuildContributionPyramid(a, wa, oa, 5)));
  ASSERT_TRUE(via_pyramid.AddPyramid(BuildContributionPyramid(b, wb, ob, 5)));
  cv::Mat diff;
  cv::absdiff(tile.Collapse(), via_pyramid.Collapse(), diff);
  EXPECT_EQ(cv::countNonZero(diff.reshape(1)), 0);
  ASSERT_TRUE(tile.AddContribution(b, wb, ob, -1.0));
  EXPECT_EQ(tile.num_contributions(), 1);
  cv::absdiff(tile.Collapse(), only_a, diff);
  double max_diff = 0.0;
  cv::minMaxLoc(diff.reshape(1), nullptr, &max_diff);
  EXPECT_LE(max_diff, 1.0);
  // A patch far away, or of the wrong type, changes nothing.
  EXPECT_FALSE(tile.AddContribution(a, wa, cv::Point(5000, 5000)));
  EXPECT_FALSE(tile.AddContribution(a, cv::Mat(a.size(), CV_8UC1), oa));
  EXPECT_EQ(tile.num_contributions(), 1);
}

// PyrUpExact is cv::pyrUp bit for bit: odd and tiny sizes, views with a row step, negative
// values, a zero weight lane, and other types through the fallback.
TEST(MultibandTileTest, PyrUpExactIsCvPyrUpBitForBit) {
  cv::RNG rng(5);
  for (int t = 0; t < 60; ++t) {
    const int w = 1 + rng.uniform(0, 90), h = 1 + rng.uniform(0, 40);
    cv::Mat big(h + 4, w + 6, t % 5 == 4 ? CV_32FC3 : CV_32FC4);
    rng.fill(big, cv::RNG::UNIFORM, -300.0, 300.0);
    if (t % 3 == 0 && big.channels() == 4) {
      std::vector<cv::Mat> lanes;
      cv::split(big, lanes);
      lanes[3] = 0.0f;
      cv::merge(lanes, big);
    }
    const cv::Mat src = big(cv::Rect(3, 1, w, h));
    cv::Mat expected(2 * h, 2 * w, src.type());
    cv::pyrUp(src, expected, expected.size());
    cv::Mat storage(2 * h + 2, 2 * w + 3, src.type(), cv::Scalar::all(7));
    cv::Mat actual = storage(cv::Rect(1, 1, 2 * w, 2 * h));
    PyrUpExact(src, &actual);
    for (int y = 0; y < 2 * h; ++y) {
      ASSERT_EQ(0, std::memcmp(expected.ptr(y), actual.ptr(y), expected.cols * expected.elemSize()))
          << w << "x" << h << " type " << src.type() << ", row " << y;
    }
  }
}

// CollapseCoarse + CollapseRows over uneven row ranges is Collapse() byte for byte.
TEST(MultibandTileTest, CollapseByRowsEqualsCollapse) {
  for (int bands : {2, 3, 5}) {
    MultibandTile::Options options;
    options.num_bands = bands;
    MultibandTile tile(options, cv::Point(256, 512));
    const cv::Mat a = Texture(cv::Size(300, 280), 3), b = Texture(cv::Size(260, 310), 4);
    cv::Mat wa(a.size(), CV_32FC1), wb(b.size(), CV_32FC1);
    cv::randu(wa, 0.1, 1.0);
    cv::randu(wb, 0.0, 2.0);
    ASSERT_TRUE(tile.AddContribution(a, wa, cv::Point(200, 450)));
    ASSERT_TRUE(tile.AddContribution(b, wb, cv::Point(330, 600)));
    const cv::Mat expected = tile.Collapse();
    MultibandTile::CollapseBuffers buffers;
    cv::Mat band1_storage;
    const cv::Mat band1 = tile.CollapseCoarse(&buffers, &band1_storage);
    cv::Mat actual(256, 256, CV_8UC4, cv::Scalar::all(1));
    for (const auto& [y0, y1] : {std::pair{0, 5}, {5, 37}, {37, 38}, {38, 200}, {200, 256}}) {
      tile.CollapseRows(band1, y0, y1, &buffers, &actual);
    }
    EXPECT_EQ(0, std::memcmp(expected.data, actual.data, expected.total() * expected.elemSize()))
        << bands << " bands";
  }
}

// Everything the blender computes, with the AVX2 row kernels and without, for a comparison
// byte for byte: PyrUpExact of odd sizes, whole and coarse pyramids with band 0 in strips
// (8-bit and float patches, odd widths for the kernels' tails, zero and negative weights),
// and the collapse of tiles with two contributions.
std::vector<cv::Mat> BlenderOutputs() {
  std::vector<cv::Mat> out;
  cv::RNG rng(11);
  for (int t = 0; t < 20; ++t) {
    cv::Mat src(1 + rng.uniform(0, 40), 1 + rng.uniform(0, 90), CV_32FC4);
    rng.fill(src, cv::RNG::UNIFORM, -300.0, 300.0);
    cv::Mat up(2 * src.rows, 2 * src.cols, CV_32FC4);
    PyrUpExact(src, &up);
    out.push_back(up);
  }
  for (int depth : {CV_8U, CV_32F}) {
    const cv::Size size(333 + 2 * depth, 217);
    cv::Mat bgr = Texture(size, 21);
    if (depth == CV_32F) bgr.convertTo(bgr, CV_32FC3, 0.9, 3.3);
    cv::Mat weight(size, CV_32FC1);
    rng.fill(weight, cv::RNG::UNIFORM, -0.2, 1.0);  // some negative (clamped to 0)
    weight(cv::Rect(0, 0, 40, 217)) = 0.0f;
    weight(cv::Rect(100, 50, 7, 9)) = 1e-9f;  // below the no-data weight
    PyramidBuilder builder;
    for (const cv::Mat& band : builder.Build(bgr, weight, cv::Point(-37, 51), 5).bands) {
      out.push_back(band.clone());
    }
    for (const cv::Mat& band : builder.BuildCoarse(bgr, weight, cv::Point(-37, 51), 5).bands) {
      out.push_back(band.clone());
    }
    builder.ForEachBand0Strip([&](const Band0Strip& strip) {
      cv::Mat band;
      strip.Band(&band);
      out.push_back(band);
    });
  }
  for (int bands : {2, 3, 5}) {
    MultibandTile::Options options;
    options.num_bands = bands;
    MultibandTile tile(options, cv::Point(256, 512));
    const cv::Mat a = Texture(cv::Size(301, 279), 3), b = Texture(cv::Size(263, 311), 4);
    cv::Mat wa(a.size(), CV_32FC1), wb(b.size(), CV_32FC1);
    rng.fill(wa, cv::RNG::UNIFORM, 0.0, 1.0);
    rng.fill(wb, cv::RNG::UNIFORM, 0.0, 2.0);
    EXPECT_TRUE(tile.AddContribution(a, wa, cv::Point(200, 450)));
    EXPECT_TRUE(tile.AddContribution(b, wb, cv::Point(330, 600)));
    out.push_back(tile.Collapse());
  }
  // Band 0 formed where it is added (AddBand0Strip) with signs +1, +1, -1 and 0.5: the
  // accumulators themselves, through Serialize().
  {
    MultibandTile tile(MultibandTile::Options(), cv::Point(0, 256));
    const cv::Mat a = Texture(cv::Size(333, 301), 7), b = Texture(cv::Size(301, 333), 8);
    cv::Mat wa(a.size(), CV_32FC1), wb(b.size(), CV_32FC1);
    rng.fill(wa, cv::RNG::UNIFORM, 0.0, 1.0);
    rng.fill(wb, cv::RNG::UNIFORM, 0.0, 1.0);
    PyramidBuilder builder;
    for (const auto& [patch, weight, offset, sign] :
         {std::tuple{a, wa, cv::Point(-45, 201), 1.0}, {b, wb, cv::Point(33, 240), 1.0},
          {b, wb, cv::Point(-20, 150), -1.0}, {a, wa, cv::Point(16, 320), 0.5}}) {
      const ContributionPyramid& pyramid = builder.BuildCoarse(patch, weight, offset, 5);
      tile.AddPyramid(pyramid, sign);
      builder.ForEachBand0Strip([&](const Band0Strip& strip) {
        tile.AddBand0Strip(strip, pyramid.region_px.tl() + cv::Point(0, strip.y), sign);
      });
    }
    const std::string path = ::testing::TempDir() + "/avx2_tile.bin";
    std::string error;
    int64_t bytes = 0;
    EXPECT_TRUE(tile.Serialize(path, &error, &bytes)) << error;
    std::ifstream in(path, std::ios::binary);
    const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    out.push_back(cv::Mat(1, static_cast<int>(data.size()), CV_8U, const_cast<char*>(data.data())).clone());
  }
  // The tiled blender: band 0 in strips, formed where it is added (AddBand0Strip), and the
  // fused collapse; a keyframe added, a second one added and removed.
  TiledBlender blender{TiledBlender::Options()};
  const cv::Mat a = Texture(cv::Size(611, 403), 5), b = Texture(cv::Size(389, 517), 6);
  cv::Mat wa(a.size(), CV_32FC1), wb(b.size(), CV_32FC1);
  rng.fill(wa, cv::RNG::UNIFORM, 0.0, 1.0);
  rng.fill(wb, cv::RNG::UNIFORM, 0.0, 1.0);
  blender.AddKeyframe(1, a, wa, cv::Point(-131, 77));
  blender.AddKeyframe(2, b, wb, cv::Point(97, -45));
  blender.RemoveKeyframe(2);
  for (const TileKey& key : blender.TakeDirtyTiles()) out.push_back(blender.CollapseTile(key.col, key.row));
  return out;
}

TEST(MultibandTileTest, Avx2KernelsGiveTheSse2Bits) {
  if (!multiband_internal::SetAvx2ForTesting(true)) GTEST_SKIP() << "this CPU has no AVX2";
  const std::vector<cv::Mat> avx2 = BlenderOutputs();
  ASSERT_TRUE(multiband_internal::SetAvx2ForTesting(false));
  const std::vector<cv::Mat> sse2 = BlenderOutputs();
  multiband_internal::SetAvx2ForTesting(true);
  ASSERT_EQ(avx2.size(), sse2.size());
  for (size_t i = 0; i < avx2.size(); ++i) {
    ASSERT_EQ(avx2[i].size(), sse2[i].size()) << "output " << i;
    ASSERT_EQ(avx2[i].type(), sse2[i].type()) << "output " << i;
    for (int y = 0; y < avx2[i].rows; ++y) {
      ASSERT_EQ(0, std::memcmp(avx2[i].ptr(y), sse2[i].ptr(y), avx2[i].cols * avx2[i].elemSize()))
          << "output " << i << " (" << avx2[i].cols << "x" << avx2[i].rows << "), row " << y;
    }
  }
}

}  // namespace
}  // namespace orthofuse
