#include "app/sim/sim_truth.h"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <vector>

#include "core/base/input_error.h"
#include "core/geometry/lattice.h"

namespace orthofuse {

void WriteTruthPoses(const std::string& path, const std::vector<TruthPose>& frames,
                     const LocalEnu& enu, DurationNs clock_shift_ns) {
  std::ofstream out(path);
  if (!out) throw InputError(path, "cannot open for writing");
  out << "time,x_east,y_north,z_up,qw,qx,qy,qz,lat,lon,alt\n";
  char buf[256];
  for (const TruthPose& f : frames) {
    const Eigen::Vector3d& p = f.world_from_cam.translation;
    const Eigen::Quaterniond& q = f.world_from_cam.rotation;
    const Geodetic g = enu.Reverse(p);
    std::snprintf(buf, sizeof(buf), ",%.6f,%.6f,%.6f,%.9f,%.9f,%.9f,%.9f,%.10f,%.10f,%.6f\n",
                  p.x(), p.y(), p.z(), q.w(), q.x(), q.y(), q.z(), g.lat_deg, g.lon_deg, g.alt_m);
    out << FormatSeconds(f.t_v_ns - clock_shift_ns) << buf;
  }
  if (!out) throw InputError(path, "write failed (disk full?)");
}

cv::Mat MakeTruthOrtho(const GroundTexture& texture, const LocalEnu& enu,
                       const UtmProjection& utm, const Eigen::Vector2d& min_m,
                       const Eigen::Vector2d& max_m, double gsd_m, RasterGrid* grid) {
  // Map-projected bounding box of the ENU rectangle's outline.
  Eigen::Vector2d lo(1e18, 1e18), hi(-1e18, -1e18);
  const double alt = enu.origin().alt_m;
  for (int i = 0; i <= 40; ++i) {
    const double f = i / 40.0;
    for (const Eigen::Vector2d& p :
         {Eigen::Vector2d(min_m.x() + f * (max_m.x() - min_m.x()), min_m.y()),
          Eigen::Vector2d(min_m.x() + f * (max_m.x() - min_m.x()), max_m.y()),
          Eigen::Vector2d(min_m.x(), min_m.y() + f * (max_m.y() - min_m.y())),
          Eigen::Vector2d(max_m.x(), min_m.y() + f * (max_m.y() - min_m.y()))}) {
      const Geodetic g = enu.Reverse(Eigen::Vector3d(p.x(), p.y(), 0));
      Eigen::Vector2d en;
      if (utm.TryForward(LatLon{g.lat_deg, g.lon_deg}, &en)) lo = lo.cwiseMin(en), hi = hi.cwiseMax(en);
    }
  }
  grid->epsg = utm.epsg();
  grid->gsd_m = gsd_m;
  grid->x_min_m = std::floor(lo.x() / gsd_m) * gsd_m;
  grid->y_max_m = std::ceil(hi.y() / gsd_m) * gsd_m;
  grid->width_px = static_cast<int>(std::ceil((hi.x() - grid->x_min_m) / gsd_m));
  grid->height_px = static_cast<int>(std::ceil((grid->y_max_m - lo.y()) / gsd_m));

  // Texture coordinates on a lattice every kStep output pixels.
  constexpr int kStep = 16;
  const int lw = grid->width_px / kStep + 2, lh = grid->height_px / kStep + 2;
  cv::Mat lattice_u(lh, lw, CV_32F), lattice_v(lh, lw, CV_32F);
  const Eigen::Matrix3d pixel_from_enu = texture.EnuFromPixel().inverse();
  for (int j = 0; j < lh; ++j) {
    for (int i = 0; i < lw; ++i) {
      LatLon ll;
      Eigen::Vector3d px(-1e6, -1e6, 1);
      if (utm.TryReverse(Eigen::Vector2d(grid->ColToX(i * kStep), grid->RowToY(j * kStep)), &ll)) {
        const Eigen::Vector3d e = enu.Forward(Geodetic{ll.lat_deg, ll.lon_deg, alt});
        px = pixel_from_enu * Eigen::Vector3d(e.x(), e.y(), 1.0);
      }
      lattice_u.at<float>(j, i) = static_cast<float>(px.x());
      lattice_v.at<float>(j, i) = static_cast<float>(px.y());
    }
  }
  cv::Mat lattice;
  cv::merge(std::vector<cv::Mat>{lattice_u, lattice_v}, lattice);
  std::vector<cv::Mat> maps;
  cv::split(UpsampleLattice(lattice, cv::Size(grid->width_px, grid->height_px), kStep), maps);
  const cv::Mat& map_u = maps[0];
  const cv::Mat& map_v = maps[1];
  cv::Mat bgra;
  cv::cvtColor(texture.image, bgra, cv::COLOR_BGR2BGRA);
  cv::Mat ortho;
  cv::remap(bgra, ortho, map_u, map_v, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  return ortho;
}

}  // namespace orthofuse
