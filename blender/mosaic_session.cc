#include "blender/mosaic_session.h"

#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <future>
#include <limits>
#include <stdexcept>

#include "blender/geotiff_io.h"
#include "core/base/input_error.h"

namespace orthofuse {
namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// Share of the memory budget for the kept source images (with re-blend); the rest is the
// blender's (tiles + keyframe patches). Source images are the size of a camera frame, the
// patches at mosaic resolution; both only matter for re-blends, which restore them on demand.
constexpr double kSourceBudgetFraction = 0.15;

std::unique_ptr<MapProjection> ProjectionOrThrow(int epsg) {
  try {
    return MapProjectionFromEpsg(epsg);
  } catch (const std::invalid_argument& e) {
    throw InputError("map CRS", e.what());
  }
}

}  // namespace

std::string MosaicSessionSummary::BriefReport() const {
  return std::to_string(keyframes_added) + " keyframes (" + std::to_string(keyframes_rejected) +
         " rejected), " + std::to_string(updates_reblended) + " re-blends (" +
         std::to_string(updates_skipped) + " below threshold), " + std::to_string(tile_writes) +
         " tile writes";
}

bool MosaicSession::Options::Check(std::string* reason) const {
  auto fail = [reason](const std::string& why) {
    if (reason) *reason = why;
    return false;
  };
  std::string why;
  if (level < 0) return fail("level must be >= 0, got " + std::to_string(level));
  if (!ortho.Check(&why)) return fail("ortho." + why);
  if (!weight.Check(&why)) return fail("weight." + why);
  if (!gain.Check(&why)) return fail("gain." + why);
  if (num_bands < 1 || num_bands > 8) return fail("num_bands must be in [1, 8], got " + std::to_string(num_bands));
  if (memory_budget_mb < 1) return fail("memory_budget_mb must be >= 1, got " + std::to_string(memory_budget_mb));
  if (!(reblend_threshold_px >= 0 && std::isfinite(reblend_threshold_px))) {
    return fail("reblend_threshold_px must be finite and >= 0");
  }
  if (flush_every_keyframes < 0) return fail("flush_every_keyframes must be >= 0");
  return true;
}

MosaicSession::MosaicSession(const std::string& session_dir, const Camera& camera, const LocalEnu& enu,
                             int epsg, const TileGrid& grid, const HeightGrid& ground, const Options& options)
    : session_dir_(session_dir),
      camera_(camera),
      enu_(enu),
      map_(ProjectionOrThrow(epsg)),
      grid_(grid),
      options_(options),
      ground_(ground.Snapshot()) {
  std::string why;
  if (!options_.Check(&why)) throw InputError("mosaic session options", why);
  if (options_.level > grid_.options().max_level) {
    throw InputError("mosaic session options", "level " + std::to_string(options_.level) +
                                                   " is beyond the tile grid's max_level");
  }
  pixels_ = MapPixelGrid{grid_.GsdM(options_.level)};
  options_.weight.gsd_ref_m = pixels_.gsd_m;
  ortho_ = std::make_unique<Orthorectifier>(camera_, enu_, *map_, pixels_, ground_, options_.ortho);

  TiledBlender::Options blend;
  blend.tile.num_bands = options_.num_bands;
  blend.tile.tile_size_px = grid_.tile_px();
  blend.spill_dir = session_dir_ + "/spill";
  blend.keep_keyframes = options_.enable_reblend;
  blend.quantize_keyframe_weights = options_.enable_reblend;  // compact spill files
  blend.memory_budget_mb = options_.enable_reblend
                               ? std::max(1, static_cast<int>(options_.memory_budget_mb * (1 - kSourceBudgetFraction)))
                               : options_.memory_budget_mb;
  if (!blend.Check(&why)) throw InputError("mosaic session options", why);
  blender_ = std::make_unique<TiledBlender>(blend);
  writer_ = std::make_unique<TileWriter>(session_dir_, map_->epsg(), grid_);
  SourceImageStore::Options source_options;
  source_options.budget_bytes =
      static_cast<size_t>(options_.memory_budget_mb * kSourceBudgetFraction * 1024.0 * 1024.0);
  source_options.spill_dir = blend.spill_dir;
  sources_ = std::make_unique<SourceImageStore>(source_options, SourceImageCodec());
  LOG(INFO) << "MosaicSession: " << session_dir_ << ", " << map_->Name() << ", level " << options_.level << " ("
            << pixels_.gsd_m << " m/px), " << options_.num_bands << " bands, budget " << options_.memory_budget_mb
            << " MiB, re-blend " << (options_.enable_reblend ? "on" : "off") << ", " << ground_.BriefReport();
}

