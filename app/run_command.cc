// `orthofuse run`: frames → SLAM → time sync / georeference → ground model → mosaic.
#include "app/run_command.h"

#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include "app/footprint_coverage.h"
#include "app/input_summary.h"
#include "app/photo_run.h"
#include "app/session_files.h"
#include "blender/mosaic_session.h"
#include "blender/tile_grid.h"
#include "core/bounded_queue.h"
#include "core/frame_source.h"
#include "core/ground_plane.h"
#include "core/height_grid.h"
#include "core/photo_aligner.h"
#include "core/slam_system.h"
#include "gps_sync/gps_alignment_extension.h"
#include "gps_sync/geodesy.h"
#include "gps_sync/gps_log.h"
#include "gps_sync/sync_json.h"
#include "gps_sync/time_sync.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// The GPS log a run uses: --gps, else the input's log with the most fixes (photo folders:
// their EXIF fixes).
GpsLog PickGpsLog(const RunArgs& args, const InputSummary& summary, const AppConfig& config, std::string* path) {
  if (!args.gps.empty()) {
    *path = args.gps;
    return ReadGpsLog(args.gps, config.gps);
  }
  const GpsSummary* best = nullptr;
  for (const GpsSummary& g : summary.gps) {
    if (!g.error.empty() || g.log.fixes.empty()) continue;
    if (best == nullptr || g.log.fixes.size() > best->log.fixes.size()) best = &g;
  }
  if (best == nullptr) {
    std::string why = summary.gps.empty() ? "no GPS log found" : "no GPS log with fixes";
    for (const GpsSummary& g : summary.gps) {
      if (!g.error.empty()) why += "; " + g.path + ": " + g.error;
    }
    throw InputError(args.input, why + " (run needs GPS to georeference the map: give one with --gps FILE)");
  }
  *path = best->path;
  return best->log;
}

// The back end: everything downstream of the SLAM, on its own thread. Keyframes wait (in
// memory) until the first georeference is published, and each one until it has settled:
// local BA moves a keyframe on every new keyframe while it is in the BA window, so it is
// blended (and its map points go into the ground model) once it has not moved for
// kSettleKeyframes new keyframes — one blend instead of a blend at once and a re-blend when
// it leaves the window; the live view is kSettleKeyframes keyframes behind the SLAM. A
// keyframe whose central ground is mostly in the mosaic's already (RedundantView,
// blender.max_keyframe_overlap) is left out: on a video flight consecutive keyframes
// overlap by 90 % and more, and blending each costs time (and a re-blend at every re-pose)
// for little new ground. BA moving a blended keyframe later re-blends it once it has
// settled again; a new georeference re-poses every keyframe at once.
class Backend {
 public:
  static constexpr double kReposePx = 3.0;
  static constexpr int64_t kUpdateBatch = 10;
  static constexpr int64_t kSettleKeyframes = 5;
  // Re-blend thresholds (footprint move, mosaic px). While the flight goes on, a blended
  // keyframe is re-blended when BA or a new georeference moves it by kLiveReblendPx; the
  // session's ground model is refreshed every kUpdateBatch keyframes for the keyframes
  // blended from then on, without re-blending the others for it. The final pass, at the
  // final georeference and ground model, brings every keyframe to within kFinalReblendPx of
  // where it belongs (MosaicSession measures from each keyframe's footprint as blended, so
  // ground changes skipped during the flight are seen then). Re-blends during the flight are
  // for the live view only; re-blending for the ground there moved 60-75 % of all keyframes
  // at every refresh on phantom3-village (a keyframe is blended before the keyframes after
  // it have triangulated the leading part of its footprint, which then moves by metres).
  static constexpr double kLiveReblendPx = 3.0;
  static constexpr double kFinalReblendPx = 1.0;
  // Cell of the mosaic-coverage grid for RedundantView, mosaic px.
  static constexpr double kCoverageCellPx = 4.0;
  // RedundantView compares the central windows of the images (this fraction of the width and
  // height): the blending weight favours image centres, and with whole footprints a third
  // of the keyframes were kept on the default flight and PSNR against the truth fell from
  // 24.2 to 22.7 dB, each ground point then seen mostly near some image's edge.
  static constexpr double kCentralWindow = 0.5;

