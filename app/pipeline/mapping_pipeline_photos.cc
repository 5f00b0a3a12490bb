// The pipeline's photo mode (issue 22): the PhotoAligner instead of the SLAM
// (core/slam/photo_aligner.h: a sparse photo grid needs every photo matched against its
// neighbours, not a tracker). Each photo's own fix (and gimbal attitude) is its prior; a
// photo without a fix is placed by the images alone. Finish: the self-calibrating photo BA
// with its robust georeference and resection → PhotoSelection (take-off and landing, blurred,
// badly exposed, too oblique, unaligned photos left out, a WarningEvent each with its
// reason) → photos.csv and the refined camera (camera.yaml, written by the record) → the
// selected photos, read again and brought to the camera's size, through the same back end as
// the SLAM's keyframes (tiles, mosaic.vrt, keyframes.csv, sync.json), blended once all are
// aligned.
#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>

#include <opencv2/imgproc.hpp>

#include "app/pipeline/mapping_pipeline.h"
#include "app/pipeline/mosaic_backend.h"
#include "core/base/input_error.h"
#include "core/slam/photo_aligner.h"
#include "core/slam/photo_selection.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

std::string FileName(const std::string& path) { return fs::path(path).filename().string(); }

// photos.csv: per photo, aligned, group, in the mosaic or why not, GPS residual and weight.
void WritePhotosCsv(const std::string& path, const PhotoAlignment& a, const PhotoSelection& sel) {
  std::ofstream out(path);
  out << "name,id,aligned,group,in_mosaic,reason,gps_de_m,gps_dn_m,gps_du_m,gps_weight,height_m,off_nadir_deg\n";
  char buf[256];
  for (size_t i = 0; i < a.photos.size(); ++i) {
    const AlignedPhoto& p = a.photos[i];
    const PhotoChoice& c = sel.choices[i];
    std::snprintf(buf, sizeof(buf), ",%lld,%d,%d,%d,", static_cast<long long>(p.id), p.aligned ? 1 : 0, p.group,
                  c.blend ? 1 : 0);
    out << c.name << buf << '"' << c.reason << '"';
    std::snprintf(buf, sizeof(buf), ",%.3f,%.3f,%.3f,%.3f,%.2f,%.2f\n", p.gps_residual_m.x(), p.gps_residual_m.y(),
                  p.gps_residual_m.z(), p.gps_weight, c.height_m, c.off_nadir_deg);
    out << buf;
  }
  if (!out) throw InputError(path, "write failed");
}

}  // namespace

// The photo's fix: the one recorded for its file name (EXIF); for a separate log (no fix
// names a file), the fix nearest in time within 1 s.
const GpsFix* MappingPipeline::FixForPhoto(const Frame& frame) const {
  std::lock_guard<std::mutex> lock(fixes_mutex_);
  const std::string name = FileName(frame.name);
  const GpsFix* best = nullptr;
  bool named = false;
  for (const GpsFix& f : fixes_) {
    if (!f.source_name.empty()) {
      named = true;
      if (FileName(f.source_name) == name) return &f;
      continue;
    }
    const double dt = std::abs(NsToSeconds(f.t_g_ns - frame.t_v_ns));
    if (dt <= 1.0 && (best == nullptr || dt < std::abs(NsToSeconds(best->t_g_ns - frame.t_v_ns)))) best = &f;
  }
  return named ? nullptr : best;
}

