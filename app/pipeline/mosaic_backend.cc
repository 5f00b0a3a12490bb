#include "app/pipeline/mosaic_backend.h"

#include <cerrno>
#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "app/pipeline/session_files.h"
#include "blender/tile_grid.h"
#include "core/geometry/ground_plane.h"
#include "gps_sync/gps_alignment_extension.h"
#include "gps_sync/sync_json.h"
#include "core/base/io_error.h"

namespace orthofuse {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

}  // namespace

MosaicBackend::MosaicBackend(const AppConfig& config, const Camera& camera, const LocalEnu& enu, int epsg,
                             std::vector<GpsFix> fixes, bool known_t_vg, std::string out_dir, double gsd_m,
                             Emit emit)
    : config_(config), options_(config.pipeline), camera_(camera), enu_(enu), epsg_(epsg),
      out_dir_(std::move(out_dir)), gsd_m_(gsd_m), emit_(std::move(emit)) {
  TimeSyncOptions sync_options = config.sync;
  if (known_t_vg) sync_options.known_t_vg_s = 0.0;
  sync_ = std::make_unique<TimeSync>(std::move(fixes), enu, sync_options);
}

BaExtensionFactory MosaicBackend::MakeBaFactory() {
  return [this](int map_id, const std::map<int64_t, TimestampNs>& times) -> std::unique_ptr<BundleAdjustmentExtension> {
    std::lock_guard<std::mutex> lock(sync_mutex_);
    if (!sync_->HasGeoreference(map_id)) return nullptr;
    std::map<int64_t, GpsKeyframeClock> clocks;
    for (const auto& [id, t] : times) clocks[id] = GpsKeyframeClock{t, map_id};
    return std::make_unique<GpsAlignmentExtension>(*sync_, clocks);
  };
}

PositionPredictor MosaicBackend::MakePredictor() {
  return [this](int map_id, TimestampNs t, Eigen::Vector3d* p_local) {
    std::lock_guard<std::mutex> lock(sync_mutex_);
    if (!sync_->HasGeoreference(map_id)) return false;
    Eigen::Vector3d p_enu;
    Eigen::Matrix3d cov;
    if (!sync_->GpsAtVideoTime(t, &p_enu, &cov)) return false;
    *p_local = sync_->CurrentEnuFromLocal(map_id).Inverse() * p_enu;
    return true;
  };
}

void MosaicBackend::AddFixes(const std::vector<GpsFix>& fixes) {
  std::lock_guard<std::mutex> lock(sync_mutex_);
  pending_fixes_.insert(pending_fixes_.end(), fixes.begin(), fixes.end());
}

void MosaicBackend::TakePendingFixes() {
  std::lock_guard<std::mutex> lock(sync_mutex_);
  if (pending_fixes_.empty()) return;
  sync_->AddFixes(pending_fixes_);
  pending_fixes_.clear();
}

void MosaicBackend::Handle(const KeyframeMessage& m) {
  const auto start = Clock::now();
  TakePendingFixes();
  HandleMessage(m);
  busy_s_ += SecondsSince(start);
}

void MosaicBackend::HandleMessage(const KeyframeMessage& m) {
  KeptKeyframe& k = keyframes_[m.id];
  if (m.kind == KeyframeMessage::Kind::kNew) {
    k.image = m.image;
    k.t_ns = m.t_ns;
    k.map_id = m.map_id;
  }
  if (m.kind == KeyframeMessage::Kind::kCulled) {
    // A culled keyframe keeps its image in the mosaic, at its last pose: it was a good view,
    // only redundant for the SLAM. The sync keeps it too, as a sample of the trajectory:
    // culling leaves gaps of up to 5 s between the SLAM's keyframes, and the map's curve is
    // cut at gaps over sync.max_keyframe_gap_s (3 s), which left up to a quarter of the
    // fixes of a 150 s flight unpaired with the map.
    k.culled = true;
    return;
  }
  k.local = m.world_from_cam;
  k.points = m.points_in_world;
  bool published = false;
  Georeference g;
  {
    std::lock_guard<std::mutex> lock(sync_mutex_);
    const SyncKeyframe s{m.id, m.t_ns, m.world_from_cam.translation, m.map_id,
                         m.world_from_cam.rotation * Eigen::Vector3d::UnitZ()};
    if (m.kind == KeyframeMessage::Kind::kNew) {
      sync_->AddKeyframe(s);
      published = sync_->Update();
    } else {
      sync_->UpdateKeyframe(s);
    }
    if (published) g = sync_->published();
  }
  if (published) {
    LOG(INFO) << "georeference v" << g.version << ": " << g.BriefReport();
    emit_(GeoreferenceEvent{g.version, g.t_vg_s, g.t_vg_sigma_s, g.t_vg_observable, g.residual_rms_m,
                            g.enu_from_local, g.BriefReport()});
  }
  const bool is_new = m.kind == KeyframeMessage::Kind::kNew;
  if (is_new) ++new_keyframes_;
  last_moved_[m.id] = new_keyframes_;
  Apply(is_new);
}

