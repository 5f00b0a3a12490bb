// report.html: the summary and georeference sections.
#include <algorithm>
#include <cmath>
#include <map>

#include "app/report/report_sections.h"
#include "core/geometry/geodesy.h"

namespace orthofuse {
namespace {

using nlohmann::json;

std::string Text(const json& j, const std::string& path) {
  const json* node = &j;
  size_t start = 0;
  while (true) {
    const size_t slash = path.find('/', start);
    const std::string key = path.substr(start, slash == std::string::npos ? std::string::npos : slash - start);
    if (!node->is_object() || !node->contains(key)) return "–";
    node = &(*node)[key];
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  if (node->is_string()) return HtmlEscape(node->get<std::string>());
  if (node->is_null()) return "–";
  return HtmlEscape(node->dump());
}

double Num(const json& j, const std::string& path) { return JsonAt<double>(j, path, std::nan("")); }

// Duration of the flight in video time, from frames.csv or keyframes.csv.
double DurationS(const SessionData& s) {
  if (s.frames.size() >= 2) return s.frames.back().t_v_s - s.frames.front().t_v_s;
  if (s.keyframes.size() >= 2) return s.keyframes.back().t_v_s - s.keyframes.front().t_v_s;
  return std::nan("");
}

json BarChart(const std::vector<std::string>& labels, const std::vector<double>& values, const std::string& label,
              const std::string& x_title, const std::string& y_title, const std::string& colour) {
  json config = ChartConfig("bar", x_title, y_title, json::array({{{"label", label}, {"data", values},
                                                                    {"backgroundColor", colour}}}));
  config["data"]["labels"] = labels;
  return config;
}

void AddTiming(const SessionData& s, ReportPage* page) {
  const json& timing = JsonAt<json>(s.stats, "timings_s", json());
  if (!timing.is_object() || timing.empty()) {
    page->Note("No processing times: stats.json has no timings_s.");
    return;
  }
  std::vector<std::string> labels;
  std::vector<double> values;
  for (const auto& [stage, t] : timing.items()) {
    if (!t.is_number()) continue;
    labels.push_back(stage);
    values.push_back(t.get<double>());
  }
  page->Chart("chart-timing", BarChart(labels, values, "wall-clock time", "stage", "time (s)", "#4e79a7"),
              "Processing time per stage (stats.json timings_s; the SLAM and the back end overlap in time, total is the wall time).", 260);
}

}  // namespace

void AddSummarySection(const SessionData& s, const ReportFigures& f, ReportPage* page) {
  page->BeginSection("summary", "Summary");
  const double area = f.coverage.area_m2;
  // The pipeline's own figures (stats.json, format orthofuse-stats-1; app/pipeline/session_record.h).
  const bool georeferenced = JsonAt<bool>(s.stats, "georeferenced", !s.keyframes.empty());
  page->KeyValues({
      {"camera", s.camera_text.empty() ? std::string("– (no camera.yaml)") : HtmlEscape(s.camera_text)},
      {"GPS", Text(s.sync, "fixes_total") + " fixes (sync.json)"},
      {"duration", FormatValue(DurationS(s), 1, "s") + " of video"},
      {"area covered", area > 0 ? FormatValue(area / 1e4, 2, "ha") + " (" + FormatValue(area / 1e6, 3, "km²") + ")" : "–"},
      {"georeference", georeferenced ? std::string("yes")
                                     : "no: " + Text(s.stats, "no_georeference_reason")},
      {"GSD", FormatValue(100 * (s.stats.contains("mosaic") ? Num(s.stats, "mosaic/gsd_m") : (f.has_overview ? f.overview.gsd_m : NAN)), 1, "cm/px") +
                  ", tile level " + (s.stats.contains("mosaic") ? Text(s.stats, "mosaic/level") : s.tiles.empty() ? "–" : std::to_string(s.tiles.rbegin()->first)) +
                  ", EPSG:" + (s.stats.contains("mosaic") ? Text(s.stats, "mosaic/epsg") : f.has_overview && f.overview.epsg ? std::to_string(f.overview.epsg) : "–") +
                  ", " + Text(s.stats, "tiles") + " tiles (" + Text(s.stats, "tile_writes") + " tile writes)"},
      {"frames", Text(s.stats, "frames") + " (frames.csv: " + std::to_string(s.frames.size()) + "), " +
                     FormatValue(Num(s.stats, "frames_per_s"), 1, "frames/s") + " through the SLAM, " + Text(s.stats, "maps") + " map(s)"},
      {"keyframes", (s.stats.contains("keyframes") ? "total " + Text(s.stats, "keyframes") + ", in the mosaic " +
                                                         Text(s.stats, "keyframes_in_mosaic") + ", left out as redundant views " +
                                                         Text(s.stats, "keyframes_redundant") + " "
                                                   : std::string()) +
                        "(keyframes.csv: " + std::to_string(s.keyframes.size()) + " georeferenced, footprints.geojson: " +
                        std::to_string(s.footprints.size()) + " blended)"},
      {"total time", FormatValue(Num(s.stats, "timings_s/total"), 1, "s")},
  });
  AddTiming(s, page);
  const json& warnings = JsonAt<json>(s.stats, "warnings", json::array());
  if (warnings.is_array() && !warnings.empty()) {
    std::string list = "<ul class=warn>";
    for (const json& w : warnings) list += "<li>" + HtmlEscape(w.is_string() ? w.get<std::string>() : w.dump()) + "</li>";
    page->Html("Warnings:" + list + "</ul>");
  } else {
    page->Html("Warnings: none.");
  }
  if (!s.missing.empty()) {
    std::string names;
    for (const std::string& m : s.missing) names += (names.empty() ? "" : ", ") + m;
    page->Note("Not in the session (the figures from them are left out): " + names + ".");
  }
  page->EndSection();
}

namespace {

void AddSimTable(const json& sims, ReportPage* page) {
  std::vector<std::vector<std::string>> rows;
  for (const auto& [map_id, sim] : sims.items()) {
    const json ypr = sim.value("yaw_pitch_roll_deg", json::array());
    const json t = sim.value("translation_m", json::array());
    auto num = [](const json& a, size_t i, int d) {
      return a.is_array() && a.size() > i && a[i].is_number() ? FormatValue(a[i].get<double>(), d) : std::string("–");
    };
    rows.push_back({HtmlEscape(map_id), FormatValue(JsonAt<double>(sim, "scale", NAN), 5),
                    num(ypr, 0, 3) + " / " + num(ypr, 1, 3) + " / " + num(ypr, 2, 3),
                    num(t, 0, 2) + ", " + num(t, 1, 2) + ", " + num(t, 2, 2)});
  }
  if (rows.empty()) {
    page->Note("No Sim3: the session was not georeferenced.");
    return;
  }
  page->Table({"map", "scale", "yaw / pitch / roll (deg)", "translation E, N, U (m)"}, rows);
}

// t_vg and its ±1σ band over the history of estimates.
void AddConvergence(const SessionData& s, ReportPage* page, json* stats) {
  const json& history = JsonAt<json>(s.sync, "history", json::array());
  std::vector<std::pair<double, double>> t, lo, hi;
  int invalid = 0;
  for (size_t i = 0; i < history.size(); ++i) {
    if (!JsonAt<bool>(history[i], "valid", true)) {  // a failed estimate has no t_vg
      ++invalid;
      continue;
    }
    const double x = JsonAt<double>(history[i], "keyframes_used", static_cast<double>(i));
    const double v = JsonAt<double>(history[i], "t_vg_s", NAN), sigma = JsonAt<double>(history[i], "t_vg_sigma_s", NAN);
    t.emplace_back(x, v);
    if (std::isfinite(sigma)) {
      lo.emplace_back(x, v - sigma);
      hi.emplace_back(x, v + sigma);
    }
  }
  (*stats)["estimates"] = history.size();
  (*stats)["estimates_valid"] = history.size() - invalid;
  if (t.empty()) {
    page->Note("No history of estimates in sync.json: no convergence chart.");
    return;
  }
  json sets = json::array({XyDataset("t_vg", t, "#1f77b4"), XyDataset("t_vg − σ", lo, "#aec7e8"),
                           XyDataset("t_vg + σ", hi, "#aec7e8")});
  sets[1]["borderDash"] = {4, 3};
  sets[2]["borderDash"] = {4, 3};
  page->Chart("chart-tvg", ChartConfig("line", "keyframes used by the estimate", "t_vg (s)", sets),
              "Convergence of the clock offset t_vg = t_g − t_v over the flight: each estimate of sync.json's history, "
              "against the keyframes it used, with its 1σ band" +
                  (invalid > 0 ? " (" + std::to_string(invalid) + " estimates without a result left out)." : std::string(".")));
}

// Residuals over time and as a map.
void AddResiduals(const SessionData& s, const ReportFigures& f, ReportPage* page, json* stats) {
  std::vector<std::pair<double, double>> used, rejected;
  const double t_vg = JsonAt<double>(s.sync, "t_vg_s", 0.0);
  const double t0 = VideoT0(s);
  double sum2 = 0, max_r = 0;
  int n = 0;
  for (const FixRow& fix : s.fixes) {
    if (fix.residual_m < 0) continue;
    (fix.used ? used : rejected).emplace_back(fix.t_g_s - t_vg - t0, fix.residual_m);
    if (fix.used) {
      sum2 += fix.residual_m * fix.residual_m;
      max_r = std::max(max_r, fix.residual_m);
      ++n;
    }
  }
  (*stats)["gps_residual_rms_m"] = n > 0 ? json(std::sqrt(sum2 / n)) : json(nullptr);
  (*stats)["gps_residual_max_m"] = n > 0 ? json(max_r) : json(nullptr);
  (*stats)["gps_residuals_from"] = f.residuals_computed > 0 ? "report (keyframes.csv interpolated)" : "track.geojson";
  if (used.empty() && rejected.empty()) {
    page->Note("No GPS residuals: track.geojson has no fixes with residual_m and none could be computed.");
    return;
  }
  page->Html("GPS residuals (horizontal distance from each fix to the georeferenced track" +
             std::string(f.residuals_computed > 0 ? ", computed here by interpolating keyframes.csv at t_g − t_vg" : "") +
             "): RMS " + FormatValue(n > 0 ? std::sqrt(sum2 / n) : NAN, 2, "m") + ", max " + FormatValue(max_r, 2, "m") +
             " over " + std::to_string(n) + " fixes used.");
  json sets = json::array({XyDataset("used", used, "#2ca02c"), XyDataset("rejected", rejected, "#d62728")});
  page->Chart("chart-residual-time", ChartConfig("scatter", "video time since the first frame (s)", "residual (m)", sets),
              "GPS residual of each fix against the georeferenced SLAM track, over time.");
  // As a map: fixes east/north of the first keyframe, coloured by residual; the track as a line.
  if (s.keyframes.empty()) return;
  const KeyframeRow& k0 = s.keyframes.front();
  const LocalEnu enu(Geodetic{k0.lat_deg, k0.lon_deg, k0.alt_m});
  std::vector<std::pair<double, double>> track, fixes_xy;
  json colours = json::array();
  for (const KeyframeRow& k : s.keyframes) {
    const Eigen::Vector3d p = enu.Forward(Geodetic{k.lat_deg, k.lon_deg, k.alt_m});
    track.emplace_back(p.x(), p.y());
  }
  const double scale = std::max(1e-6, max_r);
  for (const FixRow& fix : s.fixes) {
    if (fix.residual_m < 0) continue;
    const Eigen::Vector3d p = enu.Forward(Geodetic{fix.lat_deg, fix.lon_deg, k0.alt_m});
    fixes_xy.emplace_back(p.x(), p.y());
    const int red = static_cast<int>(std::lround(255 * std::min(1.0, fix.residual_m / scale)));
    char c[16];
    std::snprintf(c, sizeof(c), "#%02x%02x40", red, 255 - red);
    colours.push_back(c);
  }
  json track_set = XyDataset("georeferenced track (keyframes)", track, "#1f77b4");
  track_set["showLine"] = true;
  track_set["pointRadius"] = 0;
  json fix_set = XyDataset("GPS fixes (green 0 m … red " + FormatValue(max_r, 2, "m") + ")", fixes_xy, "#888888");
  fix_set["pointBackgroundColor"] = colours;
  fix_set["pointBorderColor"] = colours;
  fix_set["pointRadius"] = 3;
  page->Chart("chart-residual-map", ChartConfig("scatter", "east of the first keyframe (m)", "north (m)", json::array({track_set, fix_set})),
              "GPS residuals as a map: each fix coloured by its residual, with the georeferenced track.", 460);
}

}  // namespace

void AddGeoreferenceSection(const SessionData& s, const ReportFigures& f, ReportPage* page, json* stats) {
  page->BeginSection("georeference", "Georeference");
  if (!s.sync.is_object()) {
    page->Note("No sync.json: the session has no georeference.");
    page->EndSection();
    return;
  }
  const double sigma = JsonAt<double>(s.sync, "t_vg_sigma_s", NAN);
  // Outages: count, longest, and the first few as seconds from the first GPS fix.
  const json outage_list = JsonAt<json>(s.sync, "outages", json::array());
  double g0 = s.fixes.empty() ? NAN : s.fixes.front().t_g_s, longest = 0;
  std::string outages;
  int listed = 0;
  for (const json& o : outage_list) {
    if (!o.is_array() || o.size() != 2 || !o[0].is_number() || !o[1].is_number()) continue;
    const double a = o[0].get<double>(), b = o[1].get<double>();
    if (!std::isfinite(g0)) g0 = a;
    longest = std::max(longest, b - a);
    if (listed++ < 6) outages += (outages.empty() ? "" : ", ") + FormatValue(a - g0, 1) + "–" + FormatValue(b - g0, 1);
  }
  if (listed > 0) {
    outages = std::to_string(listed) + " (longest " + FormatValue(longest, 1, "s") + "): " + outages +
              (listed > 6 ? ", …" : "") + " s from the first fix";
  }
  page->KeyValues({
      {"t_vg (t_g − t_v)", FormatValue(Num(s.sync, "t_vg_s"), 4, "s") + " ± " + FormatValue(sigma, 4, "s") +
                               (JsonAt<bool>(s.sync, "t_vg_observable", false) ? "" : " <span class=warn>(not observable)</span>")},
      {"status", Text(s.sync, "status") + (JsonAt<bool>(s.sync, "valid", false) ? "" : " <span class=warn>(not valid)</span>")},
      {"residual RMS (fit)", FormatValue(Num(s.sync, "residual_rms_m"), 3, "m")},
      {"fixes", "total " + Text(s.sync, "fixes_total") + ", used " + Text(s.sync, "fixes_used") + ", rejected " +
                    Text(s.sync, "fixes_rejected")},
      {"keyframes used", Text(s.sync, "keyframes_used") + " of " + Text(s.sync, "keyframes_total")},
      {"vertical", Text(s.sync, "vertical")},
      {"GPS outages", outages.empty() ? "none" : HtmlEscape(outages)},
  });
  AddSimTable(JsonAt<json>(s.sync, "enu_from_local", json::object()), page);
  (*stats)["t_vg_s"] = JsonAt<json>(s.sync, "t_vg_s", json());
  (*stats)["t_vg_sigma_s"] = JsonAt<json>(s.sync, "t_vg_sigma_s", json());
  (*stats)["residual_rms_m"] = JsonAt<json>(s.sync, "residual_rms_m", json());
  (*stats)["fixes_used"] = JsonAt<json>(s.sync, "fixes_used", json());
  (*stats)["fixes_rejected"] = JsonAt<json>(s.sync, "fixes_rejected", json());
  (*stats)["outages"] = JsonAt<json>(s.sync, "outages", json::array()).size();
  (*stats)["maps"] = JsonAt<json>(s.sync, "enu_from_local", json::object()).size();
  AddConvergence(s, page, stats);
  AddResiduals(s, f, page, stats);
  page->EndSection();
}

}  // namespace orthofuse
