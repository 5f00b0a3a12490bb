#pragma once

// The HTML of report.html (internal to app/report): a page of sections holding key/value
// tables, tables, pictures and Chart.js charts given as JSON configurations. Render() writes
// one self-contained page that loads assets/chart.js/chart.min.js (copied beside it) and, once
// every chart is drawn, sets data-charts-total / data-charts-drawn (charts whose canvas has a
// painted pixel) and data-errors (script errors caught) on <body>, for headless checks.
// Thread-safety: none.

#include <nlohmann/json.hpp>

#include <string>
#include <utility>
#include <vector>

namespace orthofuse {

// `text` with & < > " escaped for HTML.
std::string HtmlEscape(const std::string& text);
// A number with `decimals` decimals and a unit ("1.25 m"), or "–" when not finite.
std::string FormatValue(double value, int decimals, const std::string& unit = "");

class ReportPage {
 public:
  void BeginSection(const std::string& id, const std::string& title);
  void EndSection();
  // A paragraph of HTML (already escaped).
  void Html(const std::string& html);
  // A note in grey: why a figure is missing (escaped here).
  void Note(const std::string& text);
  // Two-column table of (label, value HTML).
  void KeyValues(const std::vector<std::pair<std::string, std::string>>& rows);
  // A table: headers (text) and rows of cells (HTML).
  void Table(const std::vector<std::string>& headers, const std::vector<std::vector<std::string>>& rows);
  // A picture (path relative to the page) with a caption.
  void Image(const std::string& src, const std::string& caption, int max_width_px);
  // A chart: a Chart.js configuration {type, data, options}; `id` must be unique.
  void Chart(const std::string& id, const nlohmann::json& config, const std::string& caption, int height_px = 320);

  // The whole page.
  std::string Render(const std::string& title) const;
  int charts() const { return static_cast<int>(charts_.size()); }
  const std::vector<std::string>& sections() const { return sections_; }

 private:
  std::string body_;
  std::vector<std::string> sections_;
  nlohmann::json charts_ = nlohmann::json::array();
};

// A Chart.js configuration of `type` ("line", "scatter", "bar") with linear (or category, for
// "bar") axes titled with their units, legend shown, animation off.
nlohmann::json ChartConfig(const std::string& type, const std::string& x_title, const std::string& y_title,
                           const nlohmann::json& datasets);
// A dataset of (x, y) points with a label and a colour ("#1f77b4").
nlohmann::json XyDataset(const std::string& label, const std::vector<std::pair<double, double>>& xy,
                         const std::string& colour);

}  // namespace orthofuse
