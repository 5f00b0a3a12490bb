#include "app/sim/sim_world.h"

#include <opencv2/imgcodecs.hpp>

#include <glog/logging.h>

#include <cmath>
#include <cstdio>
#include <sstream>

#include "app/sim/procedural_ground.h"
#include "app/sim/sim_relief.h"
#include "core/geometry/camera_io.h"

namespace orthofuse {
namespace {

// Distance from the nadir point to the farthest image corner on the ground, metres, with
// some room for the attitude jitter; `depth_m`: how far the ground may lie below the origin's.
double FootprintRadius(const Camera& camera, const SimScenario& s, double depth_m) {
  double max_slope = 0;
  for (const Eigen::Vector2d& px : {Eigen::Vector2d(0, 0), Eigen::Vector2d(camera.width(), 0),
                                    Eigen::Vector2d(0, camera.height()),
                                    Eigen::Vector2d(camera.width(), camera.height())}) {
    const Eigen::Vector3d ray = camera.Unproject(px);
    max_slope = std::max(max_slope, std::hypot(ray.x(), ray.y()) / std::max(ray.z(), 1e-3));
  }
  const double angle = std::atan(max_slope) + (s.flight.camera_pitch_deg + 3 * s.flight.jitter_deg) * M_PI / 180;
  return (s.flight.altitude_m + s.flight.altitude_amplitude_m + depth_m) * std::tan(std::min(angle, 1.4));
}

GroundTexture MakeWorld(const SimScenario& s, const Eigen::Vector2d& half_extent_m) {
  GroundTexture texture;
  texture.gsd_m = s.world.gsd_m;
  texture.heading_deg = s.world.heading_deg;
  if (!s.world.texture.empty()) {
    texture.image = cv::imread(s.world.texture, cv::IMREAD_COLOR);
    if (texture.image.empty()) throw InputError(s.world.texture, "cannot read the world texture image");
    return texture;
  }
  ProceduralGroundOptions o;
  o.gsd_m = s.world.gsd_m;
  o.seed = static_cast<uint64_t>(s.world.seed);
  o.width_px = static_cast<int>(std::ceil(2 * half_extent_m.x() / o.gsd_m));
  o.height_px = static_cast<int>(std::ceil(2 * half_extent_m.y() / o.gsd_m));
  std::string why;
  if (!o.Check(&why)) throw InputError("world", "the procedural texture would be too large: " + why);
  LOG(INFO) << "simulate: making a " << o.width_px << "x" << o.height_px << " px procedural world";
  texture.image = MakeProceduralGround(o);
  return texture;
}

// The drone must stay above the ground everywhere it flies (5 m at least; over relief its
// altitude is above the origin's ground, so a hill can be in the way).
void CheckClearance(const SimulatedFlight& flight, const HeightField& relief) {
  if (relief.empty()) return;
  double lowest = 1e18;
  TimestampNs at = flight.start_ns();
  const int steps = 2000;
  for (int i = 0; i <= steps; ++i) {
    const TimestampNs t = flight.start_ns() + (flight.end_ns() - flight.start_ns()) * i / steps;
    const Eigen::Vector3d p = flight.PoseAt(t).translation;
    const double clearance = p.z() - relief.HeightAt(p.x(), p.y());
    if (clearance < lowest) lowest = clearance, at = t;
  }
  if (lowest < 5.0) {
    throw InputError("flight.altitude_m", "the drone would fly " + std::to_string(lowest) +
                                              " m above the relief at t = " + FormatSeconds(at) +
                                              " s; raise the altitude or lower world.relief_amplitude_m");
  }
}

Eigen::Vector2d BoundsLo(const SimulatedFlight& flight) {
  Eigen::Vector2d lo, hi;
  flight.Bounds(&lo, &hi);
  return lo;
}
Eigen::Vector2d BoundsHi(const SimulatedFlight& flight) {
  Eigen::Vector2d lo, hi;
  flight.Bounds(&lo, &hi);
  return hi;
}

// The world's half extent: everything the flight can see, plus the margin.
Eigen::Vector2d HalfExtent(const SimScenario& s, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi, double footprint) {
  Eigen::Vector2d half = lo.cwiseAbs().cwiseMax(hi.cwiseAbs()).array() + footprint + s.world.margin_m;
  if (s.world.heading_deg != 0) half.setConstant(half.norm());  // a rotated texture must still cover it
  return half;
}

double SeenRadius(const Camera& camera, const SimScenario& s, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi) {
  const Eigen::Vector2d flat_seen = Eigen::Vector2d::Constant(FootprintRadius(camera, s, 0));
  return FootprintRadius(camera, s, ReliefDepthBelowOrigin(s.world, lo - flat_seen, hi + flat_seen));
}

// The relief covers everything the flight can see (the procedural texture's extent), and is
// checked against the flight before the texture is made.
HeightField MakeCheckedRelief(SimScenario* s, const SimulatedFlight& flight, const Eigen::Vector2d& half) {
  const Eigen::Vector2d relief_half = half.array() + 2 * s->world.relief_spacing_m;
  HeightField relief = MakeSimRelief(&s->world, -relief_half, relief_half);
  CheckClearance(flight, relief);
  return relief;
}

}  // namespace

SimulatedWorld::SimulatedWorld(SimScenario scenario)
    : scenario_(std::move(scenario)),
      camera_(LoadCameraYaml(ResolveCameraProfile(scenario_.camera.profile))),
      flight_(scenario_),
      frames_(flight_.Frames()),
      lo_(BoundsLo(flight_)),
      hi_(BoundsHi(flight_)),
      footprint_m_(SeenRadius(camera_, scenario_, lo_, hi_)),
      relief_(MakeCheckedRelief(&scenario_, flight_, HalfExtent(scenario_, lo_, hi_, footprint_m_))),
      texture_(MakeWorld(scenario_, HalfExtent(scenario_, lo_, hi_, footprint_m_))),
      renderer_(texture_, camera_, relief_),
      imager_(flight_, renderer_, scenario_),
      enu_(Geodetic{scenario_.world.origin_lat_deg, scenario_.world.origin_lon_deg, scenario_.world.origin_alt_m}),
      gps_(SimulateGps(flight_, scenario_, enu_)) {}

Frame SimulatedWorld::FrameAt(size_t i) const {
  Frame f;
  f.index = frames_[i].index;
  f.t_v_ns = frames_[i].t_v_ns;
  f.image = Image(i);
  f.name = "frame " + std::to_string(f.index);
  return f;
}

SimScenario LoadScenario(const std::string& scenario_file, const std::vector<std::string>& sets) {
  YAML::Node root(YAML::NodeType::Map);
  std::string name = scenario_file.empty() ? "(defaults)" : scenario_file;
  if (!scenario_file.empty()) {
    root = ConfigNode::LoadFile(scenario_file).yaml();  // syntax errors name the file
  }
  for (const std::string& set : sets) {
    const size_t eq = set.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw InputError("--set " + set, "expected key=value, e.g. flight.altitude_m=120");
    }
    std::vector<std::string> path;
    std::stringstream keys(set.substr(0, eq));
    for (std::string k; std::getline(keys, k, '.');) path.push_back(k);
    YAML::Node value;
    try {
      value = YAML::Load(set.substr(eq + 1));
    } catch (const YAML::Exception& e) {
      throw InputError("--set " + set, "the value is not valid YAML: " + e.msg);
    }
    std::vector<YAML::Node> chain{root};
    for (size_t i = 0; i + 1 < path.size(); ++i) {
      YAML::Node child = chain.back()[path[i]];
      if (!child.IsMap()) child = YAML::Node(YAML::NodeType::Map);
      chain.back()[path[i]] = child;
      chain.push_back(child);
    }
    chain.back()[path.back()] = value;
    name += " + --set";
  }
  YAML::Emitter out;
  out << root;
  SimScenario s;
  LoadSimScenario(ConfigNode::LoadString(out.c_str(), name), &s);
  return s;
}

}  // namespace orthofuse
