#include "blender/tile_store.h"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include <glog/logging.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <opencv2/imgcodecs.hpp>

#include "core/base/input_error.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

// First header value of every spill file ("OFSPILL1"), to reject foreign files.
constexpr int64_t kSpillMagic = 0x314c4c495053464fLL;

struct FileCloser {
  void operator()(std::FILE* f) const {
    if (f) std::fclose(f);
  }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

std::string Errno() { return std::strerror(errno); }

std::string Mb(double bytes) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.1f MB", bytes / (1024.0 * 1024.0));
  return buf;
}

bool WriteAll(std::FILE* f, const void* data, size_t n) {
  return n == 0 || std::fwrite(data, 1, n, f) == n;
}

bool ReadAll(std::FILE* f, void* data, size_t n) {
  return n == 0 || std::fread(data, 1, n, f) == n;
}

// Writes everything to an open file; false on the first short write.
bool WriteBody(std::FILE* f, const std::vector<int64_t>& header,
               const std::vector<cv::Mat>& mats) {
  const int64_t counts[3] = {kSpillMagic, static_cast<int64_t>(header.size()),
                             static_cast<int64_t>(mats.size())};
  if (!WriteAll(f, counts, sizeof(counts))) return false;
  if (!WriteAll(f, header.data(), header.size() * sizeof(int64_t))) return false;
  for (const cv::Mat& m : mats) {
    const int32_t shape[3] = {m.type(), m.rows, m.cols};
    if (!WriteAll(f, shape, sizeof(shape))) return false;
    const size_t row_bytes = m.cols * m.elemSize();
    for (int y = 0; y < m.rows; ++y) {
      if (!WriteAll(f, m.ptr(y), row_bytes)) return false;
    }
  }
  return true;
}

}  // namespace

std::string SpillStats::BriefReport() const {
  return "resident " + Mb(resident_bytes) + " (peak " + Mb(peak_resident_bytes) + "), spilled " +
         std::to_string(spilled) + ", restored " + std::to_string(restored) + ", written " +
         Mb(bytes_written) + ", read " + Mb(bytes_read) +
         (spill_failures ? ", " + std::to_string(spill_failures) + " failed spills" : "");
}

int64_t WriteSpillFile(const std::string& path, const std::vector<int64_t>& header,
                       const std::vector<cv::Mat>& mats, std::string* error) {
  const std::string tmp = path + ".tmp";
  File f(std::fopen(tmp.c_str(), "wb"));
  if (!f) {
    *error = "cannot create " + tmp + ": " + Errno();
    return -1;
  }
  const bool written = WriteBody(f.get(), header, mats) && std::fflush(f.get()) == 0;
  const int64_t bytes = written ? static_cast<int64_t>(std::ftell(f.get())) : -1;
  const bool closed = std::fclose(f.release()) == 0;
  if (!written || !closed) {
    *error = "cannot write " + tmp + ": " + Errno();
    std::remove(tmp.c_str());
    return -1;
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    *error = "cannot rename " + tmp + " to " + path + ": " + Errno();
    std::remove(tmp.c_str());
    return -1;
  }
  return bytes;
}

void SpillFileReader::Closer::operator()(std::FILE* f) const {
  if (f) std::fclose(f);
}

bool SpillFileReader::Open(const std::string& path, size_t num_header,
                           std::vector<int64_t>* header, std::string* error) {
  path_ = path;
  num_mats_ = next_ = 0;
  file_.reset(std::fopen(path.c_str(), "rb"));
  if (!file_) {
    *error = "cannot open " + path + ": " + Errno();
    return false;
  }
  auto fail = [&](const std::string& why) {
    *error = path + ": " + why;
    return false;
  };
  int64_t counts[3];
  if (!ReadAll(file_.get(), counts, sizeof(counts))) return fail("truncated header");
  if (counts[0] != kSpillMagic) return fail("not a spill file");
  if (counts[1] != static_cast<int64_t>(num_header) || counts[2] < 0 || counts[2] > 64) {
    return fail("unexpected header layout");
  }
  header->resize(num_header);
  if (!ReadAll(file_.get(), header->data(), num_header * sizeof(int64_t))) return fail("truncated");
  num_mats_ = counts[2];
  return true;
}