MosaicSession::~MosaicSession() {
  if (pending_.empty()) return;
  try {
    Flush();
  } catch (const std::exception& e) {
    LOG(ERROR) << "MosaicSession: " << pending_.size() << " tiles not written at the end: " << e.what();
  }
}

OrthoPatch MosaicSession::Rectify(const cv::Mat& image, const Rigid3d& pose) const {
  const double height = ortho_->HeightAboveGround(pose.translation);
  const cv::Mat source_weight = KeyframeWeight(image.size(), camera_.K(), pose.rotation.toRotationMatrix(),
                                               height, options_.weight);
  return ortho_->Rectify(image, pose, &source_weight);
}

cv::Mat MosaicSession::MosaicUnder(const cv::Rect& rect) const {
  const int tile_px = grid_.tile_px();
  cv::Mat out(rect.size(), CV_8UC4, cv::Scalar::all(0));
  for (int row = blender_->TileIndex(rect.y); row <= blender_->TileIndex(rect.y + rect.height - 1); ++row) {
    for (int col = blender_->TileIndex(rect.x); col <= blender_->TileIndex(rect.x + rect.width - 1); ++col) {
      if (!blender_->HasTile(col, row)) continue;
      const cv::Rect tile(col * tile_px, row * tile_px, tile_px, tile_px);
      const cv::Rect both = tile & rect;
      if (both.empty()) continue;
      const auto it = pending_.find(TileKey{col, row});
      const cv::Mat bgra = it != pending_.end() ? it->second : blender_->CollapseTile(col, row);
      bgra(both - tile.tl()).copyTo(out(both - rect.tl()));
    }
  }
  return out;
}

void MosaicSession::CollapseIntoPending(const std::vector<TileKey>& keys) {
  for (const TileKey& key : keys) pending_[key] = blender_->CollapseTile(key.col, key.row);
  ReservePendingBytes();
}

// The pending tiles (~100 MB between two writes on a survey) and the rectified patches in
// flight (the largest so far, ~40 MB at 1080p: they are held while the tiles are at their
// budget) count against the memory budget: the blender's tiles get the budget minus them.
void MosaicSession::ReservePendingBytes() {
  size_t bytes = kPatchesInFlight * max_patch_bytes_;
  for (const auto& [key, bgra] : pending_) bytes += bgra.total() * bgra.elemSize();
  blender_->SetReservedBytes(bytes);
}

namespace {
size_t PatchBytes(const OrthoPatch& p) {
  size_t bytes = 0;
  for (const cv::Mat* m : {&p.bgr, &p.weight, &p.valid, &p.cos_incidence, &p.centre_radius}) {
    bytes += m->total() * m->elemSize();
  }
  return bytes;
}
}  // namespace

