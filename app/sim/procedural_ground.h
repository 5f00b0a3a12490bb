#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <string>

namespace orthofuse {

// A synthetic ground texture for the simulator: fields with furrows, dirt roads, buildings with
// roofs and shadows, trees, on top of multi-octave value noise so that every scale, from a
// whole field down to a few pixels, has unique structure that a feature tracker can lock on.
// Deterministic: the same options give the same image (bit for bit with the same OpenCV build).
//
//   ProceduralGroundOptions o;  // 4000 x 3000 px
//   cv::Mat ground = MakeProceduralGround(o);  // CV_8UC3, BGR
struct ProceduralGroundOptions {
  int width_px = 4000;      // texture width, pixels (64..20000)
  int height_px = 3000;     // texture height, pixels (64..20000)
  double gsd_m = 0.1;       // metres per texture pixel (> 0); sets the size of objects
  uint64_t seed = 1;        // random seed; any value
  // Densities, so that a larger world has more objects, not larger ones.
  double fields_per_km2 = 300;     // field (Voronoi cell) seeds per km², [1, 10000]
  double roads_per_km2 = 40;       // roads (200-segment random walks) per km², [0, 1000]
  double buildings_per_km2 = 400;  // buildings per km², [0, 20000]
  double trees_per_km2 = 4000;     // trees per km², [0, 200000]

  bool Check(std::string* reason) const;
};

// Renders the texture. CV_8UC3 (BGR), width_px x height_px.
cv::Mat MakeProceduralGround(const ProceduralGroundOptions& options);

}  // namespace orthofuse