bool SpillFileReader::ReadMat(cv::Mat* m, std::string* error) {
  auto fail = [&](const std::string& why) {
    *error = path_ + ": " + why;
    return false;
  };
  if (!file_ || next_ >= num_mats_) return fail("no more matrices");
  ++next_;
  int32_t shape[3];
  if (!ReadAll(file_.get(), shape, sizeof(shape))) return fail("truncated matrix header");
  // Patches are at most 2^16 px a side; an encoded (PNG) blob is one long row.
  if (shape[1] < 0 || shape[2] < 0 || shape[1] > (1 << 16) || shape[2] > (1 << 30) ||
      static_cast<int64_t>(shape[1]) * shape[2] > (int64_t{1} << 30)) {
    return fail("bad matrix size");
  }
  if (m->empty()) {
    m->create(shape[1], shape[2], shape[0]);
  } else if (m->type() != shape[0] || m->rows != shape[1] || m->cols != shape[2]) {
    return fail("matrix " + std::to_string(next_ - 1) + " has the wrong size or type");
  }
  if (m->isContinuous()) {
    if (!ReadAll(file_.get(), m->data, m->total() * m->elemSize())) return fail("truncated data");
  } else {
    for (int y = 0; y < m->rows; ++y) {
      if (!ReadAll(file_.get(), m->ptr(y), m->cols * m->elemSize())) return fail("truncated data");
    }
  }
  return true;
}

int64_t SpillFileReader::bytes_read() const {
  return file_ ? static_cast<int64_t>(std::ftell(file_.get())) : 0;
}

int64_t ReadSpillFile(const std::string& path, size_t num_header, std::vector<int64_t>* header,
                      std::vector<cv::Mat>* mats, std::string* error) {
  SpillFileReader reader;
  if (!reader.Open(path, num_header, header, error)) return -1;
  mats->clear();
  for (int64_t i = 0; i < reader.num_mats(); ++i) {
    cv::Mat m;
    if (!reader.ReadMat(&m, error)) return -1;
    mats->push_back(m);
  }
  return reader.bytes_read();
}

size_t CachedKeyframe::MemoryBytes() const {
  return sizeof(*this) + bgr.total() * bgr.elemSize() + weight.total() * weight.elemSize();
}

namespace {

// Spill layouts of a keyframe patch (header[2]).
constexpr int64_t kRawPatch = 0;      // raw bgr + raw float weight
constexpr int64_t kCompactPatch = 1;  // PNG bgr + 16-bit PNG of the quantised weight

// A lossless PNG of `image` (8- or 16-bit, 1/3/4 channels) as one CV_8U row; fast
// compression level: spills are on the blender thread's path.
bool EncodePng(const cv::Mat& image, cv::Mat* blob) {
  std::vector<uchar> buf;
  if (!cv::imencode(".png", image, buf, {cv::IMWRITE_PNG_COMPRESSION, 1})) return false;
  *blob = cv::Mat(1, static_cast<int>(buf.size()), CV_8U);
  std::copy(buf.begin(), buf.end(), blob->data);
  return true;
}

cv::Mat DecodePng(const cv::Mat& blob) {
  if (blob.type() != CV_8U || blob.empty()) return cv::Mat();
  return cv::imdecode(blob, cv::IMREAD_UNCHANGED);
}

float FloatFromBits(int64_t bits) {
  const uint32_t b = static_cast<uint32_t>(bits);
  float f;
  std::memcpy(&f, &b, sizeof(f));
  return f;
}

int64_t BitsFromFloat(float f) {
  uint32_t b;
  std::memcpy(&b, &f, sizeof(b));
  return b;
}

// q (CV_16U) → weight (CV_32F); the one formula both the quantiser and the decoder use.
cv::Mat Dequantize(const cv::Mat& q, float scale) {
  cv::Mat w;
  q.convertTo(w, CV_32F, scale);
  return w;
}

}  // namespace

cv::Mat QuantizeWeight(const cv::Mat& weight, float* scale) {
  double max_w = 0;
  cv::minMaxLoc(weight, nullptr, &max_w);
  *scale = max_w > 0 ? static_cast<float>(max_w / 65535.0) : 1.0f;
  cv::Mat q;
  weight.convertTo(q, CV_16U, 1.0 / *scale);  // rounds to nearest, saturates at 0 and 65535
  return Dequantize(q, *scale);
}

bool CachedKeyframe::Serialize(const std::string& path, std::string* error,
                               int64_t* bytes) const {
  if (weight_scale > 0 && bgr.type() == CV_8UC3) {
    cv::Mat q, png_bgr, png_q;
    weight.convertTo(q, CV_16U, 1.0 / weight_scale);
    if (EncodePng(bgr, &png_bgr) && EncodePng(q, &png_q)) {
      *bytes = WriteSpillFile(path, {offset.x, offset.y, kCompactPatch, BitsFromFloat(weight_scale)},
                              {png_bgr, png_q}, error);
      return *bytes >= 0;
    }
    LOG(WARNING) << "TileStore: PNG encoding failed, spilling " << path << " raw";
  }
  *bytes = WriteSpillFile(path, {offset.x, offset.y, kRawPatch, 0}, {bgr, weight}, error);
  return *bytes >= 0;
}

