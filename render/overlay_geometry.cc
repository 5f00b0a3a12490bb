#include "render/overlay_geometry.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "core/geometry/geodesy.h"

namespace orthofuse {
namespace {

struct Rgba {
  float r, g, b, a;
};

// Appends a segment as a quad of half-width w (premultiplied colour c).
void Segment(const Eigen::Vector2d& p0, const Eigen::Vector2d& p1, double w, Rgba c, OverlayGeometry* g) {
  Eigen::Vector2d d = p1 - p0;
  const double len = d.norm();
  if (!(len > 1e-9)) return;
  const Eigen::Vector2d n = Eigen::Vector2d(-d.y(), d.x()) / len * w;
  const Eigen::Vector2d q[4] = {p0 + n, p0 - n, p1 + n, p1 - n};
  for (int i : {0, 1, 2, 2, 1, 3}) {
    g->triangles.push_back({static_cast<float>(q[i].x()), static_cast<float>(q[i].y()), c.r * c.a,
                            c.g * c.a, c.b * c.a, c.a});
  }
}

void Polyline(const std::vector<Eigen::Vector2d>& pts, bool closed, double w, Rgba c, OverlayGeometry* g) {
  for (size_t i = 1; i < pts.size(); ++i) Segment(pts[i - 1], pts[i], w, c, g);
  if (closed && pts.size() > 2) Segment(pts.back(), pts.front(), w, c, g);
}

// A convex (or star-shaped around its first vertex) polygon, filled.
void Fill(const std::vector<Eigen::Vector2d>& pts, Rgba c, OverlayGeometry* g) {
  for (size_t i = 2; i < pts.size(); ++i) {
    for (const Eigen::Vector2d* p : {&pts[0], &pts[i - 1], &pts[i]}) {
      g->triangles.push_back({static_cast<float>(p->x()), static_cast<float>(p->y()), c.r * c.a, c.g * c.a,
                              c.b * c.a, c.a});
    }
  }
}

void Rect(double x0, double y0, double x1, double y1, Rgba c, OverlayGeometry* g) {
  Fill({{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}, c, g);
}

void Label(const std::string& text, double x, double y, double scale, OverlayGeometry* g,
           Eigen::Vector3d bgr = {255, 255, 255}) {
  TextLabel l;
  l.text = text;
  l.origin_px = {x, y};
  l.scale = scale;
  l.bgr = bgr;
  g->labels.push_back(l);
}

std::vector<Eigen::Vector2d> ToScreen(const MapView& v, const std::vector<Eigen::Vector2d>& ring) {
  std::vector<Eigen::Vector2d> out;
  for (const auto& p : ring) out.push_back(v.ToScreen(p));
  return out;
}

std::string Format(const char* fmt, double value) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), fmt, value);
  return buf;
}

void UtmGrid(const MapView& v, double s, OverlayGeometry* g) {
  const double step = NiceStep(v.width_px * v.m_per_px / 6.0);
  const Rgba c{1, 1, 1, 0.35f};
  const double font = 0.4 * s;
  for (double x = std::ceil(v.x_min_m() / step) * step; x < v.x_max_m(); x += step) {
    const double px = v.ToScreen({x, 0}).x();
    Segment({px, 0}, {px, double(v.height_px)}, 0.5 * s, c, g);
    Label(Format("%.0fE", x), px + 3 * s, 14 * s, font, g);
  }
  for (double y = std::ceil(v.y_min_m() / step) * step; y < v.y_max_m(); y += step) {
    const double py = v.ToScreen({0, y}).y();
    Segment({0, py}, {double(v.width_px), py}, 0.5 * s, c, g);
    Label(Format("%.0fN", y), 3 * s, py - 3 * s, font, g);
  }
}