void MosaicBackend::Finish() {
  const auto start = Clock::now();
  TakePendingFixes();
  Georeference g;
  bool published = false;
  {
    std::lock_guard<std::mutex> lock(sync_mutex_);
    const int64_t before = sync_->published().version;
    sync_->UpdateFinal();
    g = sync_->published();
    published = g.version != before;
  }
  if (published) {
    emit_(GeoreferenceEvent{g.version, g.t_vg_s, g.t_vg_sigma_s, g.t_vg_observable, g.residual_rms_m,
                            g.enu_from_local, g.BriefReport()});
  }
  Apply(/*new_keyframe=*/false, /*final_pass=*/true);
  if (session_) session_->Flush();
  final_s_ = SecondsSince(start);
}

void MosaicBackend::WriteOutputs(const std::string& out_dir) {
  std::map<int, Sim3d> sims;
  {
    std::lock_guard<std::mutex> lock(sync_mutex_);
    if (sync_->published().valid) sims = sync_->published().enu_from_local;
  }
  std::vector<std::pair<TimestampNs, Rigid3d>> rows;
  for (const auto& [id, k] : keyframes_) {
    const auto s = sims.find(k.map_id);
    if (s != sims.end()) rows.push_back({k.t_ns, s->second.TransformPose(k.local)});
  }
  std::sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  WriteKeyframesCsv(out_dir + "/keyframes.csv", rows, enu_);
  std::lock_guard<std::mutex> lock(sync_mutex_);
  std::ofstream json(out_dir + "/sync.json");
  json << SyncJson(*sync_);
  if (!json) throw IoError(out_dir + "/sync.json", "write failed", errno);
}

Georeference MosaicBackend::published() const {
  std::lock_guard<std::mutex> lock(sync_mutex_);
  return sync_->published();
}

std::string MosaicBackend::NoGeoreferenceReason() const {
  std::lock_guard<std::mutex> lock(sync_mutex_);
  if (sync_->published().valid) return "";
  if (sync_->history().empty()) {
    return "no estimate was made: " + std::to_string(sync_->keyframes().size()) + " keyframes (at least " +
           std::to_string(sync_->options().min_keyframes) + " needed)";
  }
  const std::string& status = sync_->history().back().status;
  return status.empty() ? "the last estimate failed without a reason" : status;
}

std::string MosaicBackend::Report() const {
  std::string s;
  {
    std::lock_guard<std::mutex> lock(sync_mutex_);
    s += "sync: " + sync_->published().BriefReport() + "\n";
  }
  if (session_) {
    s += "mosaic: " + session_->summary().BriefReport() + "\n";
    if (redundant_ > 0) {
      char line[128];
      std::snprintf(line, sizeof(line), "  left out %lldx: redundant view (over %.0f %% of its central ground in the mosaic already)\n",
                    static_cast<long long>(redundant_), 100.0 * options_.max_keyframe_overlap);
      s += line;
    }
    for (const auto& [why, count] : session_->summary().rejected) s += "  rejected " + std::to_string(count) + "x: " + why + "\n";
  }
  s += "ground: " + ground_.BriefReport() + "\n";
  char busy[96];
  std::snprintf(busy, sizeof(busy), "back end: %.1f s busy during the flight, %.1f s final pass", busy_s_, final_s_);
  return s + busy;
}

int64_t MosaicBackend::keyframes_in_mosaic() const {
  int64_t n = 0;
  for (const auto& [id, k] : keyframes_) n += k.in_mosaic ? 1 : 0;
  return n;
}

}  // namespace orthofuse
