#include "app/sim/sim_scenario.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>

#include "core/base/input_error.h"

namespace orthofuse {
namespace {

// Each section lists its fields once; loading and writing both walk that list.
template <typename V>
void VisitFields(SimWorldOptions& o, V&& v) {
  v("origin_lat_deg", o.origin_lat_deg);
  v("origin_lon_deg", o.origin_lon_deg);
  v("origin_alt_m", o.origin_alt_m);
  v("heading_deg", o.heading_deg);
  v("texture", o.texture);
  v("gsd_m", o.gsd_m);
  v("margin_m", o.margin_m);
  v("seed", o.seed);
  v("relief", o.relief);
  v("relief_amplitude_m", o.relief_amplitude_m);
  v("relief_wavelength_m", o.relief_wavelength_m);
  v("relief_spacing_m", o.relief_spacing_m);
  v("dem", o.dem);
}

template <typename V>
void VisitFields(SimFlightOptions& o, V&& v) {
  v("pattern", o.pattern);
  v("altitude_m", o.altitude_m);
  v("speed_mps", o.speed_mps);
  v("duration_s", o.duration_s);
  v("fps", o.fps);
  v("lane_length_m", o.lane_length_m);
  v("lane_spacing_m", o.lane_spacing_m);
  v("track_heading_deg", o.track_heading_deg);
  v("waypoints", o.waypoints);
  v("turn_radius_m", o.turn_radius_m);
  v("altitude_amplitude_m", o.altitude_amplitude_m);
  v("altitude_period_s", o.altitude_period_s);
  v("jitter_deg", o.jitter_deg);
  v("camera_pitch_deg", o.camera_pitch_deg);
  v("video_start_s", o.video_start_s);
  v("reverse", o.reverse);
}

template <typename V>
void VisitFields(SimCameraOptions& o, V&& v) {
  v("profile", o.profile);
  v("noise_sigma", o.noise_sigma);
  v("vignetting", o.vignetting);
  v("exposure_variation", o.exposure_variation);
  v("exposure_time_s", o.exposure_time_s);
  v("blur_samples", o.blur_samples);
  v("format", o.format);
  v("jpeg_quality", o.jpeg_quality);
}

template <typename V>
void VisitFields(SimGpsOptions& o, V&& v) {
  v("t_vg_s", o.t_vg_s);
  v("rate_hz", o.rate_hz);
  v("hacc_m", o.hacc_m);
  v("vacc_m", o.vacc_m);
  v("bias_walk_m", o.bias_walk_m);
  v("lead_s", o.lead_s);
  v("trail_s", o.trail_s);
  v("dropouts", o.dropouts);
  v("outlier_rate", o.outlier_rate);
  v("outlier_m", o.outlier_m);
  v("formats", o.formats);
}

template <typename Options>
void LoadSection(const ConfigNode& root, const std::string& name, Options* options) {
  const ConfigNode section = root.Section(name);
  VisitFields(*options, [&](const char* key, auto& field) { section.Get(key, &field); });
  section.Validate(*options);
}

template <typename Options>
void EmitSection(YAML::Emitter* out, const std::string& name, Options options) {
  *out << YAML::Key << name << YAML::Value << YAML::BeginMap;
  VisitFields(options, [&](const char* key, const auto& field) {
    *out << YAML::Key << key << YAML::Value;
    using T = std::decay_t<decltype(field)>;
    if constexpr (std::is_same_v<T, std::vector<double>> ||
                  std::is_same_v<T, std::vector<std::string>>) {
      *out << YAML::Flow << field;
    } else if constexpr (std::is_same_v<T, double>) {
      *out << YAML::Precision(15) << field;
    } else {
      *out << field;
    }
  });
  *out << YAML::EndMap;
}

bool In(double v, double lo, double hi) { return v >= lo && v <= hi; }

// Sets *reason to "<field>: <what>" and returns false, for one-line checks.
bool Bad(std::string* reason, const std::string& field, const std::string& what) {
  *reason = field + ": " + what;
  return false;
}

}  // namespace

bool SimWorldOptions::Check(std::string* r) const {
  if (!In(origin_lat_deg, -89, 89)) return Bad(r, "origin_lat_deg", "must be in [-89, 89]");
  if (!In(origin_lon_deg, -180, 180)) return Bad(r, "origin_lon_deg", "must be in [-180, 180]");
  if (!In(origin_alt_m, -500, 9000)) return Bad(r, "origin_alt_m", "must be in [-500, 9000] m");
  if (!(gsd_m > 0 && gsd_m <= 10)) return Bad(r, "gsd_m", "must be in (0, 10] m");
  if (!In(margin_m, 0, 10000)) return Bad(r, "margin_m", "must be in [0, 10000] m");
  if (relief != "none" && relief != "hills" && relief != "dem")
    return Bad(r, "relief", "must be 'none', 'hills' or 'dem', is '" + relief + "'");
  if (!In(relief_amplitude_m, 0, 1000)) return Bad(r, "relief_amplitude_m", "must be in [0, 1000] m");
  if (!In(relief_wavelength_m, 20, 100000))
    return Bad(r, "relief_wavelength_m", "must be in [20, 100000] m");
  if (!In(relief_spacing_m, 0.25, 100)) return Bad(r, "relief_spacing_m", "must be in [0.25, 100] m");
  if (relief == "hills" && relief_spacing_m > relief_wavelength_m / 8)
    return Bad(r, "relief_spacing_m", "must be at most relief_wavelength_m / 8 for hills");
  if (relief == "dem" && dem.empty()) return Bad(r, "dem", "relief 'dem' needs a DEM file (world.dem)");
  return true;
}

bool SimFlightOptions::Check(std::string* r) const {
  if (pattern != "lawnmower" && pattern != "waypoints")
    return Bad(r, "pattern", "must be 'lawnmower' or 'waypoints', is '" + pattern + "'");
  if (!(altitude_m > 5 && altitude_m <= 2000)) return Bad(r, "altitude_m", "must be in (5, 2000] m");
  if (!(speed_mps > 0 && speed_mps <= 50)) return Bad(r, "speed_mps", "must be in (0, 50] m/s");
  if (!(duration_s > 0 && duration_s <= 7200)) return Bad(r, "duration_s", "must be in (0, 7200] s");
  if (!(fps > 0 && fps <= 120)) return Bad(r, "fps", "must be in (0, 120] Hz");
  if (!(lane_length_m > 0)) return Bad(r, "lane_length_m", "must be > 0 m");
  if (!(lane_spacing_m > 0)) return Bad(r, "lane_spacing_m", "must be > 0 m");
  if (pattern == "waypoints" && (waypoints.size() < 4 || waypoints.size() % 2 != 0))
    return Bad(r, "waypoints", "needs at least two points as a flat list e0, n0, e1, n1, ...");
  if (!(turn_radius_m > 0)) return Bad(r, "turn_radius_m", "must be > 0 m");
  if (!In(altitude_amplitude_m, 0, altitude_m / 2))
    return Bad(r, "altitude_amplitude_m", "must be in [0, altitude_m / 2]");
  if (!(altitude_period_s > 0)) return Bad(r, "altitude_period_s", "must be > 0 s");
  if (!In(jitter_deg, 0, 20)) return Bad(r, "jitter_deg", "must be in [0, 20] degrees");
  if (!In(camera_pitch_deg, 0, 60)) return Bad(r, "camera_pitch_deg", "must be in [0, 60] degrees");
  if (!std::isfinite(video_start_s)) return Bad(r, "video_start_s", "must be a finite time");
  return true;
}

bool SimCameraOptions::Check(std::string* r) const {
  if (profile.empty()) return Bad(r, "profile", "must name a camera profile or YAML file");
  if (!In(noise_sigma, 0, 50)) return Bad(r, "noise_sigma", "must be in [0, 50]");
  if (!In(vignetting, 0, 0.9)) return Bad(r, "vignetting", "must be in [0, 0.9]");
  if (!In(exposure_variation, 0, 0.5)) return Bad(r, "exposure_variation", "must be in [0, 0.5]");
  if (!In(exposure_time_s, 0, 0.5)) return Bad(r, "exposure_time_s", "must be in [0, 0.5] s");
  if (blur_samples < 1 || blur_samples > 32) return Bad(r, "blur_samples", "must be in [1, 32]");
  if (format != "jpg" && format != "png" && format != "mp4")
    return Bad(r, "format", "must be 'jpg', 'png' or 'mp4', is '" + format + "'");
  if (jpeg_quality < 10 || jpeg_quality > 100) return Bad(r, "jpeg_quality", "must be in [10, 100]");
  return true;
}

bool SimGpsOptions::Check(std::string* r) const {
  if (!In(t_vg_s, -60, 60)) return Bad(r, "t_vg_s", "must be in [-60, 60] s");
  if (!(rate_hz > 0 && rate_hz <= 50)) return Bad(r, "rate_hz", "must be in (0, 50] Hz");
  if (!In(hacc_m, 0, 100)) return Bad(r, "hacc_m", "must be in [0, 100] m");
  if (!In(vacc_m, 0, 100)) return Bad(r, "vacc_m", "must be in [0, 100] m");
  if (!In(bias_walk_m, 0, 10)) return Bad(r, "bias_walk_m", "must be in [0, 10] m/sqrt(s)");
  if (!In(lead_s, 0, 3600) || !In(trail_s, 0, 3600))
    return Bad(r, lead_s < 0 || lead_s > 3600 ? "lead_s" : "trail_s", "must be in [0, 3600] s");
  if (dropouts.size() % 2 != 0) return Bad(r, "dropouts", "needs start, end pairs");
  for (size_t i = 0; i + 1 < dropouts.size(); i += 2) {
    if (!(dropouts[i] < dropouts[i + 1])) return Bad(r, "dropouts", "each start must be < its end");
  }
  if (!In(outlier_rate, 0, 0.5)) return Bad(r, "outlier_rate", "must be in [0, 0.5]");
  if (!(outlier_m > 0)) return Bad(r, "outlier_m", "must be > 0 m");
  for (const std::string& f : formats) {
    if (f != "csv" && f != "nmea" && f != "srt")
      return Bad(r, "formats", "each must be csv, nmea or srt; got '" + f + "'");
  }
  if (formats.empty()) return Bad(r, "formats", "must name at least one of csv, nmea, srt");
  return true;
}

void LoadSimScenario(const ConfigNode& root, SimScenario* scenario) {
  root.Get("seed", &scenario->seed);
  LoadSection(root, "world", &scenario->world);
  LoadSection(root, "flight", &scenario->flight);
  LoadSection(root, "camera", &scenario->camera);
  LoadSection(root, "gps", &scenario->gps);
  root.Ignore("truth");  // written by WriteSimScenario; informational when read back
  root.CheckNoUnknownKeys();
}

void WriteSimScenario(const SimScenario& scenario,
                      const std::vector<std::pair<std::string, std::string>>& extra,
                      const std::string& path) {
  YAML::Emitter out;
  out << YAML::Comment("orthofuse simulate: every parameter of this flight (reload with --scenario)");
  out << YAML::BeginMap;
  out << YAML::Key << "seed" << YAML::Value << scenario.seed;
  EmitSection(&out, "world", scenario.world);
  EmitSection(&out, "flight", scenario.flight);
  EmitSection(&out, "camera", scenario.camera);
  EmitSection(&out, "gps", scenario.gps);
  out << YAML::Key << "truth" << YAML::Value << YAML::BeginMap;
  for (const auto& [key, value] : extra) out << YAML::Key << key << YAML::Value << value;
  out << YAML::EndMap << YAML::EndMap;
  std::ofstream file(path);
  file << out.c_str() << "\n";
  if (!file) throw InputError(path, "cannot write the scenario file");
}

}  // namespace orthofuse
