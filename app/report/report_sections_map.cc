// report.html: the SLAM, mosaic, products and evaluation sections.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "app/report/report_sections.h"

namespace orthofuse {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

// The y position of a tracking state in the state chart (higher = better).
int StateRank(const std::string& state) {
  if (state == "tracking" || state == "ok") return 4;
  if (state == "relocalised" || state == "relocalized") return 3;
  if (state == "initialising" || state == "initializing" || state == "new_map") return 2;
  if (state == "lost") return 1;
  return 0;
}

void AddStateChart(const SessionData& s, ReportPage* page) {
  const double t0 = VideoT0(s);
  std::vector<std::string> states;
  for (const FrameRow& r : s.frames) {
    if (std::find(states.begin(), states.end(), r.state) == states.end()) states.push_back(r.state);
  }
  std::sort(states.begin(), states.end(), [](const auto& a, const auto& b) { return StateRank(a) > StateRank(b); });
  json data = json::array(), maps = json::array();
  const size_t step = std::max<size_t>(1, s.frames.size() / 4000);  // keep the page light on long flights
  for (size_t i = 0; i < s.frames.size(); ++i) {
    const bool change = i > 0 && (s.frames[i].state != s.frames[i - 1].state || s.frames[i].map_id != s.frames[i - 1].map_id);
    if (i % step != 0 && !change && i + 1 != s.frames.size()) continue;
    data.push_back({{"x", s.frames[i].t_v_s - t0}, {"y", s.frames[i].state}});
    maps.push_back({{"x", s.frames[i].t_v_s - t0}, {"y", s.frames[i].map_id}});
  }
  json state_set = {{"label", "tracking state"}, {"data", data}, {"stepped", true}, {"borderColor", "#1f77b4"},
                    {"backgroundColor", "#1f77b4"}, {"pointRadius", 0}, {"borderWidth", 2}, {"yAxisID", "y"}};
  json map_set = {{"label", "map id"}, {"data", maps}, {"stepped", true}, {"borderColor", "#ff7f0e"},
                  {"backgroundColor", "#ff7f0e"}, {"pointRadius", 0}, {"borderWidth", 1.5}, {"yAxisID", "y2"}};
  json config = ChartConfig("line", "video time since the first frame (s)", "tracking state", json::array({state_set, map_set}));
  config["options"]["scales"]["y"]["type"] = "category";
  config["options"]["scales"]["y"]["labels"] = states;
  config["options"]["scales"]["y2"] = {{"type", "linear"}, {"position", "right"}, {"title", {{"display", true}, {"text", "map id"}}},
                                       {"ticks", {{"stepSize", 1}}}, {"grid", {{"drawOnChartArea", false}}}};
  page->Chart("chart-tracking", config, "SLAM tracking state of every frame (frames.csv) and the map it belongs to; "
                                        "a new map id is a new map after tracking was lost.", 280);
}

}  // namespace