KeyframeReport MosaicSession::AddKeyframe(int64_t id, const cv::Mat& image, const Rigid3d& world_from_cam) {
  KeyframeReport report;
  if (image.empty() || image.type() != CV_8UC3) {
    report.reason = "not an 8-bit BGR image";
  } else if (image.cols != camera_.width() || image.rows != camera_.height()) {
    report.reason = "image size differs from the camera's";
  } else if (blender_->HasKeyframe(id)) {
    report.status = KeyframeReport::Status::kUnknownId;
    report.reason = "keyframe " + std::to_string(id) + " was already added (use UpdateKeyframe)";
    LOG(WARNING) << "MosaicSession: " << report.reason;
    return report;
  }
  const auto t0 = Clock::now();
  if (report.reason.empty()) {
    report.patch = Rectify(image, world_from_cam);
    report.reason = report.patch.rejected;
  }
  const auto t1 = Clock::now();
  report.rectify_ms = Ms(t0, t1);
  if (!report.reason.empty()) {
    ++summary_.keyframes_rejected;
    ++summary_.rejected[report.reason.substr(0, report.reason.find(':'))];
    VLOG(1) << "MosaicSession: keyframe " << id << " rejected: " << report.reason;
    return report;
  }
  OrthoPatch& patch = report.patch;
  if (PatchBytes(patch) > max_patch_bytes_) {
    max_patch_bytes_ = PatchBytes(patch);
    ReservePendingBytes();
  }
  // Exposure: match the keyframe to what is already blended where they overlap.
  report.gain = EstimateGain(patch.bgr, patch.valid, MosaicUnder(cv::Rect(patch.offset_px, patch.bgr.size())),
                             options_.gain);
  ApplyGain(report.gain, &patch.bgr);
  blender_->AddKeyframe(id, patch.bgr, patch.weight, patch.offset_px);
  report.tiles = blender_->TakeDirtyTiles();
  CollapseIntoPending(report.tiles);  // what a live viewer gets at once
  report.blend_ms = Ms(t1, Clock::now());
  report.status = KeyframeReport::Status::kBlended;
  if (options_.enable_reblend) {
    kept_[id] = KeptKeyframe{world_from_cam, world_from_cam, report.gain,
                             ortho_->FootprintSamples(world_from_cam, kFootprintSamples)};
    // A copy: frame sources may decode the next frame into the same buffer.
    sources_->Put(id, std::make_unique<SourceImage>(SourceImage{image.clone()}));
    sources_->ThrowIfSpillFailed();
  }
  ++summary_.keyframes_added;
  VLOG(1) << "MosaicSession: keyframe " << id << " into " << report.tiles.size() << " tiles, "
          << report.rectify_ms << " + " << report.blend_ms << " ms";
  if (options_.flush_every_keyframes > 0 && ++added_since_flush_ >= options_.flush_every_keyframes) {
    added_since_flush_ = 0;
    Flush();
    LOG(INFO) << "MosaicSession: " << summary_.BriefReport() << ", " << blender_->num_tiles() << " tiles";
  }
  return report;
}

double MosaicSession::MaxShiftPx(const std::vector<Eigen::Vector2d>& a, const std::vector<Eigen::Vector2d>& b) {
  double worst = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) {
    const bool fa = a[i].allFinite(), fb = b[i].allFinite();
    if (fa != fb) return std::numeric_limits<double>::infinity();  // the clip changed
    if (fa) worst = std::max(worst, (a[i] - b[i]).norm());
  }
  return worst;
}

std::vector<KeyframeReport> MosaicSession::ReblendAll(const std::vector<std::pair<int64_t, Rigid3d>>& jobs) {
  struct Timed {
    OrthoPatch patch;
    double ms = 0;
  };
  // Starts rectifying job i on a second thread. The source image is fetched here (restored
  // from the spill if needed: the store is this thread's); the copy of its header keeps the
  // pixels alive if the store later spills it.
  auto start = [this, &jobs](size_t i) {
    const SourceImage* source = sources_->Get(jobs[i].first);
    if (!source) throw std::logic_error("MosaicSession: kept keyframe without its source image");
    return std::async(std::launch::async, [this, image = source->image, pose = jobs[i].second] {
      const auto t0 = Clock::now();
      Timed t;
      t.patch = Rectify(image, pose);
      t.ms = Ms(t0, Clock::now());
      return t;
    });
  };
  std::vector<KeyframeReport> reports;
  reports.reserve(jobs.size());
  std::future<Timed> next;
  if (!jobs.empty()) next = start(0);
  for (size_t i = 0; i < jobs.size(); ++i) {
    Timed current = next.get();
    if (i + 1 < jobs.size()) next = start(i + 1);
    reports.push_back(FinishReblend(jobs[i].first, jobs[i].second, std::move(current.patch), current.ms));
    reports.back().patch = OrthoPatch();  // blended: its memory goes now, not with the batch
  }
  return reports;
}

KeyframeReport MosaicSession::FinishReblend(int64_t id, const Rigid3d& pose, OrthoPatch patch, double rectify_ms) {
  KeyframeReport report;
  KeptKeyframe& kept = kept_.at(id);
  kept.latest_pose = pose;
  report.patch = std::move(patch);
  report.rectify_ms = rectify_ms;
  const auto t1 = Clock::now();
  if (!report.patch.rejected.empty()) {
    // The new pose gives no patch: the keyframe leaves the mosaic.
    report.reason = report.patch.rejected;
    report.tiles = blender_->RemoveKeyframe(id);
    kept_.erase(id);
    sources_->Erase(id);
    LOG(WARNING) << "MosaicSession: keyframe " << id << " removed, its new pose is rejected: " << report.reason;
  } else {
    report.gain = kept.gain;
    ApplyGain(report.gain, &report.patch.bgr);
    report.tiles = blender_->UpdateKeyframe(id, report.patch.bgr, report.patch.weight, report.patch.offset_px);
    kept.blended_pose = pose;
    kept.blended_footprint = ortho_->FootprintSamples(pose, kFootprintSamples);
    report.status = KeyframeReport::Status::kBlended;
  }
  blender_->TakeDirtyTiles();
  CollapseIntoPending(report.tiles);
  report.blend_ms = Ms(t1, Clock::now());
  ++summary_.updates_reblended;
  sources_->ThrowIfSpillFailed();
  return report;
}