  Backend(const RunArgs& args, const AppConfig& config, const Camera& camera, std::vector<GpsFix> fixes,
          const LocalEnu& enu, int epsg, bool known_t_vg)
      : args_(args), config_(config), camera_(camera), enu_(enu), epsg_(epsg) {
    TimeSyncOptions sync_options = config.sync;
    if (known_t_vg) sync_options.known_t_vg_s = 0.0;
    sync_ = std::make_unique<TimeSync>(std::move(fixes), enu, sync_options);
  }

  // Thread-safe hooks for the SLAM (called from its mapper and tracker threads).
  BaExtensionFactory MakeBaFactory() {
    return [this](int map_id, const std::map<int64_t, TimestampNs>& times) -> std::unique_ptr<BundleAdjustmentExtension> {
      std::lock_guard<std::mutex> lock(sync_mutex_);
      if (!sync_->HasGeoreference(map_id)) return nullptr;
      std::map<int64_t, GpsKeyframeClock> clocks;
      for (const auto& [id, t] : times) clocks[id] = GpsKeyframeClock{t, map_id};
      return std::make_unique<GpsAlignmentExtension>(*sync_, clocks);
    };
  }
  PositionPredictor MakePredictor() {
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

  void Handle(const KeyframeMessage& m) {
    const auto start = Clock::now();
    HandleMessage(m);
    busy_s_ += Seconds(start, Clock::now());
  }

  void HandleMessage(const KeyframeMessage& m) {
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
    }
    if (published) {
      std::lock_guard<std::mutex> lock(sync_mutex_);
      LOG(INFO) << "georeference v" << sync_->published().version << ": " << sync_->published().BriefReport();
    }
    const bool is_new = m.kind == KeyframeMessage::Kind::kNew;
    if (is_new) ++new_keyframes_;
    last_moved_[m.id] = new_keyframes_;
    Apply(is_new);
  }

  // Photo sets arrive all at once: blending waits for the final georeference (one blend each).
  void HoldMosaic(bool hold) { hold_mosaic_ = hold; }

  // Final georeference and a last pass over every keyframe.
  void Finish() {
    const auto start = Clock::now();
    {
      std::lock_guard<std::mutex> lock(sync_mutex_);
      sync_->UpdateFinal();
    }
    Apply(/*new_keyframe=*/false, /*final_pass=*/true);
    if (session_) session_->Flush();
    final_s_ = Seconds(start, Clock::now());
  }

  // keyframes.csv: every keyframe of a georeferenced map (also those left out of the mosaic
  // as redundant views) at the final georeference; sync.json.
  void WriteOutputs(const std::string& out_dir) {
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
    if (!json) throw InputError(out_dir + "/sync.json", "write failed");
  }

