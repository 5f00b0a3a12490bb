#include "app/report/viewer.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>

#include "app/report/report_page.h"
#include "core/base/input_error.h"
#include "core/geometry/geodesy.h"

namespace orthofuse {
namespace {

using nlohmann::json;

constexpr const char* kViewerScript = R"(
(function () {
  var S = ORTHOFUSE_SESSION;
  var body = document.body;
  var loaded = 0, errors = 0;
  var map = L.map('map', { maxZoom: 24, zoomSnap: 0.25 });
  var overlays = {};
  var only_mosaic = /[?&]only=mosaic/.test(location.search);  // for comparing with the overview
  function show(layer) { if (!only_mosaic) layer.addTo(map); return layer; }
  var served = location.protocol === 'http:' || location.protocol === 'https:';
  var tiles = null;
  if (S.xyz || served) {
    var ext = S.xyz ? S.xyz.ext : 'png';
    var url = 'xyz/{z}/{x}/{y}.' + ext;
    tiles = L.tileLayer(url, {
      minZoom: 0, maxZoom: 24, bounds: S.bounds,
      minNativeZoom: S.xyz ? S.xyz.min : 0, maxNativeZoom: S.xyz ? S.xyz.max : S.native_zoom,
      attribution: 'orthofuse mosaic'
    });
    tiles.on('tileload', function () { body.dataset.tilesLoaded = ++loaded; });
    tiles.on('tileerror', function () { body.dataset.tileErrors = ++errors; });
    tiles.addTo(map);
    overlays['mosaic (XYZ tiles)'] = tiles;
  } else if (S.overview) {
    overlays['mosaic (overview picture)'] = L.imageOverlay(S.overview.url, S.overview.bounds).addTo(map);
  }
  function kind(k) { return function (f) { return f.properties && f.properties.kind === k; }; }
  if (S.footprints) {
    overlays['keyframe footprints'] = show(L.geoJSON(S.footprints, {
      style: { color: '#ff7f0e', weight: 1, fillOpacity: 0.04 },
      onEachFeature: function (f, l) { l.bindTooltip('keyframe ' + f.properties.id + ', t_v ' + f.properties.t_v_s + ' s'); }
    }));
  }
  if (S.track) {
    overlays['flight track'] = show(L.geoJSON(S.track, { filter: kind('track'), style: { color: '#1f77b4', weight: 3 } }));
    overlays['keyframes'] = show(L.geoJSON(S.track, {
      filter: kind('keyframe'),
      pointToLayer: function (f, ll) { return L.circleMarker(ll, { radius: 3, color: '#1f77b4', weight: 1, fillOpacity: 0.8 }); }
    }));
    overlays['GPS fixes'] = show(L.geoJSON(S.track, {
      filter: kind('gps_fix'),
      pointToLayer: function (f, ll) {
        var used = f.properties.used !== 0;
        return L.circleMarker(ll, { radius: 2.5, color: used ? '#2ca02c' : '#d62728', weight: 1, fillOpacity: 0.9 })
          .bindTooltip('GPS ' + f.properties.t_g_s + ' s' + (used ? '' : ' (rejected)') +
                       (f.properties.residual_m != null ? ', residual ' + f.properties.residual_m.toFixed(2) + ' m' : ''));
      }
    }));
  }
  L.control.scale({ metric: true, imperial: false, maxWidth: 200 }).addTo(map);
  if (!only_mosaic) L.control.layers(null, overlays, { collapsed: false }).addTo(map);
  map.fitBounds(S.bounds);
  if (served && tiles) {
    var version = null;
    setInterval(function () {
      fetch('tiles-version').then(function (r) { return r.json(); }).then(function (v) {
        if (version !== null && v.version !== version) tiles.setUrl(url + '?v=' + v.version);
        version = v.version;
      }).catch(function () {});
    }, 2000);
  }
  body.dataset.ready = 'yes';
})();
)";

// track.geojson as read, or a track made from keyframes.csv.
json TrackLayer(const SessionData& s) {
  if (!s.track_geojson.is_null()) return s.track_geojson;
  if (s.keyframes.empty()) return nullptr;
  json line = json::array(), features = json::array();
  for (const KeyframeRow& k : s.keyframes) {
    line.push_back({k.lon_deg, k.lat_deg, k.alt_m});
    features.push_back({{"type", "Feature"}, {"properties", {{"kind", "keyframe"}, {"t_v_s", k.t_v_s}}},
                        {"geometry", {{"type", "Point"}, {"coordinates", {k.lon_deg, k.lat_deg, k.alt_m}}}}});
  }
  features.push_back({{"type", "Feature"}, {"properties", {{"kind", "track"}}},
                      {"geometry", {{"type", "LineString"}, {"coordinates", line}}}});
  return {{"type", "FeatureCollection"}, {"features", features}};
}

// [[south, west], [north, east]] of everything the viewer shows.
struct Bounds {
  double s = 90, w = 180, n = -90, e = -180;
  void Add(double lat, double lon) {
    s = std::min(s, lat), n = std::max(n, lat), w = std::min(w, lon), e = std::max(e, lon);
  }
  bool empty() const { return s > n; }
  json ToJson() const { return json::array({json::array({s, w}), json::array({n, e})}); }
};

void AddCoordinates(const json& node, Bounds* b) {
  if (node.is_array() && node.size() >= 2 && node[0].is_number() && node[1].is_number()) {
    b->Add(node[1].get<double>(), node[0].get<double>());
    return;
  }
  if (node.is_array()) for (const json& c : node) AddCoordinates(c, b);
}

void AddLayerBounds(const json& collection, Bounds* b) {
  if (!collection.is_object() || !collection.contains("features")) return;
  for (const json& f : collection["features"]) {
    if (f.contains("geometry") && f["geometry"].is_object()) AddCoordinates(f["geometry"].value("coordinates", json()), b);
  }
}

json OverviewLayer(const OverviewPng& o, Bounds* b) {
  std::unique_ptr<MapProjection> projection;
  try {
    projection = MapProjectionFromEpsg(o.epsg);
  } catch (const std::invalid_argument&) {
    return nullptr;
  }
  Bounds ob;
  for (const auto& [x, y] : {std::pair{o.x_min_m, o.y_min_m}, {o.x_min_m, o.y_max_m}, {o.x_max_m, o.y_min_m}, {o.x_max_m, o.y_max_m}}) {
    LatLon ll;
    if (projection->TryReverse(Eigen::Vector2d(x, y), &ll)) ob.Add(ll.lat_deg, ll.lon_deg);
  }
  if (ob.empty()) return nullptr;
  b->Add(ob.s, ob.w);
  b->Add(ob.n, ob.e);
  return {{"url", "report/overview.png"}, {"bounds", ob.ToJson()}};
}

void WriteFile(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    out << text;
    if (!out) throw InputError(path, "write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw InputError(path, "cannot move into place: " + ec.message());
}

}  // namespace

std::string WriteViewer(const SessionData& s, const OverviewPng& overview, bool has_overview) {
  json session = json::object();
  Bounds b;
  session["track"] = TrackLayer(s);
  session["footprints"] = s.footprints_geojson;
  session["overview"] = has_overview ? OverviewLayer(overview, &b) : json(nullptr);
  AddLayerBounds(session["track"], &b);
  AddLayerBounds(session["footprints"], &b);
  if (b.empty()) b.Add(0, 0);
  session["bounds"] = b.ToJson();
  session["xyz"] = s.xyz_zooms.empty() ? json(nullptr) : json({{"min", s.xyz_zooms.front()}, {"max", s.xyz_zooms.back()}, {"ext", s.xyz_ext}});
  // The web zoom whose pixel is no larger than the mosaic's: 156543 m/px · cos(lat) / 2^z.
  const double gsd = has_overview && overview.gsd_m > 0 ? overview.gsd_m : 0.05;
  const double lat = 0.5 * (b.s + b.n) * M_PI / 180.0;
  session["native_zoom"] = std::clamp(static_cast<int>(std::ceil(std::log2(156543.03392804097 * std::cos(lat) / gsd))), 0, 24);
  std::string js = session.dump();
  for (size_t p = js.find("</"); p != std::string::npos; p = js.find("</", p + 3)) js.replace(p, 2, "<\\/");
  std::error_code ec;
  std::filesystem::create_directories(s.dir + "/report", ec);
  WriteFile(s.dir + "/report/layers.js", "var ORTHOFUSE_SESSION = " + js + ";\n");
  const std::string name = std::filesystem::path(s.dir).filename().string();
  const std::string html =
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>orthofuse map — " + HtmlEscape(name) +
      "</title>\n<link rel=\"stylesheet\" href=\"assets/leaflet/leaflet.css\">\n<style>html, body, #map { height: 100%; margin: 0; "
      "background: #ddd; } #back { position: absolute; z-index: 1000; bottom: 24px; right: 10px; background: #fff; "
      "padding: 2px 6px; font: 13px sans-serif; }</style>\n<script src=\"assets/leaflet/leaflet.js\"></script>\n"
      "<script src=\"report/layers.js\"></script>\n</head>\n<body>\n<div id=\"map\"></div>\n"
      "<a id=\"back\" href=\"report.html\">session report</a>\n<script>" +
      std::string(kViewerScript) + "</script>\n</body>\n</html>\n";
  WriteFile(s.dir + "/index.html", html);
  return s.dir + "/index.html";
}

}  // namespace orthofuse