void AddSlamSection(const SessionData& s, const ReportFigures& f, ReportPage* page, json* stats) {
  page->BeginSection("slam", "SLAM");
  const std::string summary = JsonAt<std::string>(s.stats, "slam", "");
  if (!summary.empty()) page->Html("The SLAM's summary (stats.json): " + HtmlEscape(summary) + ".");
  const std::vector<StateSegment> segments = StateSegments(s.frames);
  std::map<std::string, int64_t> frames_by_state;
  int lost_episodes = 0;
  std::vector<std::vector<std::string>> rows;
  for (const StateSegment& g : segments) {
    frames_by_state[g.state] += g.frames;
    if (g.state == "lost") ++lost_episodes;
    if (g.state != "tracking") {
      rows.push_back({HtmlEscape(g.state), FormatValue(g.t0_s - VideoT0(s), 2, "s") + " – " + FormatValue(g.t1_s - VideoT0(s), 2, "s"),
                      std::to_string(g.frames), std::to_string(g.map_id)});
    }
  }
  (*stats)["frames_by_state"] = frames_by_state;
  (*stats)["lost_episodes"] = lost_episodes;
  if (s.frames.empty()) {
    page->Note("No frames.csv: no tracking-state timeline.");
  } else {
    std::string counts;
    for (const auto& [state, n] : frames_by_state) counts += (counts.empty() ? "" : ", ") + HtmlEscape(state) + " " + std::to_string(n);
    page->Html(std::to_string(s.frames.size()) + " frames: " + counts + "; tracking lost " + std::to_string(lost_episodes) + " times.");
    AddStateChart(s, page);
    if (!rows.empty()) page->Table({"state", "video time since the first frame", "frames", "map"}, rows.size() > 50 ? decltype(rows)(rows.begin(), rows.begin() + 50) : rows);
  }
  const auto bins = KeyframeRate(s.keyframes, f.keyframe_rate_bin_s);
  if (!bins.empty()) {
    std::vector<std::pair<double, double>> xy;
    for (const auto& [t, n] : bins) xy.emplace_back(t - VideoT0(s), n / f.keyframe_rate_bin_s);
    json set = XyDataset("keyframes per second", xy, "#9467bd");
    set["stepped"] = true;
    page->Chart("chart-keyframe-rate", ChartConfig("line", "video time since the first frame (s)", "keyframes / s", json::array({set})),
                "Keyframe rate (keyframes.csv, bins of " + FormatValue(f.keyframe_rate_bin_s, 0, "s") + ").", 240);
    (*stats)["keyframes_per_s"] = s.keyframes.size() / std::max(1e-9, bins.size() * f.keyframe_rate_bin_s);
  }
  std::vector<std::pair<double, double>> reproj;
  for (const FrameRow& r : s.frames) {
    if (r.reproj_px >= 0) reproj.emplace_back(r.t_v_s - VideoT0(s), r.reproj_px);
  }
  if (reproj.empty()) {
    page->Note("No reprojection error: frames.csv has no reproj_px column.");
  } else {
    page->Chart("chart-reprojection", ChartConfig("line", "video time since the first frame (s)", "reprojection error (px)",
                                                  json::array({XyDataset("mean reprojection error", reproj, "#8c564b")})),
                "Mean reprojection error of the tracked points per frame (frames.csv reproj_px).", 240);
  }
  page->EndSection();
}

