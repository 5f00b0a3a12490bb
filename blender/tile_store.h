#pragma once

// The tile store (issue 4): a memory budget for the blender's accumulators, with the
// least-recently-used entries spilled to disk and restored on demand, so that the survey
// size is bounded by the disk, not by RAM.
//
// SpillStore<Key, Value> keeps Values in an LRU list ordered by use and sized by
// Value::MemoryBytes(). Whenever an entry is made resident or added, the least-recently-used
// other entries are written to `<spill_dir>/<FileName(key)>` (to a .tmp file, then renamed)
// and freed until the resident bytes are within the budget; the entry just used is never
// spilled, so resident bytes stay <= budget + one entry. A spilled entry is read back on the
// next Get(). TileStore (MultibandTile by TileKey, `<col>_<row>.tile`) and KeyframeStore
// (cached keyframe patches by id, `kf_<id>.kf`) are the two instances the blender uses.
//
// A failed spill (disk full, unwritable folder) leaves the entry in memory, so nothing is
// lost; it stops spilling and is reported by ThrowIfSpillFailed() as an InputError naming
// the file, which the caller invokes once its update is complete and consistent.
//
// Usage:
//   TileStore store(TileStore::Options{200u << 20, session + "/spill"}, codec);
//   MultibandTile* tile = store.Get(key);   // nullptr if absent; restores if spilled
//   if (!tile) tile = store.Put(key, std::make_unique<MultibandTile>(options, origin));
//   tile->AddPyramid(pyramid);               // valid until the next Get/Put/Erase
//   store.ThrowIfSpillFailed();
//
// Thread-safety: none; a store is used from the blender thread only.

#include <cstdint>
#include <cstdio>
#include <functional>
#include <list>
#include <memory>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "blender/multiband_tile.h"

namespace orthofuse {

// A tile's position on the grid of one mosaic level, in tiles.
struct TileKey {
  int col = 0;
  int row = 0;
  bool operator==(const TileKey& o) const { return col == o.col && row == o.row; }
  // Row-major order (row, then col), for sorted dirty lists.
  bool operator<(const TileKey& o) const { return row != o.row ? row < o.row : col < o.col; }
};

// Hash of a TileKey for unordered containers.
struct TileKeyHash {
  size_t operator()(const TileKey& k) const {
    return std::hash<int64_t>()((static_cast<int64_t>(k.col) << 32) ^
                                static_cast<uint32_t>(k.row));
  }
};

// Counters of one store; bytes are exact sizes of Value::MemoryBytes() and of the files.
struct SpillStats {
  size_t resident_bytes = 0;       // bytes of the entries in memory now
  size_t peak_resident_bytes = 0;  // maximum of resident_bytes so far
  int64_t spilled = 0;             // entries written to disk and freed
  int64_t restored = 0;            // entries read back from disk
  int64_t spill_failures = 0;      // spills that could not be written (entry kept)
  int64_t bytes_written = 0;       // spill-file bytes written
  int64_t bytes_read = 0;          // spill-file bytes read back
  // One line: "resident 12.3 MB (peak 200.1 MB), spilled 40, restored 12, written ...".
  std::string BriefReport() const;
};

// Writes `header` (int64 values) and `mats` (type, rows, cols, then raw rows) to `path` via
// `path`.tmp and a rename, so a crash never leaves a half-written file under `path`. Returns
// the bytes written, or -1 with *error naming the path.
int64_t WriteSpillFile(const std::string& path, const std::vector<int64_t>& header,
                       const std::vector<cv::Mat>& mats, std::string* error);

// Reads a file written by WriteSpillFile() with `num_header` header values back, bit-exact.
// Returns the bytes read, or -1 with *error naming the path.
int64_t ReadSpillFile(const std::string& path, size_t num_header, std::vector<int64_t>* header,
                      std::vector<cv::Mat>* mats, std::string* error);

// Reads a file written by WriteSpillFile() piece by piece, so that matrices can be read
// straight into buffers the caller already has (a restored tile's own block). Usage:
//   SpillFileReader reader;
//   if (!reader.Open(path, 5, &header, &error)) ...;
//   for (cv::Mat& band : bands) if (!reader.ReadMat(&band, &error)) ...;
class SpillFileReader {
 public:
  // Opens `path` and reads its header (`num_header` values). False with *error naming the path.
  bool Open(const std::string& path, size_t num_header, std::vector<int64_t>* header,
            std::string* error);
  // Number of matrices in the file.
  int64_t num_mats() const { return num_mats_; }
  // Reads the next matrix: into *m itself if it is not empty (it may be a view; the file's
  // type and size must equal its own), else into a new matrix. False with *error naming the
  // path (bad size, type mismatch, truncated file).
  bool ReadMat(cv::Mat* m, std::string* error);
  // Bytes read so far.
  int64_t bytes_read() const;

