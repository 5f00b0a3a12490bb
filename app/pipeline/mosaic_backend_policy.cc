#include "app/pipeline/mosaic_backend.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "blender/tile_grid.h"
#include "core/geometry/ground_plane.h"

// The back end's blending policy (see mosaic_backend.h): when keyframes are blended,
// re-posed and re-blended, the ground model, redundant views.
namespace orthofuse {

// Brings the mosaic up to date after a keyframe message (`new_keyframe`: a new one, else
// a BA update); with `final_pass` every keyframe is re-posed at the final georeference.
void MosaicBackend::Apply(bool new_keyframe, bool final_pass) {
  // The mosaic takes each published georeference as it is. TimeSync blends a correction
  // in over a few keyframes for the SLAM (BA's GPS term, relocalisation); following that
  // blend here would re-pose every keyframe at every step of it.
  std::map<int, Sim3d> sims;
  bool well_posed = false;
  {
    std::lock_guard<std::mutex> lock(sync_mutex_);
    const Georeference& g = sync_->published();
    if (g.valid) sims = g.enu_from_local;
    well_posed = g.t_vg_observable || g.t_vg_known;
  }
  if (sims.empty() || (hold_mosaic_ && !final_pass)) return;  // keyframes wait
  // The mosaic starts once t_vg is pinned down (a first estimate from a straight leg keeps
  // t_vg at its prior and can be metres off), or at the end of the flight whatever it is.
  if (!session_ && !well_posed && !final_pass) return;
  // Re-posing every keyframe costs a re-blend each: it is done only when the georeference
  // (a new publication, or one being blended in) moves some keyframe by more than
  // options_.repose_px mosaic pixels since the last re-pose, and once more at the end.
  bool sims_changed = final_pass;
  const double repose_m = options_.repose_px * (session_ ? session_->pixels().gsd_m : 0.0);
  for (const auto& [id, k] : keyframes_) {
    auto now = sims.find(k.map_id);
    auto then = applied_.find(k.map_id);
    if (now == sims.end()) continue;
    if (then == applied_.end()) {
      sims_changed = true;
      break;
    }
    const Eigen::Vector3d c = k.local.translation;
    if ((now->second * c - then->second * c).norm() > repose_m) {
      sims_changed = true;
      break;
    }
  }
  // Every options_.update_batch_keyframes new keyframes the settled ones are re-posed; the ground model takes
  // the (bundle-adjusted) map points of each keyframe as it settles.
  const bool batch = sims_changed || (new_keyframe && new_keyframes_ % options_.update_batch_keyframes == 0);
  if (!session_) {
    RebuildGround(sims);
    StartSession(sims);
  } else if (sims_changed) {
    RebuildGround(sims);  // map points moved with the georeference: rebuilt from all of them
  } else if (AddSettledGroundPoints(sims) > 0) {
    // Before the keyframes below are blended: a keyframe blended on the ground as it was
    // before its own points arrived lands metres off and is re-blended at the end.
    session_->SetGroundModel(ground_, {}, /*reblend=*/false);
  }
  if (final_pass) session_->set_reblend_threshold_px(options_.final_reblend_px);
  std::vector<std::pair<int64_t, Rigid3d>> moved;
  for (auto& [id, k] : keyframes_) {
    auto s = sims.find(k.map_id);
    if (s == sims.end() || (k.image.empty() && !k.in_mosaic)) continue;
    const Rigid3d enu_pose = s->second.TransformPose(k.local);
    if (!k.in_mosaic) {
      // A rejected keyframe (e.g. past the view-angle clip) is tried again only under a
      // new georeference; a new one waits until BA has settled it.
      if (k.tried && !sims_changed) continue;
      if (!k.tried && !final_pass && !Settled(id)) continue;
      // The last keyframes of the flight (blended in the final pass) are not tested: the
      // mosaic ends where the flight does.
      if (!k.tried && !final_pass && RedundantView(id, enu_pose)) {
        k.image.release();  // left out for good: Apply skips a keyframe without image or blend
        ++redundant_;
        continue;
      }
      k.tried = true;
      const KeyframeReport r = session_->AddKeyframe(id, k.image, enu_pose);
      k.in_mosaic = r.status == KeyframeReport::Status::kBlended;
      k.enu = enu_pose;
      if (k.in_mosaic) {
        k.image.release();  // the session keeps its own copy for re-blends
        if (coverage_) coverage_->Add(GroundFootprint(enu_pose, options_.central_window));
        last_moved_.erase(id);
        EmitFootprint(id, k);
      }
      if (!k.in_mosaic) VLOG(1) << "keyframe " << id << " not blended: " << r.reason;
      if (k.in_mosaic && ++blended_ % 25 == 0) Progress();
    } else if ((sims_changed && (!k.culled || final_pass)) || (batch && Settled(id))) {
      moved.push_back({id, enu_pose});
      k.enu = enu_pose;
      last_moved_.erase(id);
    }
  }
  if (batch) {
    int n = 0;
    if (sims_changed) {
      // One pass: each keyframe is re-blended at most once, at its newest pose on the
      // newest ground model, and only if its footprint moved.
      n = session_->SetGroundModel(ground_, moved);  // the session takes a snapshot
    } else {
      for (const KeyframeReport& r : session_->UpdateKeyframes(moved)) {
        n += r.status == KeyframeReport::Status::kBlended ? 1 : 0;
      }
    }
    VLOG(1) << "run: " << (sims_changed ? "re-pose" : "batch") << " after " << new_keyframes_ << " keyframes: "
            << moved.size() << " new poses, " << n << " re-blended";
  }
  if (sims_changed) {
    applied_ = sims;
    RebuildCoverage();
  }
}

// The mosaic's ground (for RedundantView) from every blended keyframe's pose as it is now.
void MosaicBackend::RebuildCoverage() {
  coverage_ = std::make_unique<FootprintCoverage>(options_.coverage_cell_px * session_->pixels().gsd_m);
  for (const auto& [id, k] : keyframes_) {
    if (k.in_mosaic) coverage_->Add(GroundFootprint(k.enu, options_.central_window));
  }
}

// The ground footprint of the keyframe's central window (window of the image's
// width and height, where its blending weight is high) at `enu_pose`: its corners' rays on
// the ground plane, ENU x-y; empty when a corner ray misses the ground or is clipped by the
// view angle (an oblique view: no redundancy test).
std::vector<cv::Point2f> MosaicBackend::GroundFootprint(const Rigid3d& enu_pose, double window) const {
  const GroundPlane& plane = ground_.fallback();
  const double cos_clip = std::cos(config_.blender.ortho.max_view_angle_deg * M_PI / 180.0);
  const double cx = 0.5 * (camera_.width() - 1.0), cy = 0.5 * (camera_.height() - 1.0);
  const double dx = window * cx, dy = window * cy;
  std::vector<cv::Point2f> corners;
  for (const Eigen::Vector2d& px : {Eigen::Vector2d(cx - dx, cy - dy), Eigen::Vector2d(cx + dx, cy - dy),
                                    Eigen::Vector2d(cx + dx, cy + dy), Eigen::Vector2d(cx - dx, cy + dy)}) {
    const Eigen::Vector3d ray = (enu_pose.rotation * camera_.Unproject(px)).normalized();
    Eigen::Vector3d p;
    if (-plane.normal_in_enu.dot(ray) < cos_clip || !plane.Intersect(enu_pose.translation, ray, &p)) return {};
    corners.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  }
  return corners;
}

// True if more than max_keyframe_overlap of keyframe `id`'s footprint at `enu_pose` is
// ground the mosaic has already.
bool MosaicBackend::RedundantView(int64_t id, const Rigid3d& enu_pose) const {
  const double max_overlap = options_.max_keyframe_overlap;
  if (max_overlap >= 1.0 || !coverage_) return false;
  const std::vector<cv::Point2f> f = GroundFootprint(enu_pose, options_.central_window);
  if (f.empty()) return false;
  const double covered = coverage_->CoveredFraction(f);
  if (covered <= max_overlap) return false;
  VLOG(1) << "keyframe " << id << " left out: " << 100.0 * covered << " % of its footprint is in the mosaic";
  return true;
}

// True if keyframe `id` came or was moved by BA, and has been left alone since for
// options_.settle_keyframes new keyframes.
bool MosaicBackend::Settled(int64_t id) const {
  const auto it = last_moved_.find(id);
  return it != last_moved_.end() && new_keyframes_ - it->second >= options_.settle_keyframes;
}

// Map points in ENU of every keyframe (`all`), or of the settled keyframes whose points are
// not in the ground model yet: a keyframe still in the BA window gives its points once
// they stop moving.
std::vector<Eigen::Vector3d> MosaicBackend::GroundPoints(const std::map<int, Sim3d>& sims, bool all) {
  std::vector<Eigen::Vector3d> points;
  for (auto& [id, k] : keyframes_) {
    auto s = sims.find(k.map_id);
    if (s == sims.end() || (!all && (k.points_in_ground || (last_moved_.count(id) && !Settled(id))))) continue;
    for (const Eigen::Vector3d& p : k.points) points.push_back(s->second * p);
    k.points_in_ground = true;
  }
  return points;
}

// A robust plane through every georeferenced map point (the fallback) and the coarse
// height grid over it.
void MosaicBackend::RebuildGround(const std::map<int, Sim3d>& sims) {
  const std::vector<Eigen::Vector3d> points = GroundPoints(sims, true);
  GroundPlane plane;  // z = 0 at the ENU origin (the first fix) when nothing better is known
  PlaneFitOptions plane_options;
  plane_options.inlier_threshold_m = options_.ground_inlier_threshold_m;
  PlaneFitSummary plane_summary;
  if (FitGroundPlane(points, plane_options, &plane, &plane_summary)) {
    VLOG(1) << "ground " << plane_summary.BriefReport();
  } else if (!points.empty()) {
    plane.point_in_enu = Eigen::Vector3d(0, 0, points[points.size() / 2].z());
  }
  HeightGridOptions grid_options;
  grid_options.cell_m = options_.ground_cell_m;
  ground_ = HeightGrid(plane, grid_options);
  ground_.AddPoints(points);
}

// Adds the map points of settled keyframes not yet in the ground model; how many.
size_t MosaicBackend::AddSettledGroundPoints(const std::map<int, Sim3d>& sims) {
  const std::vector<Eigen::Vector3d> points = GroundPoints(sims, false);
  if (!points.empty()) ground_.AddPoints(points);
  return points.size();
}

void MosaicBackend::StartSession(const std::map<int, Sim3d>& sims) {
  // GSD from the keyframes' median height above the ground plane.
  std::vector<double> heights;
  const double f = 0.5 * (camera_.fx() + camera_.fy());
  for (const auto& [id, k] : keyframes_) {
    auto s = sims.find(k.map_id);
    if (s == sims.end()) continue;
    const double h = ground_.fallback().DistanceTo(s->second.TransformPose(k.local).translation);
    if (h > 0) heights.push_back(h / f);
  }
  std::nth_element(heights.begin(), heights.begin() + heights.size() / 2, heights.end());
  const double gsd = gsd_m_ > 0 ? gsd_m_ : (heights.empty() ? 0.1 : heights[heights.size() / 2]);
  const TileGrid grid;
  MosaicSession::Options options = config_.blender;
  options.level = grid.LevelForGsd(gsd);
  options.enable_reblend = true;  // BA and the georeference move keyframes later
  // A keyframe is re-blended when its footprint moves by options_.live_reblend_px (options_.final_reblend_px
  // in the final pass): GPS-held poses jitter by tenths of a metre, and a 0.5 px threshold
  // re-blended for that jitter.
  options.reblend_threshold_px = options_.live_reblend_px;
  session_ = std::make_unique<MosaicSession>(out_dir_, camera_, enu_, epsg_, grid, ground_, options);
  coverage_ = std::make_unique<FootprintCoverage>(options_.coverage_cell_px * session_->pixels().gsd_m);
  session_->AddTileListener([this](const TileEvent& e) { emit_(e); });
  emit_(MosaicStartedEvent{enu_.origin().lat_deg, enu_.origin().lon_deg, enu_.origin().alt_m, options.level, grid.GsdM(options.level), epsg_, static_cast<int64_t>(keyframes_.size())});
}

void MosaicBackend::Progress() {
  MosaicProgressEvent e;
  {
    std::lock_guard<std::mutex> lock(sync_mutex_);
    const Georeference& g = sync_->published();
    e = MosaicProgressEvent{blended_, static_cast<int64_t>(session_->num_tiles()), g.t_vg_s, g.t_vg_sigma_s,
                            g.t_vg_observable, g.residual_rms_m};
  }
  emit_(e);
}

void MosaicBackend::EmitFootprint(int64_t id, const KeptKeyframe& k) {
  FootprintEvent e;
  e.keyframe_id = id;
  e.t_v_ns = k.t_ns;
  e.map_id = k.map_id;
  e.order = footprints_++;
  e.enu_from_cam = k.enu;
  for (const cv::Point2f& p : GroundFootprint(k.enu, 1.0)) e.corners_in_enu.emplace_back(p.x, p.y);
  emit_(e);
}

}  // namespace orthofuse
