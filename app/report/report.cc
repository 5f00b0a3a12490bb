#include "app/report/report.h"

#include <glog/logging.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "app/report/report_page.h"
#include "app/report/report_sections.h"
#include "app/report/session_data.h"
#include "app/report/session_figures.h"
#include "app/report/viewer.h"
#include "blender/session_products.h"
#include "core/base/input_error.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Writes `text` to `path` atomically.
void WriteText(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    if (!out) throw InputError(path, "write failed");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw InputError(path, "cannot move into place: " + ec.message());
}

void CopyFile(const fs::path& from, const fs::path& to) {
  std::error_code ec;
  if (!fs::is_regular_file(from, ec)) {
    throw InputError(from.string(), "not installed (Debian: apt-get install libjs-chart.js libjs-leaflet)");
  }
  fs::create_directories(to.parent_path(), ec);
  fs::copy_file(from, to, fs::copy_options::overwrite_existing, ec);
  if (ec) throw InputError(to.string(), "cannot copy " + from.string() + ": " + ec.message());
}

// Chart.js and Leaflet (js, css, images) into SESSION/assets/.
void CopyAssets(const std::string& js_dir, const std::string& session_dir) {
  const fs::path assets = fs::path(session_dir) / "assets";
  CopyFile(fs::path(js_dir) / "chart.js/chart.min.js", assets / "chart.js/chart.min.js");
  for (const char* f : {"leaflet.js", "leaflet.css", "images/layers.png", "images/layers-2x.png", "images/marker-icon.png",
                        "images/marker-icon-2x.png", "images/marker-shadow.png"}) {
    CopyFile(fs::path(js_dir) / "leaflet" / f, assets / "leaflet" / f);
  }
}

// Holes of the (sparse) DSM filled in the hillshade picture, cells.
constexpr int kHillshadeFillCells = 4;

ReportFigures ComputeFigures(SessionData* s, const ReportOptions& options) {
  ReportFigures f;
  f.keyframe_rate_bin_s = options.keyframe_rate_bin_s;
  const std::string pictures = s->dir + "/report";
  std::error_code ec;
  fs::create_directories(pictures, ec);
  if (ec) throw InputError(pictures, "cannot create: " + ec.message());
  if (s->has_vrt) {
    f.overview = WriteOverviewPng(s->dir + "/mosaic.vrt", pictures + "/overview.png", options.overview_px);
    f.has_overview = true;
  }
  f.coverage = ComputeCoverage(s->footprints, options.coverage_cell_m, JsonAt<int>(s->stats, "epsg", 0));
  if (!f.coverage.counts.empty()) {
    f.has_coverage_png = cv::imwrite(pictures + "/coverage.png", CoverageImage(f.coverage, 10));
  }
  if (s->has_dsm) {
    WriteHillshadePng(s->dir + "/dsm.tif", pictures + "/hillshade.png", 2.0, kHillshadeFillCells, 800);
    f.has_hillshade = true;
  }
  f.residuals_computed = FillResiduals(s->keyframes, JsonAt<double>(s->sync, "t_vg_s", NAN), 5.0, &s->fixes);
  return f;
}

}  // namespace

bool ReportOptions::Check(std::string* reason) const {
  auto fail = [reason](const char* why) {
    if (reason) *reason = why;
    return false;
  };
  if (overview_px < 64 || overview_px > 8192) return fail("overview_px must be in [64, 8192]");
  if (!(coverage_cell_m >= 0)) return fail("coverage_cell_m must be >= 0");
  if (!(keyframe_rate_bin_s > 0)) return fail("keyframe_rate_bin_s must be > 0");
  if (javascript_dir.empty()) return fail("javascript_dir must not be empty");
  return true;
}

std::string ReportSummary::BriefReport() const {
  std::string s = "report: " + report_path + ", " + std::to_string(sections.size()) + " sections, " +
                  std::to_string(charts) + " charts; viewer: " + viewer_path;
  if (!missing.empty()) {
    s += "; missing:";
    for (const std::string& m : missing) s += " " + m;
  }
  return s;
}

ReportSummary WriteReport(const std::string& session_dir, const ReportOptions& options) {
  std::string reason;
  if (!options.Check(&reason)) throw InputError(session_dir, "report options: " + reason);
  SessionData s = ReadSessionData(session_dir);
  CopyAssets(options.javascript_dir, session_dir);
  const ReportFigures f = ComputeFigures(&s, options);
  ReportPage page;
  json stats = s.stats.is_object() ? s.stats : json::object();
  json georef = json::object(), slam = json::object(), mosaic = json::object();
  AddSummarySection(s, f, &page);
  AddGeoreferenceSection(s, f, &page, &georef);
  AddSlamSection(s, f, &page, &slam);
  AddMosaicSection(s, f, &page, &mosaic);
  AddProductsSection(s, f, &page);
  AddEvalSection(s, &page);
  // The report's own sections go under "report" (stats.json's top-level keys are the
  // pipeline's, app/pipeline/session_record.h, and the products', "products": kept as they are).
  stats["report"] = {{"georeference", georef}, {"slam", slam}, {"mosaic", mosaic}, {"area_m2", f.coverage.area_m2}};
  if (s.eval.is_object()) stats["eval"] = s.eval;
  const std::string name = fs::path(session_dir).filename().string();
  ReportSummary summary;
  summary.report_path = session_dir + "/report.html";
  summary.stats_path = session_dir + "/stats.json";
  summary.viewer_path = WriteViewer(s, f.overview, f.has_overview);
  WriteText(summary.report_path, page.Render("orthofuse session report — " + (name.empty() ? session_dir : name)));
  WriteText(summary.stats_path, stats.dump(2) + "\n");
  summary.sections = page.sections();
  summary.charts = page.charts();
  summary.missing = s.missing;
  LOG(INFO) << summary.BriefReport();
  return summary;
}

}  // namespace orthofuse