void Graticule(const MapView& v, const MapProjection& map, double s, OverlayGeometry* g) {
  double lat0 = 90, lat1 = -90, lon0 = 180, lon1 = -180;
  for (double fx : {0.0, 0.5, 1.0}) {
    for (double fy : {0.0, 0.5, 1.0}) {
      LatLon p;
      if (!map.TryReverse(v.ToMap({fx * v.width_px, fy * v.height_px}), &p)) return;
      lat0 = std::min(lat0, p.lat_deg), lat1 = std::max(lat1, p.lat_deg);
      lon0 = std::min(lon0, p.lon_deg), lon1 = std::max(lon1, p.lon_deg);
    }
  }
  const double step = NiceStep(std::max(lon1 - lon0, 1e-9) / 5.0);
  const Rgba c{0.55f, 0.9f, 1.0f, 0.55f};
  const Eigen::Vector3d bgr(255, 230, 140);
  const double font = 0.4 * s;
  const int digits = std::max(0, static_cast<int>(std::ceil(-std::log10(step))));
  auto line = [&](bool along_lat, double value) {
    std::vector<Eigen::Vector2d> pts;
    for (int i = 0; i <= 16; ++i) {
      const double t = i / 16.0;
      const LatLon p = along_lat ? LatLon{value, lon0 + t * (lon1 - lon0)} : LatLon{lat0 + t * (lat1 - lat0), value};
      Eigen::Vector2d en;
      if (map.TryForward(p, &en)) pts.push_back(v.ToScreen(en));
    }
    Polyline(pts, false, 0.5 * s, c, g);
    return pts;
  };
  char fmt[16];
  std::snprintf(fmt, sizeof(fmt), "%%.%df", digits);
  for (double lon = std::ceil(lon0 / step) * step; lon <= lon1; lon += step) {
    const auto pts = line(false, lon);
    if (!pts.empty()) Label(Format(fmt, lon) + (lon >= 0 ? "E" : "W"), pts.front().x() + 3 * s, pts.front().y() - 40 * s, font, g, bgr);
  }
  for (double lat = std::ceil(lat0 / step) * step; lat <= lat1; lat += step) {
    const auto pts = line(true, lat);
    if (!pts.empty()) Label(Format(fmt, lat) + (lat >= 0 ? "N" : "S"), pts.back().x() - 90 * s, pts.back().y() - 3 * s, font, g, bgr);
  }
}

// Point scale factor k and convergence (degrees) at the view centre; 1 and 0 off UTM.
void ScaleAndConvergence(const MapView& v, int epsg, double* k, double* gamma_deg) {
  *k = 1, *gamma_deg = 0;
  try {
    const UtmProjection utm = UtmProjection::FromEpsg(epsg);
    LatLon p;
    if (utm.TryReverse({v.centre_x_m, v.centre_y_m}, &p)) utm.ScaleAndConvergence(p, k, gamma_deg);
  } catch (const std::invalid_argument&) {
  }
}

void ScaleBar(const MapView& v, double k, double s, double bottom_px, OverlayGeometry* g) {
  const double ground_m = NiceStep(v.width_px * v.m_per_px / k / 5.0) ;
  const double len_px = ground_m * k / v.m_per_px;
  const double x0 = 16 * s, y = bottom_px - 16 * s;
  Rect(x0 - 4 * s, y - 22 * s, x0 + len_px + 4 * s, y + 6 * s, {0, 0, 0, 0.45f}, g);
  Rect(x0, y - 3 * s, x0 + len_px, y + 1 * s, {1, 1, 1, 1}, g);
  Rect(x0, y - 9 * s, x0 + 1.5 * s, y + 1 * s, {1, 1, 1, 1}, g);
  Rect(x0 + len_px - 1.5 * s, y - 9 * s, x0 + len_px, y + 1 * s, {1, 1, 1, 1}, g);
  Label(ground_m >= 1000 ? Format("%g km", ground_m / 1000) : Format("%g m", ground_m), x0, y - 10 * s, 0.45 * s, g);
}

void NorthArrow(const MapView& v, double gamma_deg, double s, OverlayGeometry* g) {
  // Convergence: the bearing of grid north clockwise from true north, so true north lies
  // gamma degrees anticlockwise of grid north (screen up).
  const double a = -gamma_deg * M_PI / 180.0;
  const Eigen::Vector2d c(v.width_px - 36 * s, 52 * s);
  const Eigen::Vector2d up(std::sin(a), -std::cos(a)), right(std::cos(a), std::sin(a));
  const double r = 20 * s;
  Fill({c + up * r, c - up * 0.6 * r + right * 0.55 * r, c - up * 0.3 * r}, {1, 1, 1, 0.95f}, g);
  Fill({c + up * r, c - up * 0.3 * r, c - up * 0.6 * r - right * 0.55 * r}, {0.3f, 0.3f, 0.3f, 0.95f}, g);
  Label("N", c.x() - 6 * s + up.x() * 1.25 * r, c.y() + 5 * s + up.y() * 1.45 * r, 0.55 * s, g);
}