void AddMosaicSection(const SessionData& s, const ReportFigures& f, ReportPage* page, json* stats) {
  page->BeginSection("mosaic", "Mosaic");
  if (f.has_overview) {
    page->Image("report/overview.png", "The mosaic (mosaic.vrt, " + std::to_string(f.overview.raster_width_px) + " × " +
                                           std::to_string(f.overview.raster_height_px) + " px at " +
                                           FormatValue(f.overview.gsd_m * 100, 1, "cm/px") + "), reduced.", 1000);
  } else {
    page->Note("No mosaic.vrt: no overview.");
  }
  const CoverageGrid& c = f.coverage;
  if (f.has_coverage_png) {
    page->Image("report/coverage.png", "Coverage / overlap: how many keyframe footprints saw each " + FormatValue(c.cell_m, 2, "m") +
                                           " cell (dark blue 1 … yellow " + std::to_string(std::min(c.max_overlap, 10)) +
                                           " or more; transparent: not seen).", 1000);
    std::vector<std::string> labels;
    std::vector<double> area;
    for (size_t n = 1; n < c.histogram.size(); ++n) {
      labels.push_back(std::to_string(n));
      area.push_back(c.histogram[n] * c.cell_m * c.cell_m);
    }
    json config = ChartConfig("bar", "footprints covering the cell", "ground area (m²)",
                              json::array({{{"label", "area"}, {"data", area}, {"backgroundColor", "#59a14f"}}}));
    config["data"]["labels"] = labels;
    page->Chart("chart-overlap", config, "Ground area by overlap count (footprints.geojson).", 240);
    page->Html("Covered " + FormatValue(c.area_m2, 0, "m²") + "; by ≥ 2 footprints " + FormatValue(c.AreaAtLeast(2), 0, "m²") +
               ", by ≥ 3 " + FormatValue(c.AreaAtLeast(3), 0, "m²") + "; mean overlap " + FormatValue(c.mean_overlap, 2) + ".");
  } else {
    page->Note("No footprints.geojson: no coverage map.");
  }
  json& cov = (*stats)["coverage"];
  cov = {{"cell_m", c.cell_m}, {"area_m2", c.area_m2}, {"area_at_least_2_m2", c.AreaAtLeast(2)},
         {"area_at_least_3_m2", c.AreaAtLeast(3)}, {"mean_overlap", c.mean_overlap}, {"max_overlap", c.max_overlap},
         {"footprints", s.footprints.size()}};
  std::vector<std::vector<std::string>> rows;
  int64_t count = 0, bytes = 0;
  json levels = json::object();
  for (const auto& [level, t] : s.tiles) {
    rows.push_back({std::to_string(level), std::to_string(t.count), FormatValue(t.bytes / 1048576.0, 2, "MiB"),
                    FormatValue(t.min_bytes / 1024.0, 1) + " / " + FormatValue(t.count ? t.bytes / 1024.0 / t.count : NAN, 1) +
                        " / " + FormatValue(t.max_bytes / 1024.0, 1)});
    levels[std::to_string(level)] = {{"count", t.count}, {"bytes", t.bytes}, {"min_bytes", t.min_bytes}, {"max_bytes", t.max_bytes}};
    count += t.count;
    bytes += t.bytes;
  }
  (*stats)["tiles"] = {{"count", count}, {"bytes", bytes}, {"levels", levels}};
  if (rows.empty()) page->Note("No tiles under tiles/.");
  else page->Table({"tile level", "tiles", "on disk", "size min / mean / max (KiB)"}, rows);
  const json& gain = JsonAt<json>(s.stats, "mosaic/gain", json());
  const json& seams = JsonAt<json>(s.eval, "mosaic", json());
  std::vector<std::pair<std::string, std::string>> kv;
  if (gain.is_object()) for (const auto& [k, v] : gain.items()) kv.push_back({"gain " + k, HtmlEscape(v.dump())});
  if (seams.is_object()) for (const auto& [k, v] : seams.items()) if (k.find("seam") != std::string::npos) kv.push_back({k, HtmlEscape(v.dump())});
  if (kv.empty()) page->Note("No seam or gain statistics: stats.json has no mosaic/gain and there is no eval.json.");
  else page->KeyValues(kv);
  page->EndSection();
}