std::unique_ptr<CachedKeyframe> CachedKeyframe::Deserialize(const std::string& path,
                                                            std::string* error,
                                                            int64_t* bytes) {
  std::vector<int64_t> header;
  std::vector<cv::Mat> mats;
  *bytes = ReadSpillFile(path, 4, &header, &mats, error);
  if (*bytes < 0) return nullptr;
  auto keyframe = std::make_unique<CachedKeyframe>();
  if (mats.size() == 2 && header[2] == kCompactPatch) {
    keyframe->weight_scale = FloatFromBits(header[3]);
    keyframe->bgr = DecodePng(mats[0]);
    const cv::Mat q = DecodePng(mats[1]);
    if (q.type() == CV_16UC1) keyframe->weight = Dequantize(q, keyframe->weight_scale);
  } else if (mats.size() == 2 && header[2] == kRawPatch) {
    keyframe->bgr = mats[0];
    keyframe->weight = mats[1];
  }
  if (keyframe->bgr.empty() || keyframe->weight.type() != CV_32FC1 ||
      keyframe->bgr.size() != keyframe->weight.size()) {
    *error = path + ": not a keyframe patch";
    return nullptr;
  }
  keyframe->offset = cv::Point(static_cast<int>(header[0]), static_cast<int>(header[1]));
  return keyframe;
}

size_t SourceImage::MemoryBytes() const { return sizeof(*this) + image.total() * image.elemSize(); }

// Raw: camera frames shrink little under lossless PNG (to ~2/3), and encoding them cost a
// quarter of `orthofuse run`'s CPU on phantom3-village, on the back end's critical path.
// (Deserialize still reads PNG spills.)
bool SourceImage::Serialize(const std::string& path, std::string* error, int64_t* bytes) const {
  *bytes = WriteSpillFile(path, {kRawPatch}, {image}, error);
  return *bytes >= 0;
}

std::unique_ptr<SourceImage> SourceImage::Deserialize(const std::string& path, std::string* error,
                                                      int64_t* bytes) {
  std::vector<int64_t> header;
  std::vector<cv::Mat> mats;
  *bytes = ReadSpillFile(path, 1, &header, &mats, error);
  if (*bytes < 0) return nullptr;
  auto source = std::make_unique<SourceImage>();
  if (mats.size() == 1) source->image = header[0] == kCompactPatch ? DecodePng(mats[0]) : mats[0];
  if (source->image.empty()) {
    *error = path + ": not a source image";
    return nullptr;
  }
  return source;
}

TileStore::Codec TileCodec(const MultibandTile::Options& tile_options) {
  TileStore::Codec codec;
  codec.file_name = [](const TileKey& k) {
    return std::to_string(k.col) + "_" + std::to_string(k.row) + ".tile";
  };
  codec.load = [tile_options](const std::string& path, std::string* error, int64_t* bytes) {
    return MultibandTile::Deserialize(path, tile_options, error, bytes);
  };
  return codec;
}

KeyframeStore::Codec KeyframeCodec() {
  KeyframeStore::Codec codec;
  codec.file_name = [](const int64_t& id) { return "kf_" + std::to_string(id) + ".kf"; };
  codec.load = &CachedKeyframe::Deserialize;
  return codec;
}

SourceImageStore::Codec SourceImageCodec() {
  SourceImageStore::Codec codec;
  codec.file_name = [](const int64_t& id) { return "src_" + std::to_string(id) + ".img"; };
  codec.load = &SourceImage::Deserialize;
  return codec;
}

// ---- SpillStore -------------------------------------------------------------------------

// glibc keeps freed heap memory resident (a spilled entry's buffers, mid-sized temporaries of
// the rectifier and the writers) and reuses it only for requests that fit: 150-200 MB free
// but resident on a long survey (docs/benchmarks.md, "Survey memory"). malloc_trim(0) gives
// whole free pages back (MADV_DONTNEED), a few ms per call; it lowers the resident set
// between keyframes (1256 → 1154 MB measured), not the peak, whose free heap the next
// keyframe's temporaries reuse.
void ReleaseFreedMemory() {
#if defined(__GLIBC__)
  malloc_trim(0);
#endif
}

template <typename K, typename V, typename H>
SpillStore<K, V, H>::~SpillStore() {
  for (const auto& [key, entry] : entries_) {
    if (!entry.value) std::remove(Path(key).c_str());
  }
}

