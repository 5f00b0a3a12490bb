#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/base/config.h"

namespace orthofuse {

// Everything `orthofuse simulate` needs to make a flight, one nested Options struct per part,
// read from a YAML scenario (every key optional) and written back complete as
// truth/scenario.yaml. Every Check() reason starts with the field's name.

// The world: a textured flat ground around a WGS84 origin.
struct SimWorldOptions {
  double origin_lat_deg = 46.5191;   // texture centre latitude, degrees [-89, 89]
  double origin_lon_deg = 6.5668;    // texture centre longitude, degrees [-180, 180]
  double origin_alt_m = 400.0;       // ground height above the WGS84 ellipsoid, metres
  double heading_deg = 0.0;          // azimuth of the texture's up direction, degrees
  std::string texture;               // image file ("" = procedural); georeferenced by gsd_m
  double gsd_m = 0.1;                // metres per texture pixel, (0, 10]
  double margin_m = 80.0;            // procedural texture extends this far past the flight
  int64_t seed = 1;                  // procedural texture seed (and of the procedural hills)
  // Relief: "none" (flat at origin_alt_m), "hills" (procedural, from `seed`) or "dem" (the
  // DEM GeoTIFF `dem`, any CRS GDAL reads, heights taken as metres above the ellipsoid; it
  // must cover the whole texture; origin_alt_m then becomes its height at the origin).
  std::string relief = "none";
  double relief_amplitude_m = 15.0;    // hills: heights in ±amplitude before the origin shift [0, 1000]
  double relief_wavelength_m = 250.0;  // hills: distance between hill tops, metres [20, 100000]
  double relief_spacing_m = 1.0;       // height grid node spacing, metres [0.25, 100]
  std::string dem;                     // relief "dem": the DEM raster file
  bool Check(std::string* reason) const;
};

// The flight: a lawnmower pattern with rounded turns, or a list of waypoints.
struct SimFlightOptions {
  std::string pattern = "lawnmower";  // "lawnmower" or "waypoints"
  double altitude_m = 100.0;          // above the ground, metres (5, 2000]
  double speed_mps = 8.0;             // ground speed, m/s (0, 50]
  double duration_s = 60.0;           // flight length, seconds (0, 7200]
  double fps = 30.0;                  // frame rate, Hz (0, 120]
  double lane_length_m = 220.0;       // lawnmower: length of each straight lane, metres
  double lane_spacing_m = 60.0;       // lawnmower: distance between lanes, metres (> 0)
  double track_heading_deg = 0.0;     // lawnmower: azimuth of the first lane, degrees
  std::vector<double> waypoints;      // waypoints: flat list e0,n0,e1,n1,... in ENU metres
  double turn_radius_m = 15.0;        // waypoints: radius of the rounded corners, metres
  double altitude_amplitude_m = 0.0;  // sinusoidal altitude change, metres [0, altitude/2]
  double altitude_period_s = 40.0;    // its period, seconds (> 0)
  double jitter_deg = 1.0;            // smooth attitude jitter, 1-sigma degrees [0, 20]
  double camera_pitch_deg = 0.0;      // camera tilt from nadir, forward positive [0, 60]
  double video_start_s = 1780000000;  // video clock of the first frame (Unix s, UTC)
  // Reversed playback (TUM monoVO protocol): the same flight with its frames in reverse order
  // on a forward-running clock; frame k shows the pose of forward frame N-1-k.
  bool reverse = false;
  bool Check(std::string* reason) const;
};

// The camera and how frames are imaged and stored.
struct SimCameraOptions {
  std::string profile = "sim_960x540";  // camera profile name (config/cameras) or YAML file
  double noise_sigma = 1.5;        // Gaussian sensor noise, digital numbers (8-bit) [0, 50]
  double vignetting = 0.25;        // relative brightness loss at the image corner [0, 0.9]
  double exposure_variation = 0.05;  // 1-sigma slow exposure gain change, relative [0, 0.5]
  double exposure_time_s = 0.0;    // motion blur: shutter open time, seconds (0 = none)
  int blur_samples = 4;            // sub-frames averaged when exposure_time_s > 0 [1, 32]
  std::string format = "jpg";      // "jpg", "png" (frames/ + frames.csv) or "mp4" (video.mp4)
  int jpeg_quality = 92;           // [10, 100]
  bool Check(std::string* reason) const;
};

// The GPS log: on its own clock, t_g = t_v + t_vg, with noise, bias, dropouts and outliers.
struct SimGpsOptions {
  double t_vg_s = 2.5;              // clock offset t_g − t_v, seconds [−60, 60]
  double rate_hz = 5.0;             // fix rate, Hz (0, 50]
  double hacc_m = 2.0;              // white horizontal noise, 1-sigma per axis, metres [0, 100]
  double vacc_m = 4.0;              // white vertical noise, 1-sigma, metres [0, 100]
  double bias_walk_m = 0.05;        // random-walk bias growth, metres per sqrt(second) [0, 10]
  double lead_s = 5.0;              // the log starts this long before the video, seconds
  double trail_s = 5.0;             // and ends this long after it, seconds
  std::vector<double> dropouts;     // flat list start0,end0,... seconds since the log start
  double outlier_rate = 0.0;        // fraction of fixes replaced by outliers [0, 0.5]
  double outlier_m = 100.0;         // outlier jump size, metres
  std::vector<std::string> formats = {"csv", "nmea", "srt"};  // logs to write
  bool Check(std::string* reason) const;
};

struct SimScenario {
  int64_t seed = 1;  // seeds every random process except the texture (world.seed)
  SimWorldOptions world;
  SimFlightOptions flight;
  SimCameraOptions camera;
  SimGpsOptions gps;
};

// Fills `scenario` from a YAML root (sections world, flight, camera, gps and key seed);
// rejects unknown keys and bad values naming file, line and key.
void LoadSimScenario(const ConfigNode& root, SimScenario* scenario);
// Writes every parameter as YAML (loadable by LoadSimScenario), with `extra` key/value lines
// appended under a `truth:` section (e.g. the t_vg on the flight folder's clock).
void WriteSimScenario(const SimScenario& scenario,
                      const std::vector<std::pair<std::string, std::string>>& extra,
                      const std::string& path);

}  // namespace orthofuse
