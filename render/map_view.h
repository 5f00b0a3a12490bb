#pragma once

// What part of the map an image shows: north up, a centre in the map CRS (metres), a scale
// (map metres per pixel) and the image size. Screen pixels: x right, y down from the top-left
// corner, pixel (c, r) spanning [c, c+1) × [r, r+1) (so its centre is (c+0.5, r+0.5)).
// The three views the renderer is asked for: Fit (the whole session), Follow (the drone at
// the centre), Box (a given bounding box and resolution).

#include <Eigen/Core>

#include <algorithm>
#include <cmath>

#include "blender/tile_grid.h"

namespace orthofuse {

struct MapView {
  double centre_x_m = 0, centre_y_m = 0;  // map CRS, metres
  double m_per_px = 1;                    // map metres per pixel, > 0
  int width_px = 1, height_px = 1;        // image size, >= 1

  double x_min_m() const { return centre_x_m - 0.5 * width_px * m_per_px; }
  double x_max_m() const { return centre_x_m + 0.5 * width_px * m_per_px; }
  double y_min_m() const { return centre_y_m - 0.5 * height_px * m_per_px; }
  double y_max_m() const { return centre_y_m + 0.5 * height_px * m_per_px; }

  // Screen position (continuous pixels) of a map point, and back.
  Eigen::Vector2d ToScreen(const Eigen::Vector2d& xy_m) const {
    return {(xy_m.x() - x_min_m()) / m_per_px, (y_max_m() - xy_m.y()) / m_per_px};
  }
  Eigen::Vector2d ToMap(const Eigen::Vector2d& px) const {
    return {x_min_m() + px.x() * m_per_px, y_max_m() - px.y() * m_per_px};
  }

  // The whole rectangle, with `margin` (fraction of the image, [0, 0.45]) left around it.
  static MapView Fit(const TileBoundsM& b, int width_px, int height_px, double margin = 0.03) {
    MapView v;
    v.width_px = width_px;
    v.height_px = height_px;
    v.centre_x_m = 0.5 * (b.x_min_m + b.x_max_m);
    v.centre_y_m = 0.5 * (b.y_min_m + b.y_max_m);
    const double usable = 1.0 - 2.0 * margin;
    v.m_per_px = std::max({(b.x_max_m - b.x_min_m) / (usable * width_px),
                           (b.y_max_m - b.y_min_m) / (usable * height_px), 1e-6});
    return v;
  }
  // Exactly the box [x_min, x_max) × [y_min, y_max) when its aspect matches the image's;
  // otherwise the box fits inside, centred.
  static MapView Box(const TileBoundsM& b, int width_px, int height_px) { return Fit(b, width_px, height_px, 0.0); }
  // Centred on (x, y) at a given scale.
  static MapView Follow(const Eigen::Vector2d& xy_m, double m_per_px, int width_px, int height_px) {
    MapView v;
    v.centre_x_m = xy_m.x();
    v.centre_y_m = xy_m.y();
    v.m_per_px = m_per_px;
    v.width_px = width_px;
    v.height_px = height_px;
    return v;
  }
};

}  // namespace orthofuse
