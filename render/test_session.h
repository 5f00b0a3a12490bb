#pragma once

// Test support (header only, for render's tests): a small session folder written with the
// blender's own TileWriter (GeoTIFF tiles + mosaic.vrt) from one synthetic colour image,
// plus keyframes.csv / footprints.geojson / stats.json / sync.json fixtures.

#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "blender/tile_grid.h"
#include "blender/tile_writer.h"
#include "core/geometry/geodesy.h"
#include "tests/testing.h"

namespace orthofuse::testing {

struct TestSession {
  std::string dir;
  int level = 1;
  int epsg = 32632;
  TileId first;            // south-west tile
  int cols = 0, rows = 0;  // tiles written: first.col .. +cols-1, first.row .. +rows-1
  cv::Mat mosaic;          // the whole image as drawn (premultiplied BGRA, row 0 north)
  cv::Mat written;         // what the tiles were cut from (colour under alpha 0 too)
  TileBoundsM bounds;      // its extent, map metres
};

// A colourful BGRA mosaic (seeded): blurred noise in three channels, edges and disks; with
// holes (alpha 0) where `with_holes`. As the blender does, the colour goes on under the
// holes (multiband blending spreads it past the coverage): *drawn gets what the renderer
// must show, premultiplied, the holes (0,0,0,0).
inline cv::Mat ColourMosaic(int width, int height, uint64_t seed, bool with_holes, cv::Mat* drawn) {
  std::vector<cv::Mat> ch;
  for (int c = 0; c < 3; ++c) ch.push_back(SyntheticImage(width, height, seed + 17 * c));
  cv::Mat bgr, bgra;
  cv::merge(ch, bgr);
  cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
  cv::Mat holes(height, width, CV_8U, cv::Scalar(0));
  if (with_holes) {
    cv::circle(holes, {width / 5, height / 3}, height / 6, cv::Scalar(255), cv::FILLED);
    holes(cv::Rect(width - width / 6, 0, width / 6, height / 4)).setTo(255);
  }
  *drawn = bgra.clone();
  drawn->setTo(cv::Scalar::all(0), holes);
  std::vector<cv::Mat> c4;
  cv::split(bgra, c4);
  c4[3].setTo(0, holes);
  cv::merge(c4, bgra);
  return bgra;
}

// Writes cols × rows tiles at `level` (default grid) starting at tile `first` (south-west),
// EPSG 32632, and mosaic.vrt.
inline TestSession MakeTestSession(const std::string& dir, int level, TileId first, int cols, int rows,
                                   uint64_t seed = 5, bool with_holes = true) {
  TestSession s;
  s.dir = dir;
  s.level = level;
  s.first = first;
  s.cols = cols, s.rows = rows;
  const TileGrid grid;
  const int px = grid.tile_px();
  s.written = ColourMosaic(cols * px, rows * px, seed, with_holes, &s.mosaic);
  TileWriter writer(dir, s.epsg, grid);
  for (int c = 0; c < cols; ++c) {
    for (int r = 0; r < rows; ++r) {
      const TileId t{level, first.col + c, first.row + r};
      // Grid rows run north; the image's row 0 is the north edge.
      writer.WriteTile(t, s.written(cv::Rect(c * px, (rows - 1 - r) * px, px, px)).clone());
    }
  }
  writer.UpdateVrt();
  s.bounds = grid.TileBounds(first);
  const TileBoundsM ne = grid.TileBounds({level, first.col + cols - 1, first.row + rows - 1});
  s.bounds.x_max_m = ne.x_max_m, s.bounds.y_max_m = ne.y_max_m;
  return s;
}

// keyframes.csv with the given map points (EPSG 32632) as camera centres, one per second.
inline void WriteKeyframesCsv(const std::string& dir, const std::vector<Eigen::Vector2d>& centres_m) {
  const UtmProjection utm = UtmProjection::FromEpsg(32632);
  std::ofstream out(dir + "/keyframes.csv");
  out << "time,lat,lon,alt,qw,qx,qy,qz\n";
  out.precision(12);
  for (size_t i = 0; i < centres_m.size(); ++i) {
    const LatLon p = utm.Reverse(centres_m[i].x(), centres_m[i].y());
    out << i << "," << p.lat_deg << "," << p.lon_deg << ",480,0,1,0,0\n";
  }
}

// footprints.geojson: one square of half-size `half_m` around each centre, order = index.
inline void WriteFootprintsGeoJson(const std::string& dir, const std::vector<Eigen::Vector2d>& centres_m, double half_m) {
  const UtmProjection utm = UtmProjection::FromEpsg(32632);
  std::ofstream out(dir + "/footprints.geojson");
  out.precision(12);
  out << "{\"type\":\"FeatureCollection\",\"features\":[";
  for (size_t i = 0; i < centres_m.size(); ++i) {
    out << (i ? "," : "") << "{\"type\":\"Feature\",\"properties\":{\"id\":" << 100 + i << ",\"t_v_s\":" << i
        << ",\"order\":" << i << ",\"map_id\":0},\"geometry\":{\"type\":\"Polygon\",\"coordinates\":[[";
    const double dx[] = {-1, 1, 1, -1, -1}, dy[] = {-1, -1, 1, 1, -1};
    for (int k = 0; k < 5; ++k) {
      const LatLon p = utm.Reverse(centres_m[i].x() + dx[k] * half_m, centres_m[i].y() + dy[k] * half_m);
      out << (k ? "," : "") << "[" << p.lon_deg << "," << p.lat_deg << "]";
    }
    out << "]]}}";
  }
  out << "]}\n";
}

// PSNR of two 8-bit images of the same size and type, dB (infinite when identical).
inline double Psnr(const cv::Mat& a, const cv::Mat& b) { return cv::PSNR(a, b); }

}  // namespace orthofuse::testing