bool MosaicSession::NeedsReblend(int64_t id, const Rigid3d& pose, KeyframeReport* report) {
  if (!options_.enable_reblend) {
    report->status = KeyframeReport::Status::kUnchanged;
    report->reason = "re-blend is disabled (MosaicSession::Options::enable_reblend)";
    return false;
  }
  const auto it = kept_.find(id);
  if (it == kept_.end()) {
    report->status = KeyframeReport::Status::kUnknownId;
    report->reason = "keyframe " + std::to_string(id) + " is not in the mosaic";
    return false;
  }
  it->second.latest_pose = pose;
  const double shift = MaxShiftPx(ortho_->FootprintSamples(it->second.blended_pose, kFootprintSamples),
                                  ortho_->FootprintSamples(pose, kFootprintSamples));
  report->footprint_shift_px = shift;
  if (shift < options_.reblend_threshold_px) {
    report->status = KeyframeReport::Status::kUnchanged;
    ++summary_.updates_skipped;
    VLOG(1) << "MosaicSession: keyframe " << id << " moved " << shift << " px: below the threshold";
    return false;
  }
  return true;
}

KeyframeReport MosaicSession::UpdateKeyframe(int64_t id, const Rigid3d& world_from_cam) {
  return UpdateKeyframes({{id, world_from_cam}}).front();
}

std::vector<KeyframeReport> MosaicSession::UpdateKeyframes(const std::vector<std::pair<int64_t, Rigid3d>>& poses) {
  std::vector<KeyframeReport> reports(poses.size());
  std::vector<std::pair<int64_t, Rigid3d>> jobs;
  std::vector<size_t> job_report;
  for (size_t i = 0; i < poses.size(); ++i) {
    if (!NeedsReblend(poses[i].first, poses[i].second, &reports[i])) continue;
    jobs.push_back(poses[i]);
    job_report.push_back(i);
  }
  std::vector<KeyframeReport> done = ReblendAll(jobs);
  bool dirty = false;
  for (size_t j = 0; j < done.size(); ++j) {
    KeyframeReport& r = reports[job_report[j]];
    done[j].footprint_shift_px = r.footprint_shift_px;
    r = std::move(done[j]);
    VLOG(1) << "MosaicSession: keyframe " << jobs[j].first << " re-blended (moved " << r.footprint_shift_px
            << " px), " << r.tiles.size() << " tiles, " << r.rectify_ms << " + " << r.blend_ms << " ms";
    dirty = dirty || !r.tiles.empty();
  }
  if (dirty) Flush();
  return reports;
}

bool MosaicSession::RemoveKeyframe(int64_t id) {
  if (!options_.enable_reblend || !kept_.count(id)) return false;
  const std::vector<TileKey> tiles = blender_->RemoveKeyframe(id);
  blender_->TakeDirtyTiles();
  kept_.erase(id);
  sources_->Erase(id);
  CollapseIntoPending(tiles);
  Flush();
  return true;
}

int MosaicSession::SetGroundModel(const HeightGrid& ground, const std::vector<std::pair<int64_t, Rigid3d>>& poses,
                                  bool reblend) {
  ground_ = ground.Snapshot();
  ortho_ = std::make_unique<Orthorectifier>(camera_, enu_, *map_, pixels_, ground_, options_.ortho);
  if (!options_.enable_reblend) return 0;
  for (const auto& [id, pose] : poses) {
    const auto it = kept_.find(id);
    if (it != kept_.end()) it->second.latest_pose = pose;
  }
  if (!reblend) return 0;
  std::vector<int64_t> ids;
  for (const auto& entry : kept_) ids.push_back(entry.first);
  std::sort(ids.begin(), ids.end());  // deterministic order
  std::vector<std::pair<int64_t, Rigid3d>> jobs;
  for (const int64_t id : ids) {
    const KeptKeyframe& kept = kept_.at(id);
    const double shift = MaxShiftPx(kept.blended_footprint, ortho_->FootprintSamples(kept.latest_pose, kFootprintSamples));
    if (shift < options_.reblend_threshold_px) continue;
    VLOG(2) << "MosaicSession: keyframe " << id << " moved " << shift << " px under the new ground model"
            << " (the pose alone: "
            << MaxShiftPx(ortho_->FootprintSamples(kept.blended_pose, kFootprintSamples),
                          ortho_->FootprintSamples(kept.latest_pose, kFootprintSamples))
            << " px)";
    jobs.push_back({id, kept.latest_pose});
  }
  const int reblended = static_cast<int>(ReblendAll(jobs).size());
  LOG(INFO) << "MosaicSession: new ground model (" << ground_.BriefReport() << "): " << reblended << " of "
            << ids.size() << " keyframes re-blended";
  Flush();
  return reblended;
}

