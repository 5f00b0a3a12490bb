#pragma once

#include <string>

#include "core/geometry/camera.h"
#include "core/base/config.h"

namespace orthofuse {

// Camera YAML — the format of config/cameras/*.yaml and of a flight folder's camera.yaml:
//
//   name: DJI FC300S (Phantom 3 Advanced), 4000x3000 stills   # optional
//   notes: nominal values from the data sheet, not calibrated  # optional
//   model: brown_conrady      # pinhole | brown_conrady | fisheye
//   width: 4000               # pixels
//   height: 3000
//   fx: 2340.36               # pixels
//   fy: 2340.36
//   cx: 1999.5                # pixels, OpenCV convention (0 = centre of the first pixel)
//   cy: 1499.5
//   distortion: [0, 0, 0, 0, 0]   # brown_conrady: k1 k2 p1 p2 k3; fisheye: k1 k2 k3 k4
//
// `model` may be omitted: it is then pinhole without `distortion` and brown_conrady with 5
// coefficients (the simulator's camera.yaml); with 4 it is required (fisheye or not?).

// Reads a camera from `node` (a whole file's root or a `camera:` section). Every key is
// required except name, notes, model (see above) and distortion (pinhole). Throws
// InputError naming file, line and key on a missing, mistyped or unknown key, a wrong
// number of coefficients, or a camera that fails Camera::Check (fx <= 0, width <= 0,
// principal point outside the image, distortion not invertible over the image).
Camera ParseCamera(const ConfigNode& node);

// Loads a camera YAML file; throws InputError as ParseCamera, or when the file cannot be
// read or parsed.
Camera LoadCameraYaml(const std::string& path);

// Writes `camera` in the format above, numbers at full double precision so that
// LoadCameraYaml gives back the same camera bit for bit. Throws InputError naming the path
// when it cannot be written.
void WriteCameraYaml(const Camera& camera, const std::string& path);

// The folder of camera profiles: $ORTHOFUSE_CONFIG_DIR/cameras when that variable is set,
// else the source tree's config/cameras (compiled in), else ./config/cameras.
std::string CameraProfileDir();
// Resolves a --camera / camera.profile value: an existing file path, or a profile name
// ("dji_fc300s") in CameraProfileDir(). Throws InputError listing the profiles if neither.
std::string ResolveCameraProfile(const std::string& name_or_path);

}  // namespace orthofuse
