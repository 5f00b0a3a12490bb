#pragma once

// The session report (issue 23): SESSION/report.html, one page that opens offline in a browser
// (Chart.js and Leaflet copied from Debian's libjs-chart.js / libjs-leaflet into
// SESSION/assets/, pictures in SESSION/report/), the map viewer SESSION/index.html (Leaflet:
// the XYZ tiles or the overview, track, keyframe footprints, GPS fixes, scale bar), and the
// report's sections of SESSION/stats.json under `report` (`mosaic`, `georeference`, `slam`,
// `area_m2`) and `eval` (the same figures as the page, machine-readable; the pipeline's keys of
// stats.json are kept as they are). MappingPipeline::Finish calls it at the end of a run.
// Reads only the session folder (app/report/session_data.h). Single-threaded caller; GDAL is
// used through orthofuse_blender.
//
//   ReportSummary r = WriteReport("/tmp/session", ReportOptions{});
//   std::cout << r.BriefReport() << "\n";

#include <string>
#include <vector>

namespace orthofuse {

struct ReportOptions {
  int overview_px = 1600;        // longer side of the mosaic overview PNG, [64, 8192]
  double coverage_cell_m = 0;    // coverage grid cell, metres (0: the extent / 512, >= 0.25 m)
  double keyframe_rate_bin_s = 10;  // bin of the keyframe-rate chart, seconds, > 0
  // Where Chart.js and Leaflet are (Debian: libjs-chart.js, libjs-leaflet).
  std::string javascript_dir = "/usr/share/javascript";
  // Returns false and says why (starting with the field name) when a value is invalid.
  bool Check(std::string* reason) const;
};

// What WriteReport wrote.
struct ReportSummary {
  std::string report_path, viewer_path, stats_path;
  std::vector<std::string> sections;  // the page's section ids, in order
  int charts = 0;                     // Chart.js charts on the page
  std::vector<std::string> missing;   // session files that were absent (figures left out)
  // "report: /tmp/s/report.html, 6 sections, 9 charts; missing: frames.csv".
  std::string BriefReport() const;
};

// Writes report.html, index.html, report/*.png, report/layers.js, assets/ and updates
// stats.json in `session_dir`. Throws InputError naming the file when the folder or one of
// its files cannot be read or written, or when Chart.js / Leaflet are not installed.
ReportSummary WriteReport(const std::string& session_dir, const ReportOptions& options = {});

}  // namespace orthofuse