int64_t MosaicSession::Flush() {
  std::vector<TileEvent> events;
  events.reserve(pending_.size());
  for (const auto& [key, bgra] : pending_) {
    TileEvent e;
    e.tile = GridTile(key);
    writer_->WriteTile(e.tile, bgra);  // throws InputError naming the file: pending_ kept
    if (options_.write_weights) {
      const MultibandTile* tile = blender_->FindTile(key.col, key.row);
      if (tile != nullptr) {
        const std::string dir = session_dir_ + "/weights/L" + std::to_string(e.tile.level);
        std::error_code ec;
        std::filesystem::create_directories(dir, ec);
        WriteFloatGeoTiff(dir + "/" + std::to_string(e.tile.col) + "_" + std::to_string(e.tile.row) + ".tif",
                          tile->WeightSum(), grid_.TileRaster(e.tile, writer_->epsg()));
      }
    }
    e.version = ++tile_versions_[e.tile];
    e.kind = e.version == 1 ? TileEvent::Kind::kWritten : TileEvent::Kind::kUpdated;
    e.path = writer_->TilePath(e.tile);
    e.bgra = bgra;
    events.push_back(std::move(e));
  }
  pending_.clear();
  ReservePendingBytes();
  writer_->UpdateVrt();
  summary_.tile_writes += static_cast<int64_t>(events.size());
  // After the VRT, so that a listener sees tile and mosaic.vrt consistent.
  for (const TileEvent& e : events) {
    for (const auto& [handle, listener] : listeners_) listener(e);
  }
  // The written tiles' buffers (unless a listener keeps them) go back to the system: the
  // blender's tiles, mapped outside the heap, now grow into their share of the budget, and
  // the freed heap pages would otherwise stay resident beside them.
  const size_t written = events.size();
  events.clear();
  if (written > 0) ReleaseFreedMemory();
  VLOG(1) << "MosaicSession: wrote " << written << " tiles";
  return static_cast<int64_t>(written);
}

int MosaicSession::AddTileListener(std::function<void(const TileEvent&)> listener) {
  listeners_[next_listener_] = std::move(listener);
  return next_listener_++;
}

void MosaicSession::RemoveTileListener(int handle) { listeners_.erase(handle); }

const Rigid3d* MosaicSession::KeyframePose(int64_t id) const {
  const auto it = kept_.find(id);
  return it == kept_.end() ? nullptr : &it->second.latest_pose;
}

std::string MosaicSession::MemoryReport() const {
  return blender_->MemoryReport() + "; source images: " + sources_->stats().BriefReport();
}

void LoadMosaicSessionOptions(const ConfigNode& section, MosaicSession::Options* options) {
  section.Get("num_bands", &options->num_bands);
  section.Get("memory_budget_mb", &options->memory_budget_mb);
  section.Get("gain_compensation", &options->gain.enabled);
  section.Get("max_view_angle_deg", &options->ortho.max_view_angle_deg);
  section.Get("write_weights", &options->write_weights);
  section.Get("flush_every_keyframes", &options->flush_every_keyframes);
  if (options->flush_every_keyframes < 0) section.Fail("flush_every_keyframes", "must be >= 0 (0: only on Flush())");
  if (options->num_bands < 1 || options->num_bands > 8) section.Fail("num_bands", "must be in [1, 8], is " + std::to_string(options->num_bands));
  if (options->memory_budget_mb < 1) section.Fail("memory_budget_mb", "must be >= 1 MiB, is " + std::to_string(options->memory_budget_mb));
  const double angle = options->ortho.max_view_angle_deg;
  if (!(angle > 0 && angle <= 85)) section.Fail("max_view_angle_deg", "must be in (0, 85] degrees");
}

}  // namespace orthofuse
