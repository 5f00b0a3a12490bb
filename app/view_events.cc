#include "app/view_events.h"

#include <glog/logging.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <type_traits>
#include <utility>

namespace orthofuse {

ViewEventForwarder::ViewEventForwarder(MapScene* scene) : scene_(scene) {}

void ViewEventForwarder::operator()(const PipelineEvent& event) {
  std::visit(
      [this](const auto& e) {
        using T = std::decay_t<decltype(e)>;
        if constexpr (std::is_same_v<T, TileEvent>) {
          scene_->OnTileWritten(e.tile);
        } else if constexpr (std::is_same_v<T, FootprintEvent>) {
          Keyframe(e);
        } else if constexpr (std::is_same_v<T, MosaicStartedEvent>) {
          enu_ = std::make_unique<LocalEnu>(Geodetic{e.origin_lat_deg, e.origin_lon_deg, e.origin_alt_m});
          try {
            map_ = MapProjectionFromEpsg(e.epsg);
          } catch (const std::invalid_argument& err) {
            LOG(WARNING) << "view: mosaic in EPSG:" << e.epsg << " (" << err.what() << "): no footprints drawn";
            map_.reset();
          }
          std::vector<FootprintEvent> waiting = std::move(waiting_);
          waiting_.clear();
          for (const FootprintEvent& f : waiting) Keyframe(f);
        } else if constexpr (std::is_same_v<T, ProgressEvent>) {
          status_.frames = e.frames;
          status_.keyframes = e.blended;
          status_.fps = e.frames_per_s > 0 ? e.frames_per_s : std::numeric_limits<double>::quiet_NaN();
          scene_->OnStatus(status_);
        } else if constexpr (std::is_same_v<T, TrackingEvent>) {
          status_.tracking = e.state;
          scene_->OnStatus(status_);
        } else if constexpr (std::is_same_v<T, GeoreferenceEvent>) {
          status_.t_vg_s = e.t_vg_s;
          status_.t_vg_sigma_s = e.observable ? e.t_vg_sigma_s : std::numeric_limits<double>::quiet_NaN();
          status_.georef = "published v" + std::to_string(e.version);
          scene_->OnStatus(status_);
        }
      },
      event);
}

void ViewEventForwarder::Keyframe(const FootprintEvent& e) {
  if (enu_ == nullptr) {
    waiting_.push_back(e);
    return;
  }
  if (map_ == nullptr) {
    ++footprints_dropped_;
    return;
  }
  auto to_map = [this](const Eigen::Vector3d& p_in_enu, Eigen::Vector2d* xy_m) {
    const Geodetic g = enu_->Reverse(p_in_enu);
    return map_->TryForward(LatLon{g.lat_deg, g.lon_deg}, xy_m);
  };
  SessionFootprint f;
  f.id = e.keyframe_id;
  f.t_v_s = NsToSeconds(e.t_v_ns);
  f.order = static_cast<int>(e.order);
  f.map_id = e.map_id;
  for (const Eigen::Vector2d& c : e.corners_in_enu) {
    Eigen::Vector2d xy;
    if (!to_map(Eigen::Vector3d(c.x(), c.y(), 0.0), &xy)) {
      ++footprints_dropped_;
      return;
    }
    f.ring_m.push_back(xy);
  }
  TrackPoint centre;
  centre.t_s = f.t_v_s;
  const Eigen::Vector3d c_in_enu = e.enu_from_cam.translation;
  if (!to_map(c_in_enu, &centre.xy_m)) {
    ++footprints_dropped_;
    return;
  }
  centre.alt_m = enu_->Reverse(c_in_enu).alt_m;
  scene_->OnKeyframe(f, centre);
}

}  // namespace orthofuse
