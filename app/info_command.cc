// `orthofuse info PATH`: what an input holds, in figures a user can check.
#include <ceres/version.h>
#include <exiv2/exiv2.hpp>
#include <GeographicLib/Config.h>
#include <opencv2/core/version.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "app/commands.h"
#include "app/pipeline/input_summary.h"
#include "blender/gdal_env.h"
#include "core/geometry/camera_io.h"
#include "core/sources/frame_source.h"
#include "core/sources/npu_dataset.h"
#include "gps_sync/gps_log.h"
#include "render/gl_backends.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

void PrintIssues(const InputReport& report, int max_issues) {
  if (report.records_skipped == 0 && report.issues.empty()) return;
  if (report.records_skipped > 0) {
    std::cout << "    skipped:    " << report.records_skipped << " record(s)\n";
  } else {
    std::cout << "    notes:\n";
  }
  const int shown = std::min<int>(max_issues, static_cast<int>(report.issues.size()));
  for (int i = 0; i < shown; ++i) std::cout << "      " << report.issues[i].ToString() << "\n";
  if (static_cast<int>(report.issues.size()) > shown) {
    std::cout << "      ... " << report.issues.size() - shown << " more (--max-issues)\n";
  }
}

void PrintSystem() {
  std::cout << "system\n"
            << "  OpenCV " << CV_VERSION << ", Eigen " << EIGEN_WORLD_VERSION << "."
            << EIGEN_MAJOR_VERSION << "." << EIGEN_MINOR_VERSION << ", Ceres " << CERES_VERSION_STRING
            << ", GeographicLib " << GEOGRAPHICLIB_VERSION_STRING << ", exiv2 " << Exiv2::versionString()
            << "\n  " << GdalSummary() << "\n";
  const GlProbe gl = ProbeOffscreenGl();
  std::cout << "  OSMesa: " << (gl.ok ? gl.version + " (" + gl.renderer + ")" : "FAILED: " + gl.error)
            << "\n  " << GlfwSummary() << "\n";
}

}  // namespace

int RunInfo(const InfoArgs& args, const AppConfig& config) {
  if (args.system) PrintSystem();
  std::error_code ec;
  if (!fs::exists(args.path, ec)) throw InputError(args.path, "no such file or folder");
  const InputSummary summary = SummariseInput(args.path, args.camera.empty() ? config.camera.profile : args.camera, config);
  std::cout << args.path << ": " << summary.kind << "\n";
  if (summary.frames) {
    const FrameSourceInfo& f = *summary.frames;
    const double span = NsToSeconds(f.last_t_v_ns - f.first_t_v_ns);
    char buf[256];
    std::snprintf(buf, sizeof(buf), "%s%lld, %dx%d px", f.frame_count_exact ? "" : "~",
                  static_cast<long long>(f.frame_count), f.width_px, f.height_px);
    std::cout << "  frames:       " << buf << (f.codec.empty() ? "" : ", codec " + f.codec) << "\n";
    std::snprintf(buf, sizeof(buf), "%.3f s (%.3f fps)", span, f.nominal_fps);
    std::cout << "  duration:     " << buf << "\n"
              << "  video clock:  " << FormatSeconds(f.first_t_v_ns) << " .. " << FormatSeconds(f.last_t_v_ns) << " s\n";
    PrintIssues(summary.frame_report, args.max_issues);
  }
  std::cout << "  camera:       " << summary.camera_text << "\n";
  if (!summary.trajectory_text.empty()) std::cout << "  trajectory:   " << summary.trajectory_text << "\n";
  for (const GpsSummary& g : summary.gps) {
    if (!g.error.empty()) {
      std::cout << "  gps log:      " << g.path << "\n    error:      " << g.error << "\n";
      continue;
    }
    std::cout << "  gps log:      " << g.path << " (" << g.log.format << ")\n";
    char buf[256];
    std::snprintf(buf, sizeof(buf), "%zu, median rate %.3f Hz", g.log.fixes.size(), g.log.MedianRateHz());
    std::cout << "    fixes:      " << buf << "\n";
    std::snprintf(buf, sizeof(buf), " (%.3f s)", g.log.DurationSeconds());
    std::cout << "    gps clock:  " << FormatSeconds(g.log.fixes.front().t_g_ns) << " .. "
              << FormatSeconds(g.log.fixes.back().t_g_ns) << " s" << buf << "\n"
              << "    altitude:   " << g.altitude_text << "\n"
              << "    accuracy:   " << g.accuracy_text << "\n"
              << "    bounds:     " << g.bounds_text << "\n";
    PrintIssues(g.log.report, args.max_issues);
  }
  if (summary.gps.empty()) std::cout << "  gps log:      none found\n";
  // A lone GPS log that cannot be read is bad input: say so in the exit status too.
  const bool only_gps = !summary.frames && summary.gps.size() == 1;
  return only_gps && !summary.gps.front().error.empty() ? 2 : 0;
}

}  // namespace orthofuse