 private:
  struct Closer {
    void operator()(std::FILE* f) const;
  };
  std::unique_ptr<std::FILE, Closer> file_;
  std::string path_;
  int64_t num_mats_ = 0, next_ = 0;
};

// A keyframe patch kept for exact re-blend: warped patch, weight and offset, in mosaic px.
struct CachedKeyframe {
  cv::Mat bgr;       // CV_8UC3 or CV_32FC3, mosaic px
  cv::Mat weight;    // CV_32FC1, same size
  cv::Point offset;  // top-left pixel, mosaic px
  // > 0: every weight is exactly DequantizeWeight(q, weight_scale) for a 16-bit q (see
  // QuantizeWeight), so the spill file stores q (16-bit PNG) instead of float32.
  float weight_scale = 0.0f;
  // Bytes of the pixel data (shared with the caller's Mats, counted in full).
  size_t MemoryBytes() const;
  // Spill-file I/O, bit-exact; see WriteSpillFile(). A CV_8UC3 patch is stored as a
  // lossless PNG, a quantised weight as a 16-bit PNG (a compact file, ~5-10x smaller than
  // raw float32); anything else raw. Return false with *error on failure.
  bool Serialize(const std::string& path, std::string* error, int64_t* bytes) const;
  static std::unique_ptr<CachedKeyframe> Deserialize(const std::string& path,
                                                     std::string* error, int64_t* bytes);
};

// Rounds a CV_32FC1 weight (>= 0) to 65536 levels of max/65535: returns the rounded weight
// (every value exactly representable, so a spilled-and-restored copy is bit-identical) and
// its *scale. Relative error <= 1/131070 of the patch maximum.
cv::Mat QuantizeWeight(const cv::Mat& weight, float* scale);

// A keyframe's source image kept for re-rectification (MosaicSession with re-blend). Spilled
// as a lossless PNG (8-bit images) or raw.
struct SourceImage {
  cv::Mat image;  // CV_8UC1/3/4 (or any type, stored raw), the keyframe as it came
  size_t MemoryBytes() const;
  bool Serialize(const std::string& path, std::string* error, int64_t* bytes) const;
  static std::unique_ptr<SourceImage> Deserialize(const std::string& path, std::string* error,
                                                  int64_t* bytes);
};

// Gives freed heap memory back to the system (glibc: malloc_trim); no-op elsewhere.
// SpillStore calls it after every 64 MiB spilled.
void ReleaseFreedMemory();

// Defined in tile_store.cc and instantiated there for TileStore, KeyframeStore and
// SourceImageStore only.
template <typename Key, typename Value, typename Hash = std::hash<Key>>
class SpillStore {
 public:
  struct Options {
    // Resident bytes above which entries are spilled; SIZE_MAX: never spill.
    size_t budget_bytes = SIZE_MAX;
    // Folder of the spill files (created on the first spill); needed when anything spills.
    std::string spill_dir;
  };
  // How entries map to files and are read back; `load` returns nullptr with *error set.
  struct Codec {
    std::function<std::string(const Key&)> file_name;
    std::function<std::unique_ptr<Value>(const std::string& path, std::string* error,
                                         int64_t* bytes)>
        load;
  };