template <typename K, typename V, typename H>
V* SpillStore<K, V, H>::Get(const K& key) {
  auto it = entries_.find(key);
  if (it == entries_.end()) return nullptr;
  Entry& entry = it->second;
  if (!entry.value) {
    Trim();  // make room first, so resident bytes stay <= budget + this entry
    const std::string path = Path(key);
    std::string error;
    int64_t bytes = 0;
    std::unique_ptr<V> value = codec_.load(path, &error, &bytes);
    if (!value) {
      LOG(ERROR) << "TileStore: lost a spilled entry: " << error;
      throw InputError(path, "cannot restore a spilled entry: " + error);
    }
    std::remove(path.c_str());
    ++stats_.restored;
    stats_.bytes_read += bytes;
    MakeResident(key, &entry, std::move(value));
  } else {
    lru_.splice(lru_.begin(), lru_, entry.lru);
  }
  Trim(&key);
  return entry.value.get();
}

template <typename K, typename V, typename H>
V* SpillStore<K, V, H>::Put(const K& key, std::unique_ptr<V> value) {
  Erase(key);
  Trim();  // make room first, so resident bytes stay <= budget + this entry
  Entry& entry = entries_[key];
  MakeResident(key, &entry, std::move(value));
  Trim(&key);
  return entry.value.get();
}

template <typename K, typename V, typename H>
void SpillStore<K, V, H>::Erase(const K& key) {
  auto it = entries_.find(key);
  if (it == entries_.end()) return;
  if (it->second.value) {
    stats_.resident_bytes -= it->second.bytes;
    lru_.erase(it->second.lru);
  } else {
    std::remove(Path(key).c_str());
  }
  entries_.erase(it);
}

template <typename K, typename V, typename H>
void SpillStore<K, V, H>::Touch(const K& key) {
  auto it = entries_.find(key);
  if (it != entries_.end() && it->second.value) lru_.splice(lru_.begin(), lru_, it->second.lru);
}

template <typename K, typename V, typename H>
void SpillStore<K, V, H>::Trim(const K* keep) {
  // Oldest first; an entry that fails to spill stops the trimming (see ThrowIfSpillFailed).
  while (stats_.resident_bytes > options_.budget_bytes && spill_error_.empty()) {
    auto victim = std::prev(lru_.end());
    if (keep && *victim == *keep) {
      if (victim == lru_.begin()) return;  // only the entry in use is left
      --victim;
    }
    const K key = *victim;
    if (!Spill(key, &entries_.at(key))) return;
  }
  if (freed_since_trim_ >= kTrimEveryBytes) {
    freed_since_trim_ = 0;
    ReleaseFreedMemory();
  }
}

template <typename K, typename V, typename H>
void SpillStore<K, V, H>::ThrowIfSpillFailed() {
  if (spill_error_.empty()) return;
  std::string error;
  error.swap(spill_error_);
  throw InputError(options_.spill_dir, "cannot spill to disk (data kept in memory): " + error);
}

template <typename K, typename V, typename H>
bool SpillStore<K, V, H>::IsSpilled(const K& key) const {
  auto it = entries_.find(key);
  return it != entries_.end() && !it->second.value;
}

template <typename K, typename V, typename H>
std::vector<K> SpillStore<K, V, H>::Keys() const {
  std::vector<K> keys;
  keys.reserve(entries_.size());
  for (const auto& entry : entries_) keys.push_back(entry.first);
  return keys;
}

template <typename K, typename V, typename H>
void SpillStore<K, V, H>::MakeResident(const K& key, Entry* entry, std::unique_ptr<V> value) {
  entry->value = std::move(value);
  entry->bytes = entry->value->MemoryBytes();
  lru_.push_front(key);
  entry->lru = lru_.begin();
  stats_.resident_bytes += entry->bytes;
  stats_.peak_resident_bytes = std::max(stats_.peak_resident_bytes, stats_.resident_bytes);
}

template <typename K, typename V, typename H>
bool SpillStore<K, V, H>::Spill(const K& key, Entry* entry) {
  std::string error;
  if (!dir_ready_) {
    std::error_code ec;
    fs::create_directories(options_.spill_dir, ec);
    if (ec || options_.spill_dir.empty()) {
      error = "cannot create folder '" + options_.spill_dir + "': " + ec.message();
    }
    dir_ready_ = error.empty();
  }
  int64_t bytes = -1;
  if (error.empty() && entry->value->Serialize(Path(key), &error, &bytes)) {
    stats_.resident_bytes -= entry->bytes;
    freed_since_trim_ += entry->bytes;
    stats_.bytes_written += bytes;
    ++stats_.spilled;
    lru_.erase(entry->lru);
    entry->value.reset();
    return true;
  }
  ++stats_.spill_failures;
  LOG(WARNING) << "TileStore: spill failed, entry kept in memory: " << error;
  spill_error_ = error;
  return false;
}

template class SpillStore<TileKey, MultibandTile, TileKeyHash>;
template class SpillStore<int64_t, CachedKeyframe>;
template class SpillStore<int64_t, SourceImage>;

}  // namespace orthofuse
