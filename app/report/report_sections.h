#pragma once

// The sections of report.html (internal to app/report): each reads the session's data and the
// figures report.cc computed, adds its tables, pictures and charts to the page, and the same
// numbers to `stats` (the section of stats.json it owns). Thread-safety: none.

#include <nlohmann/json.hpp>

#include <string>

#include "app/report/report_page.h"
#include "app/report/session_data.h"
#include "app/report/session_figures.h"
#include "blender/session_products.h"

namespace orthofuse {

// What report.cc computed before the sections are written.
struct ReportFigures {
  CoverageGrid coverage;
  bool has_overview = false, has_coverage_png = false, has_hillshade = false;
  OverviewPng overview;
  double keyframe_rate_bin_s = 10;
  int residuals_computed = 0;  // GPS residuals the report computed itself (track.geojson had none)
};

void AddSummarySection(const SessionData& s, const ReportFigures& f, ReportPage* page);
void AddGeoreferenceSection(const SessionData& s, const ReportFigures& f, ReportPage* page, nlohmann::json* stats);
void AddSlamSection(const SessionData& s, const ReportFigures& f, ReportPage* page, nlohmann::json* stats);
void AddMosaicSection(const SessionData& s, const ReportFigures& f, ReportPage* page, nlohmann::json* stats);
void AddProductsSection(const SessionData& s, const ReportFigures& f, ReportPage* page);
void AddEvalSection(const SessionData& s, ReportPage* page);

}  // namespace orthofuse
