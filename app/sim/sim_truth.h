#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

#include "app/sim/sim_flight.h"
#include "blender/geotiff_io.h"
#include "core/geometry/geodesy.h"
#include "app/sim/ground_view.h"

namespace orthofuse {

// Writes truth/poses.csv: `time,x_east,y_north,z_up,qw,qx,qy,qz,lat,lon,alt` per frame (time
// in seconds on the video clock; world_from_cam in the world ENU frame; the camera centre in
// WGS84 degrees and ellipsoidal metres). `clock_shift_ns` is subtracted from every time, to
// put the poses on the flight folder's clock (an MP4's PTS starts at 0).
void WriteTruthPoses(const std::string& path, const std::vector<TruthPose>& frames,
                     const LocalEnu& enu, DurationNs clock_shift_ns = 0);

// The true orthophoto of the ENU rectangle [min_m, max_m] (flat ground at the ENU origin's
// height) in the map projection `utm`, at `gsd_m`, on a grid snapped to multiples of gsd_m.
// Exact through the projection: every output pixel's map position goes through WGS84 and
// ENU into the texture (evaluated on a 16-px lattice and interpolated bilinearly — the
// mapping is smooth to far below a millimetre over 16 px). BGRA, alpha 0 outside the texture.
cv::Mat MakeTruthOrtho(const GroundTexture& texture, const LocalEnu& enu,
                       const UtmProjection& utm, const Eigen::Vector2d& min_m,
                       const Eigen::Vector2d& max_m, double gsd_m, RasterGrid* grid);

}  // namespace orthofuse