  SpillStore(const Options& options, Codec codec) : options_(options), codec_(std::move(codec)) {}
  SpillStore(const SpillStore&) = delete;
  SpillStore& operator=(const SpillStore&) = delete;
  // Removes the spill files this store still owns.
  ~SpillStore();

  // The entry for `key`, restored from disk if spilled, marked most recently used; nullptr
  // if absent. The pointer is valid until the next Get/Put/Erase/Trim. Throws InputError
  // naming the file if a spilled entry cannot be read back (its data is lost).
  Value* Get(const Key& key);
  // Adds or replaces the entry for `key` as most recently used; returns it (valid as Get's).
  Value* Put(const Key& key, std::unique_ptr<Value> value);
  // Forgets `key` in memory and on disk; no-op if absent.
  void Erase(const Key& key);
  // Marks `key` most recently used without restoring it; no-op if absent or spilled.
  void Touch(const Key& key);
  // Spills least-recently-used entries other than `keep` while over the budget.
  void Trim(const Key* keep = nullptr);
  // Changes the budget (bytes; SIZE_MAX: never spill); takes effect at the next Trim.
  void SetBudget(size_t budget_bytes) { options_.budget_bytes = budget_bytes; }
  // Throws InputError naming the file if a spill failed since the last call, and re-arms
  // spilling. Call it when the data structure is consistent.
  void ThrowIfSpillFailed();

  // True if `key` has an entry, in memory or on disk.
  bool Contains(const Key& key) const { return entries_.count(key) > 0; }
  // True if `key`'s entry is on disk only.
  bool IsSpilled(const Key& key) const;
  // Number of entries, in memory or on disk.
  size_t size() const { return entries_.size(); }
  // Every key, in no particular order.
  std::vector<Key> Keys() const;
  // The counters so far.
  const SpillStats& stats() const { return stats_; }
  // The options the store was made with.
  const Options& options() const { return options_; }

 private:
  struct Entry {
    std::unique_ptr<Value> value;  // nullptr: spilled to Path(key)
    size_t bytes = 0;              // MemoryBytes() when resident
    typename std::list<Key>::iterator lru;  // position in lru_ when resident
  };
  std::string Path(const Key& key) const {
    return options_.spill_dir + "/" + codec_.file_name(key);
  }
  void MakeResident(const Key& key, Entry* entry, std::unique_ptr<Value> value);
  bool Spill(const Key& key, Entry* entry);

  Options options_;
  Codec codec_;
  std::unordered_map<Key, Entry, Hash> entries_;
  std::list<Key> lru_;  // resident keys, most recently used first
  SpillStats stats_;
  std::string spill_error_;  // first failed spill since ThrowIfSpillFailed(); "" if none
  bool dir_ready_ = false;
  // Bytes spilled since the freed heap memory was last given back to the system (glibc
  // malloc_trim), which Trim() does every kTrimEveryBytes.
  size_t freed_since_trim_ = 0;
  static constexpr size_t kTrimEveryBytes = size_t{64} << 20;
};

// The blender's tile accumulators, spilled as `<col>_<row>.tile`.
using TileStore = SpillStore<TileKey, MultibandTile, TileKeyHash>;
// The blender's keyframe cache, spilled as `kf_<id>.kf`.
using KeyframeStore = SpillStore<int64_t, CachedKeyframe>;
// The session's kept source images, spilled as `src_<id>.img`.
using SourceImageStore = SpillStore<int64_t, SourceImage>;

// Codecs of the two stores; tiles are read back with (and checked against) `tile_options`.
TileStore::Codec TileCodec(const MultibandTile::Options& tile_options);
KeyframeStore::Codec KeyframeCodec();
SourceImageStore::Codec SourceImageCodec();

}  // namespace orthofuse
