#include "app/report/report_page.h"

#include <cmath>
#include <cstdio>

namespace orthofuse {
namespace {

using nlohmann::json;

constexpr const char* kStyle = R"(
body { font: 14px/1.45 system-ui, sans-serif; margin: 0 auto; max-width: 1100px; padding: 1em 2em; color: #222; }
h1 { font-size: 1.6em; } h2 { border-bottom: 2px solid #ddd; padding-top: .6em; }
nav a { margin-right: 1em; }
table { border-collapse: collapse; margin: .5em 0 1em; }
td, th { border: 1px solid #ddd; padding: 2px 8px; text-align: left; vertical-align: top; }
th { background: #f4f4f4; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
figure { margin: .5em 0 1.5em; } figcaption { color: #555; font-size: .92em; }
.note { color: #777; font-style: italic; } .warn { color: #a40; }
img { border: 1px solid #ccc; background: repeating-conic-gradient(#eee 0 25%, #fff 0 50%) 0 0 / 16px 16px; }
.chart { position: relative; width: 100%; }
)";

// Creates every chart, then checks that each canvas has a painted pixel.
constexpr const char* kScript = R"(
(function () {
  var errors = 0;
  window.addEventListener('error', function () { errors++; document.body.dataset.errors = errors; });
  var specs = JSON.parse(document.getElementById('chart-specs').textContent);
  var drawn = 0;
  specs.forEach(function (s) {
    var canvas = document.getElementById(s.id);
    try {
      new Chart(canvas, s.config);
      var ctx = canvas.getContext('2d');
      var px = ctx.getImageData(0, 0, canvas.width, canvas.height).data;
      var painted = false;
      for (var i = 3; i < px.length; i += 4) { if (px[i] !== 0) { painted = true; break; } }
      canvas.dataset.drawn = painted ? 'yes' : 'no';
      if (painted) drawn++;
    } catch (e) {
      errors++;
      canvas.dataset.drawn = 'error: ' + e;
      console.error('chart ' + s.id + ': ' + e);
    }
  });
  document.body.dataset.chartsTotal = specs.length;
  document.body.dataset.chartsDrawn = drawn;
  document.body.dataset.errors = errors;
})();
)";

}  // namespace

std::string HtmlEscape(const std::string& text) {
  std::string out;
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string FormatValue(double value, int decimals, const std::string& unit) {
  if (!std::isfinite(value)) return "–";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, value);
  return unit.empty() ? std::string(buf) : std::string(buf) + " " + unit;
}

void ReportPage::BeginSection(const std::string& id, const std::string& title) {
  sections_.push_back(id);
  body_ += "<section id=\"" + HtmlEscape(id) + "\" data-section=\"" + HtmlEscape(id) + "\">\n<h2>" +
           HtmlEscape(title) + "</h2>\n";
}

void ReportPage::EndSection() { body_ += "</section>\n"; }

void ReportPage::Html(const std::string& html) { body_ += "<p>" + html + "</p>\n"; }

void ReportPage::Note(const std::string& text) { body_ += "<p class=\"note\">" + HtmlEscape(text) + "</p>\n"; }

void ReportPage::KeyValues(const std::vector<std::pair<std::string, std::string>>& rows) {
  body_ += "<table>\n";
  for (const auto& [k, v] : rows) body_ += "<tr><th>" + HtmlEscape(k) + "</th><td>" + v + "</td></tr>\n";
  body_ += "</table>\n";
}

void ReportPage::Table(const std::vector<std::string>& headers, const std::vector<std::vector<std::string>>& rows) {
  body_ += "<table>\n<tr>";
  for (const std::string& h : headers) body_ += "<th>" + HtmlEscape(h) + "</th>";
  body_ += "</tr>\n";
  for (const auto& row : rows) {
    body_ += "<tr>";
    for (const std::string& cell : row) body_ += "<td>" + cell + "</td>";
    body_ += "</tr>\n";
  }
  body_ += "</table>\n";
}

void ReportPage::Image(const std::string& src, const std::string& caption, int max_width_px) {
  body_ += "<figure><img src=\"" + HtmlEscape(src) + "\" alt=\"" + HtmlEscape(caption) + "\" style=\"max-width:" +
           std::to_string(max_width_px) + "px; width:100%\"><figcaption>" + HtmlEscape(caption) +
           "</figcaption></figure>\n";
}

void ReportPage::Chart(const std::string& id, const json& config, const std::string& caption, int height_px) {
  charts_.push_back({{"id", id}, {"config", config}});
  body_ += "<figure><div class=\"chart\" style=\"height:" + std::to_string(height_px) + "px\"><canvas id=\"" +
           HtmlEscape(id) + "\"></canvas></div><figcaption>" + HtmlEscape(caption) + "</figcaption></figure>\n";
}

std::string ReportPage::Render(const std::string& title) const {
  std::string nav;
  for (const std::string& s : sections_) nav += "<a href=\"#" + s + "\">" + s + "</a>";
  std::string specs = charts_.dump();
  // Inside <script>, "</" would end the element: JSON allows "<\/".
  for (size_t p = specs.find("</"); p != std::string::npos; p = specs.find("</", p + 3)) specs.replace(p, 2, "<\\/");
  return "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>" + HtmlEscape(title) +
         "</title>\n<style>" + kStyle + "</style>\n<script src=\"assets/chart.js/chart.min.js\"></script>\n</head>\n<body>\n<h1>" +
         HtmlEscape(title) + "</h1>\n<nav>" + nav + "<a href=\"index.html\">map viewer</a></nav>\n" + body_ +
         "<script type=\"application/json\" id=\"chart-specs\">" + specs + "</script>\n<script>" + kScript +
         "</script>\n</body>\n</html>\n";
}

json ChartConfig(const std::string& type, const std::string& x_title, const std::string& y_title, const json& datasets) {
  json x = {{"title", {{"display", true}, {"text", x_title}}}};
  if (type != "bar") x["type"] = "linear";
  json y = {{"title", {{"display", true}, {"text", y_title}}}};
  return {{"type", type},
          {"data", {{"datasets", datasets}}},
          {"options",
           {{"animation", false},
            {"responsive", true},
            {"maintainAspectRatio", false},
            {"plugins", {{"legend", {{"display", true}}}}},
            {"scales", {{"x", x}, {"y", y}}}}}};
}

json XyDataset(const std::string& label, const std::vector<std::pair<double, double>>& xy, const std::string& colour) {
  json data = json::array();
  for (const auto& [x, y] : xy) {
    if (std::isfinite(x) && std::isfinite(y)) data.push_back({{"x", x}, {"y", y}});
  }
  return {{"label", label}, {"data", data}, {"borderColor", colour}, {"backgroundColor", colour},
          {"pointRadius", xy.size() > 300 ? 1 : 2}, {"borderWidth", 1.5}};
}

}  // namespace orthofuse