void Track(const MapView& v, const OverlayContent& content, const OverlayFlags& f, double s, OverlayGeometry* g) {
  if (f.footprints && !content.footprints.empty()) {
    const size_t n = content.footprints.size();
    const size_t first = n > static_cast<size_t>(content.recent_footprints) ? n - content.recent_footprints : 0;
    for (size_t i = first; i + 1 < n; ++i) {
      Polyline(ToScreen(v, content.footprints[i].ring_m), true, 0.6 * s, {1, 1, 1, 0.45f}, g);
    }
    const auto current = ToScreen(v, content.footprints.back().ring_m);
    Fill(current, {1, 0.2f, 0.1f, 0.18f}, g);
    Polyline(current, true, 1.2 * s, {1, 0.25f, 0.1f, 1}, g);
  }
  if (f.gps) {
    for (const TrackPoint& p : content.gps) {
      const Eigen::Vector2d q = v.ToScreen(p.xy_m);
      Rect(q.x() - 1.5 * s, q.y() - 1.5 * s, q.x() + 1.5 * s, q.y() + 1.5 * s, {0.2f, 0.9f, 1, 0.9f}, g);
    }
  }
  if (f.track && !content.track.empty()) {
    std::vector<Eigen::Vector2d> pts;
    for (const TrackPoint& p : content.track) pts.push_back(v.ToScreen(p.xy_m));
    Polyline(pts, false, 1.1 * s, {1, 0.85f, 0.1f, 0.95f}, g);
    const Eigen::Vector2d d = pts.back();
    Rect(d.x() - 4 * s, d.y() - 4 * s, d.x() + 4 * s, d.y() + 4 * s, {1, 0.85f, 0.1f, 1}, g);
  }
}

}  // namespace

double NiceStep(double value) {
  const double p = std::pow(10.0, std::floor(std::log10(value)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= value * (1 - 1e-12)) return m * p;
  }
  return 10 * p;
}

OverlayFlags OverlayFlags::None() {
  OverlayFlags f;
  f.track = f.gps = f.footprints = f.grid = f.scale_bar = f.north_arrow = f.status = false;
  return f;
}

OverlayFlags OverlayFlags::Parse(const std::string& list) {
  if (list == "all") return OverlayFlags();
  OverlayFlags f = None();
  if (list == "none" || list.empty()) return f;
  std::stringstream ss(list);
  std::string word;
  while (std::getline(ss, word, ',')) {
    if (word == "track") f.track = true;
    else if (word == "gps") f.gps = true;
    else if (word == "footprints") f.footprints = true;
    else if (word == "grid") f.grid = true;
    else if (word == "scale") f.scale_bar = true;
    else if (word == "north") f.north_arrow = true;
    else if (word == "status") f.status = true;
    else throw std::invalid_argument("unknown overlay '" + word + "' (all, none, track, gps, footprints, grid, scale, north, status)");
  }
  return f;
}

std::string StatusText(const SessionStatus& st) {
  std::ostringstream o;
  auto sep = [&o] { if (o.tellp() > 0) o << " | "; };
  if (st.frames >= 0) {
    o << "frames " << st.frames;
    if (st.frames_lost > 0) o << " (" << st.frames_lost << " lost)";
  }
  if (!st.tracking.empty()) sep(), o << st.tracking;
  if (st.keyframes >= 0) sep(), o << "keyframes " << st.keyframes;
  if (std::isfinite(st.fps)) sep(), o << Format("%.1f fps", st.fps);
  if (std::isfinite(st.t_vg_s)) {
    sep();
    o << Format("t_vg %.4f", st.t_vg_s);
    if (std::isfinite(st.t_vg_sigma_s)) o << Format(" +/- %.4f", st.t_vg_sigma_s);
    o << " s";
  }
  if (!st.georef.empty()) sep(), o << "georef " << st.georef;
  return o.str();
}

OverlayGeometry BuildOverlays(const MapView& v, const OverlayContent& content, const OverlayFlags& f, double s) {
  OverlayGeometry g;
  std::unique_ptr<MapProjection> map;
  try {
    map = MapProjectionFromEpsg(content.epsg);
  } catch (const std::invalid_argument&) {
  }
  if (f.grid) {
    UtmGrid(v, s, &g);
    if (map) Graticule(v, *map, s, &g);
  }
  Track(v, content, f, s, &g);
  double k = 1, gamma = 0;
  ScaleAndConvergence(v, content.epsg, &k, &gamma);
  const double status_h = f.status ? 22 * s : 0;
  if (f.scale_bar) ScaleBar(v, k, s, v.height_px - status_h, &g);
  if (f.north_arrow) NorthArrow(v, gamma, s, &g);
  if (f.status) {
    Rect(0, v.height_px - status_h, v.width_px, v.height_px, {0, 0, 0, 0.6f}, &g);
    std::string text = StatusText(content.status);
    if (!content.status_extra.empty()) text += (text.empty() ? "" : " | ") + content.status_extra;
    Label(text, 8 * s, v.height_px - 7 * s, 0.45 * s, &g);
  }
  return g;
}

}  // namespace orthofuse