// Photo mode keeps the fixes (the back end is made in FinishPhotos, with the refined camera);
// the ENU frame is fixed at the first photo, from the earliest fix pushed before it.
void MappingPipeline::PushPhoto(const Frame& frame) {
  {
    std::lock_guard<std::mutex> lock(fixes_mutex_);
    if (!photo_enu_) {
      if (fixes_.empty()) {
        Emit(WarningEvent{FileName(frame.name) + ": left out: no GPS fix pushed before the first photo"});
        Emit(FrameEvent{frame.index, frame.t_v_ns, "no fix", 0});
        return;
      }
      photo_enu_.emplace(PhotoOrigin());
    }
  }
  const GpsFix* fix = FixForPhoto(frame);
  const std::string name = FileName(frame.name);
  PhotoPrior prior;
  prior.id = frame.index;
  prior.name = name;
  prior.t_s = NsToSeconds(frame.t_v_ns);
  if (fix == nullptr || !std::isfinite(fix->lat_deg) || !std::isfinite(fix->lon_deg)) {
    Emit(WarningEvent{name + ": no GPS fix for this photo; it is placed by the images alone"});
    prior.has_fix = false;
  } else {
    prior.position =
        photo_enu_->Forward(Geodetic{fix->lat_deg, fix->lon_deg, std::isfinite(fix->alt_m) ? fix->alt_m : 0.0});
    prior.sigma_h_m = fix->hacc_m.value_or(config_.sync.default_hacc_m);
    prior.sigma_v_m = fix->vacc_m.value_or(config_.sync.default_vacc_m);
    if (fix->gimbal_ypr_deg) prior.world_from_cam_rotation = EnuFromCameraDjiGimbal(*fix->gimbal_ypr_deg);
  }
  const bool added = aligner_->AddPhoto(frame.image, prior);
  if (added) {
    photos_added_.push_back(frame.index);
    photo_priors_.push_back(prior);
    photo_t_ns_.push_back(frame.t_v_ns);  // its FrameEvent comes with its final state, in FinishPhotos
  } else {
    Emit(WarningEvent{name + ": left out: " + std::to_string(frame.image.cols) + "x" +
                      std::to_string(frame.image.rows) + ", not the camera's aspect ratio (or too few features)"});
    Emit(FrameEvent{frame.index, frame.t_v_ns, "skipped", 0});
  }
}

// Solves the alignment (self-calibrating), selects the photos to blend, writes photos.csv,
// makes the back end with the refined camera, then reads the selected photos again (only
// their features were kept) and hands each to the back end, which blends them all at the
// final georeference.
void MappingPipeline::FinishPhotos() {
  if (photos_added_.empty()) return;
  Emit(MilestoneEvent{"aligning " + std::to_string(aligner_->num_photos()) + " photos"});
  const PhotoAlignment a = aligner_->Solve();
  Emit(MilestoneEvent{"photos: " + a.summary.BriefReport()});
  const PhotoSelection sel = SelectPhotos(a, photo_priors_, PhotoSelectionOptions());
  Emit(MilestoneEvent{sel.BriefReport()});
  for (size_t i = 0; i < sel.choices.size(); ++i) {
    const PhotoChoice& c = sel.choices[i];
    if (!c.blend) Emit(WarningEvent{c.name + ": left out: " + c.reason});
    Emit(FrameEvent{a.photos[i].id, photo_t_ns_[i], c.blend ? "in mosaic" : (a.photos[i].aligned ? "left out" : "not aligned"), 0});
  }
  WritePhotosCsv(setup_.out_dir + "/photos.csv", a, sel);
  photo_summary_ = a.summary.BriefReport() + "; " + sel.BriefReport();

  // The mosaic camera (and the session's camera.yaml): the calibrated one at the most common
  // photo size.
  std::map<std::pair<int, int>, int> sizes;
  for (const AlignedPhoto& p : a.photos) ++sizes[{p.width, p.height}];
  const auto common =
      std::max_element(sizes.begin(), sizes.end(), [](const auto& x, const auto& y) { return x.second < y.second; });
  setup_.camera = common == sizes.end() ? a.camera : a.camera.Scaled(common->first.first, common->first.second);
  Emit(MilestoneEvent{a.summary.calibration});  // "camera: f ... (start ...), k1, k2 (tests)"
  if (!EnsureBackend()) return;

  std::map<int64_t, size_t> index_of;
  for (size_t i = 0; i < a.photos.size(); ++i) {
    if (sel.choices[i].blend) index_of[a.photos[i].id] = i;
  }
  std::unique_ptr<FrameSource> source = setup_.reopen_photos();
  const Camera& camera = setup_.camera;
  Frame frame;
  size_t fed = 0;
  while (fed < index_of.size() && source->Next(&frame)) {
    const auto it = index_of.find(frame.index);
    if (it == index_of.end()) continue;
    const AlignedPhoto& photo = a.photos[it->second];
    if (!photo.aligned) Emit(WarningEvent{FileName(frame.name) + ": not tied to the others; placed from its metadata alone"});
    KeyframeMessage m;
    m.kind = KeyframeMessage::Kind::kNew;
    m.id = photo.id;
    m.frame_index = frame.index;
    m.t_ns = frame.t_v_ns;
    m.world_from_cam = photo.world_from_cam;
    m.points_in_world = a.points[it->second];
    if (frame.image.cols != camera.width() || frame.image.rows != camera.height()) {
      cv::resize(frame.image, m.image, cv::Size(camera.width(), camera.height()), 0, 0, cv::INTER_LINEAR);
    } else {
      m.image = frame.image.clone();
    }
    backend_->Handle(m);
    ++fed;
  }
}

}  // namespace orthofuse