  std::string Report() const {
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
                      static_cast<long long>(redundant_), 100.0 * config_.blender.max_keyframe_overlap);
        s += line;
      }
      for (const auto& [why, count] : session_->summary().rejected) s += "  rejected " + std::to_string(count) + "x: " + why + "\n";
    }
    s += "ground: " + ground_.BriefReport() + "\n";
    char busy[96];
    std::snprintf(busy, sizeof(busy), "back end: %.1f s busy during the flight, %.1f s final pass", busy_s_, final_s_);
    return s + busy;
  }
  int64_t keyframes_in_mosaic() const {
    int64_t n = 0;
    for (const auto& [id, k] : keyframes_) n += k.in_mosaic ? 1 : 0;
    return n;
  }

 private:
  struct KeptKeyframe {
    cv::Mat image;  // until it is in the mosaic (kept to retry a rejected keyframe)
    TimestampNs t_ns = 0;
    int map_id = 0;
    Rigid3d local;       // world_from_cam, SLAM frame
    std::vector<Eigen::Vector3d> points;
    Rigid3d enu;         // as last given to the mosaic
    bool in_mosaic = false;
    bool tried = false;  // AddKeyframe was called (and rejected unless in_mosaic)
    bool culled = false;
    bool points_in_ground = false;
  };

  // Brings the mosaic up to date after a keyframe message (`new_keyframe`: a new one, else
  // a BA update); with `final_pass` every keyframe is re-posed at the final georeference.
  void Apply(bool new_keyframe, bool final_pass = false) {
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
    // kReposePx mosaic pixels since the last re-pose, and once more at the end.
    bool sims_changed = final_pass;
    const double repose_m = kReposePx * (session_ ? session_->pixels().gsd_m : 0.0);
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
    // Every kUpdateBatch new keyframes the settled ones are re-posed; the ground model takes
    // the (bundle-adjusted) map points of each keyframe as it settles.
    const bool batch = sims_changed || (new_keyframe && new_keyframes_ % kUpdateBatch == 0);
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
    if (final_pass) session_->set_reblend_threshold_px(kFinalReblendPx);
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
          if (coverage_) coverage_->Add(GroundFootprint(enu_pose));
          last_moved_.erase(id);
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
  void RebuildCoverage() {
    coverage_ = std::make_unique<FootprintCoverage>(kCoverageCellPx * session_->pixels().gsd_m);
    for (const auto& [id, k] : keyframes_) {
      if (k.in_mosaic) coverage_->Add(GroundFootprint(k.enu));
    }
  }

  // The ground footprint of the keyframe's central window (kCentralWindow of the image's
  // width and height, where its blending weight is high) at `enu_pose`: its corners' rays on
  // the ground plane, ENU x-y; empty when a corner ray misses the ground or is clipped by the
  // view angle (an oblique view: no redundancy test).
  std::vector<cv::Point2f> GroundFootprint(const Rigid3d& enu_pose) const {
    const GroundPlane& plane = ground_.fallback();
    const double cos_clip = std::cos(config_.blender.max_view_angle_deg * M_PI / 180.0);
    const double cx = 0.5 * (camera_.width() - 1.0), cy = 0.5 * (camera_.height() - 1.0);
    const double dx = kCentralWindow * cx, dy = kCentralWindow * cy;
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
  bool RedundantView(int64_t id, const Rigid3d& enu_pose) const {
    const double max_overlap = config_.blender.max_keyframe_overlap;
    if (max_overlap >= 1.0 || !coverage_) return false;
    const std::vector<cv::Point2f> f = GroundFootprint(enu_pose);
    if (f.empty()) return false;
    const double covered = coverage_->CoveredFraction(f);
    if (covered <= max_overlap) return false;
    VLOG(1) << "keyframe " << id << " left out: " << 100.0 * covered << " % of its footprint is in the mosaic";
    return true;
  }

  // True if keyframe `id` came or was moved by BA, and has been left alone since for
  // kSettleKeyframes new keyframes.
  bool Settled(int64_t id) const {
    const auto it = last_moved_.find(id);
    return it != last_moved_.end() && new_keyframes_ - it->second >= kSettleKeyframes;
  }

  // Map points in ENU of every keyframe (`all`), or of the settled keyframes whose points are
  // not in the ground model yet: a keyframe still in the BA window gives its points once
  // they stop moving.
  std::vector<Eigen::Vector3d> GroundPoints(const std::map<int, Sim3d>& sims, bool all) {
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
  void RebuildGround(const std::map<int, Sim3d>& sims) {
    const std::vector<Eigen::Vector3d> points = GroundPoints(sims, true);
    GroundPlane plane;  // z = 0 at the ENU origin (the first fix) when nothing better is known
    PlaneFitOptions plane_options;
    plane_options.inlier_threshold_m = 2.0;
    PlaneFitSummary plane_summary;
    if (FitGroundPlane(points, plane_options, &plane, &plane_summary)) {
      VLOG(1) << "ground " << plane_summary.BriefReport();
    } else if (!points.empty()) {
      plane.point_in_enu = Eigen::Vector3d(0, 0, points[points.size() / 2].z());
    }
    HeightGridOptions grid_options;
    grid_options.cell_m = 10.0;
    ground_ = HeightGrid(plane, grid_options);
    ground_.AddPoints(points);
  }

  // Adds the map points of settled keyframes not yet in the ground model; how many.
  size_t AddSettledGroundPoints(const std::map<int, Sim3d>& sims) {
    const std::vector<Eigen::Vector3d> points = GroundPoints(sims, false);
    if (!points.empty()) ground_.AddPoints(points);
    return points.size();
  }

  void StartSession(const std::map<int, Sim3d>& sims) {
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
    const double gsd = args_.gsd_m > 0 ? args_.gsd_m : (heights.empty() ? 0.1 : heights[heights.size() / 2]);
    const TileGrid grid;
    MosaicSession::Options options;
    options.level = grid.LevelForGsd(gsd);
    options.num_bands = config_.blender.num_bands;
    options.memory_budget_mb = config_.blender.memory_budget_mb;
    options.gain.enabled = config_.blender.gain_compensation;
    options.ortho.max_view_angle_deg = config_.blender.max_view_angle_deg;
    options.enable_reblend = true;  // BA and the georeference move keyframes later
    // A keyframe is re-blended when its footprint moves by kLiveReblendPx (kFinalReblendPx
    // in the final pass): GPS-held poses jitter by tenths of a metre, and a 0.5 px threshold
    // re-blended for that jitter.
    options.reblend_threshold_px = kLiveReblendPx;
    session_ = std::make_unique<MosaicSession>(args_.out_dir, camera_, enu_, epsg_, grid, ground_, options);
    coverage_ = std::make_unique<FootprintCoverage>(kCoverageCellPx * session_->pixels().gsd_m);
    std::printf("run: georeferenced after %zu keyframes; mosaic level %d (%.3f m/px), EPSG:%d\n", keyframes_.size(),
                options.level, grid.GsdM(options.level), epsg_);
    std::fflush(stdout);
  }

  void Progress() {
    std::lock_guard<std::mutex> lock(sync_mutex_);
    const Georeference& g = sync_->published();
    std::printf("run: %lld keyframes blended, %zu tiles; t_vg %.3f s (sigma %.3f s%s), residual %.2f m\n",
                static_cast<long long>(blended_), session_->num_tiles(), g.t_vg_s, g.t_vg_sigma_s,
                g.t_vg_observable ? "" : ", not observable", g.residual_rms_m);
    std::fflush(stdout);
  }

  const RunArgs& args_;
  const AppConfig& config_;
  Camera camera_;
  LocalEnu enu_;
  int epsg_;
  mutable std::mutex sync_mutex_;
  std::unique_ptr<TimeSync> sync_;
  std::map<int64_t, KeptKeyframe> keyframes_;
  std::map<int, Sim3d> applied_;
  std::unique_ptr<MosaicSession> session_;
  HeightGrid ground_;
  int64_t blended_ = 0;
  int64_t redundant_ = 0;  // keyframes left out of the mosaic as redundant views
  std::unique_ptr<FootprintCoverage> coverage_;  // ground of the blended keyframes (after StartSession)
  bool hold_mosaic_ = false;
  double busy_s_ = 0;   // in Handle()
  double final_s_ = 0;  // in Finish()
  int64_t new_keyframes_ = 0;
  std::map<int64_t, int64_t> last_moved_;  // keyframe new or moved by BA → new_keyframes_ then (until settled)
};

}  // namespace

int RunRun(const RunArgs& args, const AppConfig& config) {
  const auto t0 = Clock::now();
  std::error_code ec;
  if (fs::exists(args.out_dir, ec) && !fs::is_empty(args.out_dir, ec) && !args.force) {
    throw InputError(args.out_dir, "the session folder is not empty (use --force to write into it)");
  }
  fs::create_directories(args.out_dir, ec);
  if (ec) throw InputError(args.out_dir, "cannot create the session folder: " + ec.message());

  const InputSummary summary = SummariseInput(args.input, config.camera.profile, config);
  if (!summary.frames) throw InputError(args.input, "run needs frames (a flight folder, video, photo or NPU folder)");
  if (!summary.camera) throw InputError(args.input, "no camera model: " + summary.camera_text);
  std::string gps_path;
  GpsLog log = PickGpsLog(args, summary, config, &gps_path);
  const bool photos = summary.frames->kind == "photo-folder";
  const GpsFix& first = log.fixes.front();
  const Geodetic origin{first.lat_deg, first.lon_deg, std::isfinite(first.alt_m) ? first.alt_m : 0.0};
  const LocalEnu enu(origin);
  const int epsg = config.map.Epsg() != 0 ? config.map.Epsg() : UtmProjection::ForFirstFix(origin.lat_deg, origin.lon_deg).epsg();
  std::printf("run: %s, %s\n  camera: %s\n  GPS: %s (%zu fixes, %s), ENU origin %.7f %.7f, EPSG:%d\n",
              summary.kind.c_str(), summary.frames->BriefReport().c_str(), summary.camera_text.c_str(),
              gps_path.c_str(), log.fixes.size(), log.format.c_str(), origin.lat_deg, origin.lon_deg, epsg);
  std::fflush(stdout);

  // Photo folders: the PhotoAligner instead of the SLAM (app/photo_run.h).
  if (photos) return RunPhotoFolder(args, config, summary, log, enu, epsg, nullptr);
  Backend backend(args, config, *summary.camera, log.fixes, enu, epsg, photos);
  SlamOptions slam_options = config.slam;
  slam_options.deterministic = slam_options.deterministic || args.deterministic;
  Slam slam(*summary.camera, slam_options);
  slam.SetBaExtensionFactory(backend.MakeBaFactory());
  slam.SetPositionPredictor(backend.MakePredictor());

  // The back end runs on its own thread, fed through a bounded queue (back-pressure).
  BoundedQueue<KeyframeMessage> queue(64);
  std::string backend_error;
  std::thread backend_thread([&] {
    try {
      while (std::optional<KeyframeMessage> m = queue.Pop()) backend.Handle(*m);
    } catch (const std::exception& e) {
      backend_error = e.what();
      queue.Close();
    }
  });

  std::unique_ptr<FrameSource> source = OpenFrameSource(args.input, config.frames);
  const int64_t total = source->Info().frame_count;
  Frame frame;
  int64_t n = 0;
  const auto t_slam = Clock::now();
  TrackingState last_state = TrackingState::kNoImages;
  while ((args.max_frames < 0 || n < args.max_frames) && source->Next(&frame)) {
    ++n;
    const TrackingState state = slam.Track(frame);
    if (state != last_state) {
      std::printf("run: frame %lld: %s\n", static_cast<long long>(frame.index), ToString(state));
      last_state = state;
    }
    for (KeyframeMessage& m : slam.TakeMessages()) {
      if (!queue.Push(std::move(m))) break;
    }
    if (n % 100 == 0) {
      const SlamStats s = slam.Stats();
      std::printf("run: frame %lld/%lld, %lld keyframes, %.1f frames/s\n", static_cast<long long>(n),
                  static_cast<long long>(total), static_cast<long long>(s.keyframes), n / Seconds(t_slam, Clock::now()));
      std::fflush(stdout);
    }
    if (!backend_error.empty()) break;
  }
  slam.Finish();
  for (KeyframeMessage& m : slam.TakeMessages()) queue.Push(std::move(m));
  queue.Close();
  backend_thread.join();
  if (!backend_error.empty()) throw InputError(args.out_dir, "back end: " + backend_error);
  backend.Finish();
  backend.WriteOutputs(args.out_dir);
  const SlamStats stats = slam.Stats();
  const double wall = Seconds(t0, Clock::now());
  std::printf("run: %s\n%s\nrun: %lld frames in %.1f s (%.1f frames/s end to end), %lld keyframes in the mosaic\n",
              stats.BriefReport().c_str(), backend.Report().c_str(), static_cast<long long>(n), wall, n / wall,
              static_cast<long long>(backend.keyframes_in_mosaic()));
  std::printf("run: session in %s (mosaic.vrt, tiles/, keyframes.csv, sync.json)\n", args.out_dir.c_str());
  return backend.keyframes_in_mosaic() > 0 ? 0 : 1;
}

}  // namespace orthofuse