void AddProductsSection(const SessionData& s, const ReportFigures& f, ReportPage* page) {
  page->BeginSection("products", "Products");
  std::vector<std::vector<std::string>> rows;
  const std::vector<std::pair<std::string, std::string>> files = {
      {"mosaic.vrt", "the mosaic (GDAL VRT over tiles/)"}, {"mosaic.tif", "Cloud-Optimized GeoTIFF (export)"},
      {"dsm.tif", "surface model, Float32, ellipsoidal metres"}, {"points.ply", "sparse map points, UTM with offset"},
      {"track.geojson", "camera track, keyframes, GPS fixes (WGS84)"}, {"footprints.geojson", "keyframe footprints (WGS84)"},
      {"keyframes.csv", "keyframe poses"}, {"sync.json", "time sync and georeference"}, {"stats.json", "the run's figures"},
      {"index.html", "map viewer (Leaflet)"}};
  for (const auto& [name, what] : files) {
    std::error_code ec;
    const bool there = fs::is_regular_file(s.dir + "/" + name, ec);
    rows.push_back({there ? "<a href=\"" + name + "\">" + name + "</a>" : HtmlEscape(name) + " <span class=note>(absent)</span>",
                    HtmlEscape(what), there ? FormatValue(fs::file_size(s.dir + "/" + name, ec) / 1024.0, 1, "KiB") : "–"});
  }
  page->Table({"file", "what", "size"}, rows);
  const json& dsm = JsonAt<json>(s.stats, "products/dsm", json());
  const json& pts = JsonAt<json>(s.stats, "products/points", json());
  std::vector<std::pair<std::string, std::string>> kv;
  if (dsm.is_object()) {
    kv.push_back({"dsm.tif", FormatValue(JsonAt<double>(dsm, "cell_m", NAN), 1, "m") + " cells, " +
                                 std::to_string(JsonAt<int>(dsm, "width_px", 0)) + " × " + std::to_string(JsonAt<int>(dsm, "height_px", 0)) +
                                 " px, EPSG:" + std::to_string(JsonAt<int>(dsm, "epsg", 0)) + ", " +
                                 std::to_string(JsonAt<int64_t>(dsm, "cells_known", 0)) + " cells known (median of ≥ " +
                                 std::to_string(JsonAt<int>(dsm, "min_points_per_cell", 0)) + " points), heights " +
                                 FormatValue(JsonAt<double>(dsm, "height_min_m", NAN), 1) + " … " +
                                 FormatValue(JsonAt<double>(dsm, "height_max_m", NAN), 1, "m") + " above the WGS84 ellipsoid, nodata " +
                                 FormatValue(JsonAt<double>(dsm, "nodata", NAN), 0)});
  }
  if (pts.is_object()) {
    kv.push_back({"points.ply", std::to_string(JsonAt<int64_t>(pts, "count", 0)) + " points (" +
                                    std::to_string(JsonAt<int64_t>(pts, "observations", 0)) + " observations merged per " +
                                    FormatValue(JsonAt<double>(pts, "voxel_m", NAN), 2, "m") + " voxel), EPSG:" +
                                    std::to_string(JsonAt<int>(pts, "epsg", 0)) + " minus offset E " +
                                    FormatValue(JsonAt<double>(pts, "offset_e_m", NAN), 0) + " m, N " +
                                    FormatValue(JsonAt<double>(pts, "offset_n_m", NAN), 0) + " m; colour: " +
                                    HtmlEscape(JsonAt<std::string>(pts, "colour", "–"))});
  }
  if (!kv.empty()) page->KeyValues(kv);
  if (f.has_hillshade) {
    const std::string res = JsonAt<std::string>(s.stats, "products/dsm/resolution", "");
    page->Image("report/hillshade.png", "Hillshade of dsm.tif (" + (res.empty() ? std::string() : res + ", ") +
                                            "heights × 2, sun from the north-west at 45°, holes up to 4 cells filled for the picture; "
                                            "transparent: no height).", 800);
  } else {
    page->Note("No dsm.tif: no hillshade.");
  }
  page->EndSection();
}

void AddEvalSection(const SessionData& s, ReportPage* page) {
  page->BeginSection("eval", "Evaluation against the simulator's truth");
  if (!s.eval.is_object()) {
    page->Note("No eval.json (a simulated flight scored with `orthofuse eval --truth FLIGHT --result SESSION`).");
    page->EndSection();
    return;
  }
  for (const auto& [section, values] : s.eval.items()) {
    if (!values.is_object()) continue;
    std::vector<std::pair<std::string, std::string>> kv;
    for (const auto& [k, v] : values.items()) {
      if (v.is_number()) kv.push_back({k, FormatValue(v.get<double>(), std::abs(v.get<double>()) < 10 ? 4 : 2)});
      else if (v.is_string() || v.is_boolean() || v.is_null()) kv.push_back({k, HtmlEscape(v.dump())});
    }
    if (kv.empty()) continue;
    page->Html("<b>" + HtmlEscape(section) + "</b>");
    page->KeyValues(kv);
  }
  for (const char* png : {"eval_error_vs_time.png", "eval_error_cdf.png", "eval_shift_field.png"}) {
    std::error_code ec;
    if (fs::is_regular_file(s.dir + "/" + png, ec)) page->Image(png, std::string("eval: ") + png, 900);
  }
  page->EndSection();
}

}  // namespace orthofuse
