// The pipeline's photo mode: the PhotoAligner instead of the SLAM (core/slam/photo_aligner.h:
// a sparse photo grid needs every photo matched against its neighbours, not a tracker). Each
// photo's own fix (and gimbal attitude) is its prior; the aligned poses are already in the
// ENU frame and go through the same back end as the SLAM's keyframes (so sync.json reports
// the fit of the aligned centres to the fixes), blended once all are aligned.
#include <glog/logging.h>

#include <cmath>
#include <filesystem>
#include <map>

#include "app/pipeline/mapping_pipeline.h"
#include "app/pipeline/mosaic_backend.h"
#include "core/slam/photo_aligner.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

std::string FileName(const std::string& path) { return fs::path(path).filename().string(); }

}  // namespace

// The photo's fix: the one recorded for its file name (EXIF), else the fix nearest in time
// within 1 s.
const GpsFix* MappingPipeline::FixForPhoto(const Frame& frame) const {
  std::lock_guard<std::mutex> lock(fixes_mutex_);
  const std::string name = FileName(frame.name);
  const GpsFix* best = nullptr;
  for (const GpsFix& f : fixes_) {
    if (!f.source_name.empty() && FileName(f.source_name) == name) return &f;
    const double dt = std::abs(NsToSeconds(f.t_g_ns - frame.t_v_ns));
    if (dt <= 1.0 && (best == nullptr || dt < std::abs(NsToSeconds(best->t_g_ns - frame.t_v_ns)))) best = &f;
  }
  return best;
}

void MappingPipeline::PushPhoto(const Frame& frame) {
  if (!EnsureBackend()) {
    Emit(WarningEvent{frame.name + ": no GPS fix pushed before the photo; skipped"});
    Emit(FrameEvent{frame.index, frame.t_v_ns, "skipped", 0});
    return;
  }
  const GpsFix* fix = FixForPhoto(frame);
  if (fix == nullptr) {
    Emit(WarningEvent{frame.name + ": no GPS fix for this photo; skipped"});
    Emit(FrameEvent{frame.index, frame.t_v_ns, "skipped", 0});
    return;
  }
  PhotoPrior prior;
  prior.id = frame.index;
  prior.position = backend_->enu().Forward(Geodetic{fix->lat_deg, fix->lon_deg, std::isfinite(fix->alt_m) ? fix->alt_m : 0.0});
  prior.sigma_h_m = fix->hacc_m.value_or(config_.sync.default_hacc_m);
  prior.sigma_v_m = fix->vacc_m.value_or(config_.sync.default_vacc_m);
  if (fix->gimbal_ypr_deg) prior.world_from_cam_rotation = EnuFromCameraDjiGimbal(*fix->gimbal_ypr_deg);
  const bool added = aligner_->AddPhoto(frame.image, prior);
  if (added) photos_added_.push_back(frame.index);
  Emit(FrameEvent{frame.index, frame.t_v_ns, added ? "photo" : "too few features", 0});
}

// Solves the alignment, then reads the photos again (only their features were kept) and
// hands each aligned one to the back end, which blends them all at the final georeference.
void MappingPipeline::FinishPhotos() {
  if (photos_added_.empty() || !backend_) return;
  Emit(MilestoneEvent{"aligning " + std::to_string(aligner_->num_photos()) + " photos"});
  const PhotoAlignment a = aligner_->Solve();
  Emit(MilestoneEvent{"photos: " + a.summary.BriefReport()});
  std::map<int64_t, size_t> index_of;
  for (size_t i = 0; i < a.photos.size(); ++i) index_of[a.photos[i].id] = i;
  std::unique_ptr<FrameSource> source = setup_.reopen_photos();
  Frame frame;
  size_t fed = 0;
  while (fed < photos_added_.size() && source->Next(&frame)) {
    const auto it = index_of.find(frame.index);
    if (it == index_of.end()) continue;
    const AlignedPhoto& photo = a.photos[it->second];
    if (!photo.aligned) Emit(WarningEvent{frame.name + ": not tied to the others; placed from its metadata alone"});
    KeyframeMessage m;
    m.kind = KeyframeMessage::Kind::kNew;
    m.id = photo.id;
    m.frame_index = frame.index;
    m.t_ns = frame.t_v_ns;
    m.world_from_cam = photo.world_from_cam;
    m.points_in_world = a.points[it->second];
    m.image = frame.image.clone();
    backend_->Handle(m);
    ++fed;
  }
}

}  // namespace orthofuse
