#include "app/pipeline/session_files.h"

#include <cerrno>
#include <cstdio>
#include <fstream>

#include "core/base/input_error.h"
#include "core/base/io_error.h"

namespace orthofuse {

void WriteKeyframesCsv(const std::string& path, const std::vector<std::pair<TimestampNs, Rigid3d>>& keyframes,
                       const LocalEnu& enu) {
  std::ofstream out(path);
  out << "time,lat,lon,alt,qw,qx,qy,qz\n";
  char buf[200];
  for (const auto& [t, pose] : keyframes) {
    const Geodetic g = enu.Reverse(pose.translation);
    const Eigen::Quaterniond& q = pose.rotation;
    std::snprintf(buf, sizeof(buf), ",%.10f,%.10f,%.4f,%.9f,%.9f,%.9f,%.9f\n", g.lat_deg, g.lon_deg, g.alt_m,
                  q.w(), q.x(), q.y(), q.z());
    out << FormatSeconds(t) << buf;
  }
  if (!out) throw IoError(path, "write failed", errno);
}

}  // namespace orthofuse
