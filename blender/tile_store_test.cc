#include "blender/tile_store.h"

#include <filesystem>
#include <fstream>
#include <iterator>

#include <Eigen/Core>
#include <glog/logging.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "blender/tiled_blender.h"
#include "core/base/input_error.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

// A fresh empty folder under the test temp dir.
std::string FreshDir(const std::string& name) {
  const fs::path dir = fs::path(testing::TempDir()) / ("tile_store_test_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

struct Patch {
  cv::Mat bgr, weight;
  cv::Point offset;
};

// Seeded blurred noise with a brightness shift, and the nadir KeyframeWeight: overlapping
// patches disagree, so the blend has real seams.
Patch MakePatch(cv::Size size, uint64_t seed, cv::Point offset) {
  cv::Mat noise(size, CV_32FC3);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
  Patch p;
  noise.convertTo(p.bgr, CV_8UC3, 510.0, -127.0 + 60.0 * rng.uniform(-1.0, 1.0));
  Eigen::Matrix3d k, r;
  k << 500, 0, (size.width - 1) / 2.0, 0, 500, (size.height - 1) / 2.0, 0, 0, 1;
  r << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  p.weight = KeyframeWeight(size, k, r, 25.0, KeyframeWeightOptions());
  p.offset = offset;
  return p;
}

// 16 patches over about 5 x 4 tiles of 256 px, seeded.
std::vector<Patch> Survey() {
  std::vector<Patch> patches;
  cv::RNG rng(42);
  for (int i = 0; i < 16; ++i) {
    const cv::Size size(rng.uniform(300, 480), rng.uniform(260, 420));
    const cv::Point offset(rng.uniform(-40, 900), rng.uniform(-30, 650));
    patches.push_back(MakePatch(size, 100 + i, offset));
  }
  return patches;
}

TiledBlender::Options BlenderOptions(int budget_mb, const std::string& spill_dir) {
  TiledBlender::Options o;
  o.memory_budget_mb = budget_mb;
  o.spill_dir = spill_dir;
  return o;
}

size_t OneTileBytes() {
  return MultibandTile(MultibandTile::Options(), cv::Point(0, 0)).MemoryBytes();
}

// Every tile of `a` and `b`: same set, collapse max diff 0, accumulator files byte-identical.
void ExpectIdentical(const TiledBlender& a, const TiledBlender& b, const std::string& scratch) {
  ASSERT_EQ(a.Tiles().size(), b.Tiles().size());
  ASSERT_TRUE(a.Tiles() == b.Tiles());
  for (const TileKey& key : a.Tiles()) {
    const cv::Mat ca = a.CollapseTile(key.col, key.row), cb = b.CollapseTile(key.col, key.row);
    EXPECT_EQ(cv::norm(ca, cb, cv::NORM_INF), 0.0) << key.col << "," << key.row;
    std::string error;
    int64_t bytes_a = 0, bytes_b = 0;
    ASSERT_TRUE(a.FindTile(key.col, key.row)->Serialize(scratch + "/a", &error, &bytes_a)) << error;
    ASSERT_TRUE(b.FindTile(key.col, key.row)->Serialize(scratch + "/b", &error, &bytes_b)) << error;
    EXPECT_EQ(bytes_a, bytes_b);
    EXPECT_TRUE(ReadBytes(scratch + "/a") == ReadBytes(scratch + "/b"))
        << key.col << "," << key.row;
  }
}

TEST(MultibandTileSpill, SerializeRoundTripIsBitExact) {
  const std::string dir = FreshDir("roundtrip");
  MultibandTile tile(MultibandTile::Options(), cv::Point(256, -512));
  const Patch p = MakePatch(cv::Size(400, 300), 7, cv::Point(200, -600));
  ASSERT_TRUE(tile.AddContribution(p.bgr, p.weight, p.offset));
  std::string error;
  int64_t written = 0, read = 0;
  ASSERT_TRUE(tile.Serialize(dir + "/t.tile", &error, &written)) << error;
  EXPECT_FALSE(fs::exists(dir + "/t.tile.tmp"));
  EXPECT_GT(written, static_cast<int64_t>(tile.MemoryBytes()) - 4096);
  auto back = MultibandTile::Deserialize(dir + "/t.tile", MultibandTile::Options(), &error, &read);
  ASSERT_NE(back, nullptr) << error;
  EXPECT_EQ(read, written);
  EXPECT_EQ(back->CoreRegion(), tile.CoreRegion());
  EXPECT_EQ(back->num_contributions(), 1);
  EXPECT_EQ(cv::norm(back->Collapse(), tile.Collapse(), cv::NORM_INF), 0.0);
  ASSERT_TRUE(back->Serialize(dir + "/u.tile", &error, &written));
  EXPECT_TRUE(ReadBytes(dir + "/t.tile") == ReadBytes(dir + "/u.tile"));
  // A tile of other options is refused with the file named.
  MultibandTile::Options other;
  other.num_bands = 4;
  EXPECT_EQ(MultibandTile::Deserialize(dir + "/t.tile", other, &error, &read), nullptr);
  EXPECT_NE(error.find(dir + "/t.tile"), std::string::npos) << error;
}

TEST(TileStore, TinyBudgetBlendsExactlyAsUnlimited) {
  const std::string dir = FreshDir("tiny"), scratch = FreshDir("tiny_scratch");
  const std::vector<Patch> patches = Survey();
  // 1 MiB: 0.75 MiB for tiles (less than one 2.2 MB tile) and 0.25 MiB for keyframes, so
  // every tile but the one in use and every keyframe but the newest is spilled.
  TiledBlender tiny(BlenderOptions(1, dir + "/spill"));
  TiledBlender full(BlenderOptions(1 << 20, ""));
  const size_t tile_budget = (1u << 20) * 3 / 4, tile_bytes = OneTileBytes();
  size_t max_resident = 0;
  for (size_t i = 0; i < patches.size(); ++i) {
    const Patch& p = patches[i];
    EXPECT_EQ(tiny.AddKeyframe(i, p.bgr, p.weight, p.offset),
              full.AddKeyframe(i, p.bgr, p.weight, p.offset));
    max_resident = std::max(max_resident, tiny.tile_stats().resident_bytes);
    EXPECT_LE(tiny.tile_stats().resident_bytes, tile_budget + tile_bytes) << "after keyframe " << i;
    EXPECT_LE(tiny.keyframe_stats().resident_bytes, (1u << 20) / 4 + p.bgr.total() * 7 + 200);
  }
  EXPECT_LE(tiny.tile_stats().peak_resident_bytes, tile_budget + tile_bytes);
  EXPECT_GE(tiny.num_tiles(), 15u);
  EXPECT_GE(tiny.tile_stats().spilled, 50);
  EXPECT_GE(tiny.tile_stats().restored, 20);
  EXPECT_EQ(tiny.keyframe_stats().spilled, 15);
  EXPECT_EQ(full.tile_stats().spilled, 0);
  EXPECT_EQ(full.tile_stats().peak_resident_bytes, full.num_tiles() * tile_bytes);
  // Spilled tiles are on disk under their names, and never a .tmp.
  int tile_files = 0;
  for (const auto& f : fs::directory_iterator(dir + "/spill")) {
    EXPECT_NE(f.path().extension(), ".tmp");
    tile_files += f.path().extension() == ".tile";
  }
  EXPECT_EQ(tile_files, static_cast<int>(tiny.num_tiles()) - 1);
  ExpectIdentical(tiny, full, scratch);
  LOG(INFO) << tiny.MemoryReport();
}

TEST(TileStore, ReblendWithSpilledKeyframesIsExact) {
  const std::string dir = FreshDir("reblend"), scratch = FreshDir("reblend_scratch");
  const std::vector<Patch> patches = Survey();
  TiledBlender tiny(BlenderOptions(1, dir + "/spill"));
  TiledBlender full(BlenderOptions(1 << 20, ""));
  for (size_t i = 0; i < patches.size(); ++i) {
    tiny.AddKeyframe(i, patches[i].bgr, patches[i].weight, patches[i].offset);
    full.AddKeyframe(i, patches[i].bgr, patches[i].weight, patches[i].offset);
  }
  ASSERT_GE(tiny.keyframe_stats().spilled, 15);
  // A loop closure re-poses three old keyframes: their cached patches come back from disk.
  for (int id : {0, 3, 7}) {
    const Patch& p = patches[id];
    const cv::Point moved = p.offset + cv::Point(13, -9);
    EXPECT_EQ(tiny.UpdateKeyframe(id, p.bgr, p.weight, moved),
              full.UpdateKeyframe(id, p.bgr, p.weight, moved));
  }
  EXPECT_GE(tiny.keyframe_stats().restored, 3);
  ExpectIdentical(tiny, full, scratch);
  // Removing everything leaves no tile and no spill file behind.
  for (size_t i = 0; i < patches.size(); ++i) tiny.RemoveKeyframe(i);
  EXPECT_EQ(tiny.num_tiles(), 0u);
  EXPECT_EQ(tiny.num_keyframes(), 0u);
  EXPECT_EQ(tiny.tile_stats().resident_bytes, 0u);
  EXPECT_TRUE(fs::is_empty(dir + "/spill"));
}

TEST(TileStore, UnwritableSpillDirIsInputErrorAndLosesNothing) {
  const std::string dir = FreshDir("unwritable"), scratch = FreshDir("unwritable_scratch");
  std::ofstream(dir + "/not_a_folder") << "x";  // even root cannot make a folder under a file
  const std::string spill = dir + "/not_a_folder/spill";
  const std::vector<Patch> patches = Survey();
  TiledBlender tiny(BlenderOptions(1, spill));
  TiledBlender full(BlenderOptions(1 << 20, ""));
  int errors = 0;
  for (size_t i = 0; i < patches.size(); ++i) {
    full.AddKeyframe(i, patches[i].bgr, patches[i].weight, patches[i].offset);
    try {
      tiny.AddKeyframe(i, patches[i].bgr, patches[i].weight, patches[i].offset);
    } catch (const InputError& e) {
      ++errors;
      EXPECT_NE(std::string(e.what()).find(spill), std::string::npos) << e.what();
    }
  }
  EXPECT_GE(errors, 10);
  EXPECT_EQ(tiny.tile_stats().spilled, 0);
  EXPECT_GE(tiny.tile_stats().spill_failures, 10);
  EXPECT_EQ(tiny.num_keyframes(), patches.size());
  // Reading does not throw (the failure waits for the next update); the data is all there.
  ExpectIdentical(tiny, full, scratch);
  TiledBlender::Options o = BlenderOptions(1 << 20, spill);
  TiledBlender roomy(o);  // nothing to spill: the bad folder is never touched
  for (size_t i = 0; i < patches.size(); ++i) {
    roomy.AddKeyframe(i, patches[i].bgr, patches[i].weight, patches[i].offset);
  }
  ExpectIdentical(roomy, full, scratch);
}

// Item 4 of the SLAM-era back end: a quantised keyframe patch spills as a compact PNG pair and
// comes back bit-exactly, so its removal stays exact.
TEST(KeyframeSpill, CompactPatchRoundTripIsBitExactAndSmall) {
  const std::string dir = FreshDir("compact");
  const Patch p = MakePatch(cv::Size(600, 400), 9, cv::Point(-30, 70));
  CachedKeyframe raw{p.bgr, p.weight, p.offset};
  CachedKeyframe compact{p.bgr, cv::Mat(), p.offset};
  compact.weight = QuantizeWeight(p.weight, &compact.weight_scale);
  EXPECT_GT(compact.weight_scale, 0.0f);
  EXPECT_LE(cv::norm(compact.weight, p.weight, cv::NORM_INF), compact.weight_scale * 0.5 + 1e-7);
  std::string error;
  int64_t raw_bytes = 0, compact_bytes = 0, read = 0;
  ASSERT_TRUE(raw.Serialize(dir + "/raw.kf", &error, &raw_bytes)) << error;
  ASSERT_TRUE(compact.Serialize(dir + "/compact.kf", &error, &compact_bytes)) << error;
  std::printf("keyframe patch 600x400: raw %lld bytes, compact %lld bytes\n", static_cast<long long>(raw_bytes),
              static_cast<long long>(compact_bytes));
  EXPECT_LT(compact_bytes * 2, raw_bytes);
  auto back = CachedKeyframe::Deserialize(dir + "/compact.kf", &error, &read);
  ASSERT_NE(back, nullptr) << error;
  EXPECT_EQ(read, compact_bytes);
  EXPECT_EQ(back->offset, p.offset);
  EXPECT_EQ(back->weight_scale, compact.weight_scale);
  EXPECT_EQ(cv::norm(back->bgr, p.bgr, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::countNonZero(back->weight != compact.weight), 0) << "bit-exact weights";
  auto back_raw = CachedKeyframe::Deserialize(dir + "/raw.kf", &error, &read);
  ASSERT_NE(back_raw, nullptr) << error;
  EXPECT_EQ(cv::countNonZero(back_raw->weight != p.weight), 0);
  // Source images: lossless PNG.
  SourceImage source{p.bgr};
  ASSERT_TRUE(source.Serialize(dir + "/s.img", &error, &compact_bytes)) << error;
  auto source_back = SourceImage::Deserialize(dir + "/s.img", &error, &read);
  ASSERT_NE(source_back, nullptr) << error;
  EXPECT_EQ(cv::norm(source_back->image, p.bgr, cv::NORM_INF), 0.0);
  EXPECT_EQ(SourceImage::Deserialize(dir + "/raw.kf", &error, &read), nullptr) << "a patch is no source image";
}

TEST(TileStore, QuantizedReblendWithSpilledKeyframesIsExact) {
  const std::string dir = FreshDir("quantized"), scratch = FreshDir("quantized_scratch");
  std::vector<Patch> patches = Survey();
  TiledBlender::Options o = BlenderOptions(1, dir + "/spill");
  o.quantize_keyframe_weights = true;
  TiledBlender tiny(o);
  o.memory_budget_mb = 1 << 20;
  o.spill_dir = "";
  TiledBlender full(o);
  for (size_t i = 0; i < patches.size(); ++i) {
    tiny.AddKeyframe(static_cast<int64_t>(i), patches[i].bgr, patches[i].weight, patches[i].offset);
    full.AddKeyframe(static_cast<int64_t>(i), patches[i].bgr, patches[i].weight, patches[i].offset);
  }
  EXPECT_GT(tiny.keyframe_stats().spilled, 10);
  for (int64_t id : {3, 8}) {
    Patch& m = patches[id];
    m.offset += cv::Point(23, -17);
    tiny.UpdateKeyframe(id, m.bgr, m.weight, m.offset);
    full.UpdateKeyframe(id, m.bgr, m.weight, m.offset);
  }
  EXPECT_GT(tiny.keyframe_stats().restored, 0);
  ExpectIdentical(tiny, full, scratch);
}

TEST(TileStore, WithoutKeptKeyframesNothingIsCachedOrSpilled) {
  const std::string dir = FreshDir("nokeep");
  TiledBlender::Options o = BlenderOptions(1, dir + "/spill");
  o.keep_keyframes = false;
  TiledBlender blender(o);
  const std::vector<Patch> patches = Survey();
  for (size_t i = 0; i < patches.size(); ++i) {
    blender.AddKeyframe(static_cast<int64_t>(i), patches[i].bgr, patches[i].weight, patches[i].offset);
  }
  EXPECT_EQ(blender.num_keyframes(), patches.size());
  EXPECT_EQ(blender.keyframe_stats().spilled, 0);
  EXPECT_EQ(blender.keyframe_stats().peak_resident_bytes, 0u);
  EXPECT_GT(blender.tile_stats().spilled, 0) << "tiles still spill under the budget";
  EXPECT_TRUE(blender.AddKeyframe(0, patches[0].bgr, patches[0].weight, patches[0].offset).empty());
  EXPECT_TRUE(blender.RemoveKeyframe(0).empty()) << "no cached patch: nothing to remove";
  EXPECT_EQ(blender.num_keyframes(), patches.size());
}

TEST(TiledBlenderOptions, CheckNamesTheBudgetFields) {
  std::string why;
  TiledBlender::Options o;
  EXPECT_TRUE(o.Check(&why));
  o.memory_budget_mb = 0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_EQ(why.rfind("memory_budget_mb", 0), 0u) << why;
  o.memory_budget_mb = 10;
  o.keyframe_budget_fraction = 1.0;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_EQ(why.rfind("keyframe_budget_fraction", 0), 0u) << why;
}

}  // namespace
}  // namespace orthofuse
