#include "app/gps_synth_command.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "core/sources/npu_dataset.h"
#include "core/base/random.h"
#include "app/eval/trajectory_eval.h"
#include "core/geometry/geodesy.h"
#include "gps_sync/gps_writers.h"

namespace orthofuse {

int RunGpsSynth(const GpsSynthArgs& args) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(fs::path(args.input) / "config.cfg", ec)) {
    throw InputError(args.input, "gps-from-poses needs an NPU dataset (config.cfg + trajectory.txt)");
  }
  if (!(args.rate_hz > 0 && args.rate_hz <= 100)) throw InputError("--rate", "must be in (0, 100] Hz");
  if (!(args.hacc_m >= 0 && args.vacc_m >= 0)) throw InputError("--hacc/--vacc", "must be >= 0 m");
  InputReport report;
  report.file = (fs::path(args.input) / "config.cfg").string();
  const NpuConfig cfg = ReadNpuConfig(report.file, &report);
  const std::vector<TimedPose> poses = ReadNpuTrajectory(cfg.trajectory_file, &report);
  if (poses.size() < 2) throw InputError(cfg.trajectory_file, "needs at least two poses");
  const LocalEnu enu(Geodetic{cfg.origin_lat_deg, cfg.origin_lon_deg, cfg.origin_alt_m});
  Rng rng(args.seed, 0x6a5);
  std::vector<GpsFix> fixes;
  const TimestampNs step = SecondsToNs(1.0 / args.rate_hz);
  for (TimestampNs t = poses.front().t_ns; t <= poses.back().t_ns; t += step) {
    Rigid3d pose;
    if (!InterpolateTruth(poses, t, /*max_gap_s=*/10.0, &pose)) continue;
    // One draw at a time (a constructor's argument order is unspecified): up, north, east,
    // the order GCC used before, so logs synthesised so far stay the same.
    const double up = rng.Gaussian(args.vacc_m);
    const double north = rng.Gaussian(args.hacc_m);
    const double east = rng.Gaussian(args.hacc_m);
    const Eigen::Vector3d p = pose.translation + Eigen::Vector3d(east, north, up);
    const Geodetic g = enu.Reverse(p);
    GpsFix fix;
    fix.t_g_ns = t + SecondsToNs(args.t_vg_s);
    fix.lat_deg = g.lat_deg;
    fix.lon_deg = g.lon_deg;
    fix.alt_m = g.alt_m;
    fix.alt_ref = AltitudeReference::kEllipsoid;
    fix.hacc_m = args.hacc_m;
    fix.vacc_m = args.vacc_m;
    fixes.push_back(fix);
  }
  WriteGpsCsv(args.out_csv, fixes);
  std::printf("gps-from-poses: %zu fixes at %.1f Hz, t_vg %.3f s, noise %.1f m h / %.1f m v -> %s\n", fixes.size(),
              args.rate_hz, args.t_vg_s, args.hacc_m, args.vacc_m, args.out_csv.c_str());
  return 0;
}

}  // namespace orthofuse
