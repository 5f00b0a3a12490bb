#include "blender/session_products.h"

#include <gdal_priv.h>
#include <gdal_utils.h>
#include <glog/logging.h>
#include <ogrsf_frmts.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <opencv2/imgcodecs.hpp>

#include "blender/gdal_env.h"
#include "blender/geotiff_io.h"
#include "core/base/input_error.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

void RenameIntoPlace(const std::string& tmp, const std::string& path) {
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw InputError(path, "cannot move the finished file into place: " + ec.message());
  }
}

// (easting, northing, ellipsoidal height) of ENU points; non-finite or unprojectable ones skipped.
std::vector<Eigen::Vector3d> MapPoints(const std::vector<Eigen::Vector3d>& points_in_enu, const LocalEnu& enu,
                                       const MapProjection& projection, std::vector<size_t>* kept = nullptr) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(points_in_enu.size());
  for (size_t i = 0; i < points_in_enu.size(); ++i) {
    if (!points_in_enu[i].allFinite()) continue;
    const Geodetic g = enu.Reverse(points_in_enu[i]);
    Eigen::Vector2d en;
    if (!projection.TryForward(LatLon{g.lat_deg, g.lon_deg}, &en)) continue;
    out.emplace_back(en.x(), en.y(), g.alt_m);
    if (kept) kept->push_back(i);
  }
  return out;
}

std::unique_ptr<MapProjection> ProjectionOrThrow(int epsg, const std::string& path) {
  try {
    return MapProjectionFromEpsg(epsg);
  } catch (const std::invalid_argument& e) {
    throw InputError(path, e.what());
  }
}

// A GeoJSON file being written through OGR: one layer in WGS84 (lon, lat order), RFC 7946.
class GeoJsonWriter {
 public:
  GeoJsonWriter(const std::string& path, const char* layer_name) : path_(path), tmp_(path + ".tmp") {
    EnsureGdalRegistered();
    GDALDriver* driver = GetGDALDriverManager()->GetDriverByName("GeoJSON");
    if (driver == nullptr) throw InputError(path, "GDAL has no GeoJSON driver");
    std::error_code ec;
    fs::remove(tmp_, ec);
    ds_.reset(driver->Create(tmp_.c_str(), 0, 0, 0, GDT_Unknown, nullptr));
    if (!ds_) throw InputError(path, std::string("cannot create: ") + CPLGetLastErrorMsg());
    wgs84_.SetWellKnownGeogCS("WGS84");
    wgs84_.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
    CPLStringList options;
    options.AddString("RFC7946=YES");
    options.AddString("WRITE_NAME=NO");
    layer_ = ds_->CreateLayer(layer_name, &wgs84_, wkbUnknown, options.List());
    if (layer_ == nullptr) throw InputError(path, std::string("cannot create the layer: ") + CPLGetLastErrorMsg());
  }

  void AddField(const char* name, OGRFieldType type) {
    OGRFieldDefn field(name, type);
    if (layer_->CreateField(&field) != OGRERR_NONE) throw InputError(path_, std::string("cannot add field ") + name);
  }
  // A feature without attributes set yet; fill it and hand it to Add().
  OGRFeatureUniquePtr NewFeature() { return OGRFeatureUniquePtr(OGRFeature::CreateFeature(layer_->GetLayerDefn())); }
  void Add(OGRFeature* feature, OGRGeometry* geometry) {
    geometry->assignSpatialReference(&wgs84_);
    feature->SetGeometryDirectly(geometry);
    if (layer_->CreateFeature(feature) != OGRERR_NONE) {
      throw InputError(path_, std::string("cannot write a feature: ") + CPLGetLastErrorMsg());
    }
  }
  void Finish() {
    CPLErrorReset();
    ds_.reset();  // flushes
    if (CPLGetLastErrorType() >= CE_Failure) throw InputError(path_, CPLGetLastErrorMsg());
    RenameIntoPlace(tmp_, path_);
  }

 private:
  std::string path_, tmp_;
  GDALDatasetUniquePtr ds_;
  OGRSpatialReference wgs84_;
  OGRLayer* layer_ = nullptr;
};

OGRPoint* PointAt(const LocalEnu& enu, const Eigen::Vector3d& p_in_enu) {
  const Geodetic g = enu.Reverse(p_in_enu);
  return new OGRPoint(g.lon_deg, g.lat_deg, g.alt_m);
}

}  // namespace

bool DsmOptions::Check(std::string* reason) const {
  auto fail = [reason](const char* why) {
    if (reason) *reason = why;
    return false;
  };
  if (!(cell_m > 0 && cell_m <= 1000)) return fail("cell_m must be in (0, 1000]");
  if (min_points < 1) return fail("min_points must be >= 1");
  if (!(margin_m >= 0)) return fail("margin_m must be >= 0");
  if (!std::isfinite(nodata)) return fail("nodata must be finite");
  if (max_size_px < 16 || max_size_px > 65536) return fail("max_size_px must be in [16, 65536]");
  return true;
}

std::string DsmSummary::BriefReport() const {
  char line[256];
  std::snprintf(line, sizeof(line), "dsm: %d x %d px of %g m (EPSG:%d), %lld of %lld cells known, %lld points",
                width_px, height_px, cell_m, epsg, static_cast<long long>(cells_known),
                static_cast<long long>(static_cast<int64_t>(width_px) * height_px),
                static_cast<long long>(points_used));
  return line;
}

DsmSummary WriteDsm(const std::vector<Eigen::Vector3d>& points_in_enu, const LocalEnu& enu, int epsg,
                    const DsmOptions& options, const std::string& path) {
  std::string reason;
  if (!options.Check(&reason)) throw InputError(path, "DSM options: " + reason);
  const std::unique_ptr<MapProjection> projection = ProjectionOrThrow(epsg, path);
  const std::vector<Eigen::Vector3d> pts = MapPoints(points_in_enu, enu, *projection);
  if (pts.empty()) throw InputError(path, "no georeferenced point to make a surface model from");
  Eigen::Vector2d lo(pts[0].x(), pts[0].y()), hi = lo;
  for (const Eigen::Vector3d& p : pts) {
    lo = lo.cwiseMin(p.head<2>());
    hi = hi.cwiseMax(p.head<2>());
  }
  const double c = options.cell_m;
  DsmSummary s;
  s.epsg = epsg;
  s.cell_m = c;
  s.x_min_m = std::floor((lo.x() - options.margin_m) / c) * c;
  s.y_max_m = std::ceil((hi.y() + options.margin_m) / c) * c;
  const double x_max = std::ceil((hi.x() + options.margin_m) / c) * c;
  const double y_min = std::floor((lo.y() - options.margin_m) / c) * c;
  s.width_px = std::max(1, static_cast<int>(std::lround((x_max - s.x_min_m) / c)));
  s.height_px = std::max(1, static_cast<int>(std::lround((s.y_max_m - y_min) / c)));
  if (s.y_max_m == y_min) s.y_max_m += c;  // a single row of points on a cell edge
  if (std::max(s.width_px, s.height_px) > options.max_size_px) {
    throw InputError(path, "the points span " + std::to_string(s.width_px) + " x " + std::to_string(s.height_px) +
                               " cells of " + std::to_string(c) + " m, over max_size_px (a larger cell_m?)");
  }
  std::vector<std::vector<float>> cells(static_cast<size_t>(s.width_px) * s.height_px);
  for (const Eigen::Vector3d& p : pts) {
    const int col = std::min(s.width_px - 1, static_cast<int>((p.x() - s.x_min_m) / c));
    const int row = std::min(s.height_px - 1, static_cast<int>((s.y_max_m - p.y()) / c));
    cells[static_cast<size_t>(row) * s.width_px + col].push_back(static_cast<float>(p.z()));
    ++s.points_used;
  }
  cv::Mat values(s.height_px, s.width_px, CV_32F, cv::Scalar(options.nodata));
  s.height_min_m = std::numeric_limits<double>::infinity();
  s.height_max_m = -s.height_min_m;
  for (int row = 0; row < s.height_px; ++row) {
    for (int col = 0; col < s.width_px; ++col) {
      std::vector<float>& h = cells[static_cast<size_t>(row) * s.width_px + col];
      if (static_cast<int>(h.size()) < options.min_points) continue;
      const size_t mid = h.size() / 2;
      std::nth_element(h.begin(), h.begin() + mid, h.end());
      double median = h[mid];
      if (h.size() % 2 == 0) median = 0.5 * (median + *std::max_element(h.begin(), h.begin() + mid));
      values.at<float>(row, col) = static_cast<float>(median);
      ++s.cells_known;
      s.height_min_m = std::min(s.height_min_m, median);
      s.height_max_m = std::max(s.height_max_m, median);
    }
  }
  RasterGrid grid{epsg, s.x_min_m, s.y_max_m, c, s.width_px, s.height_px};
  FloatGeoTiffWriteOptions write;
  write.nodata = options.nodata;
  write.unit = "m";
  char description[160];
  std::snprintf(description, sizeof(description),
                "surface height above the WGS84 ellipsoid, median of the map points per %g m cell", c);
  write.description = description;
  WriteFloatGeoTiff(path, values, grid, write);
  LOG(INFO) << s.BriefReport() << " -> " << path;
  return s;
}

PlySummary WritePointsPly(const std::vector<Eigen::Vector3d>& points_in_enu,
                          const std::vector<std::array<uint8_t, 3>>& colours_rgb, const LocalEnu& enu,
                          int epsg, const std::string& path) {
  if (!colours_rgb.empty() && colours_rgb.size() != points_in_enu.size()) {
    throw InputError(path, "colours: " + std::to_string(colours_rgb.size()) + " for " +
                               std::to_string(points_in_enu.size()) + " points");
  }
  const std::unique_ptr<MapProjection> projection = ProjectionOrThrow(epsg, path);
  std::vector<size_t> kept;
  const std::vector<Eigen::Vector3d> pts = MapPoints(points_in_enu, enu, *projection, &kept);
  PlySummary s;
  s.epsg = epsg;
  s.points = static_cast<int64_t>(pts.size());
  if (!pts.empty()) {
    double e = pts[0].x(), n = pts[0].y();
    for (const Eigen::Vector3d& p : pts) {
      e = std::min(e, p.x());
      n = std::min(n, p.y());
    }
    s.offset_e_m = std::floor(e / 100.0) * 100.0;
    s.offset_n_m = std::floor(n / 100.0) * 100.0;
  }
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw InputError(path, "cannot create");
    char header[512];
    std::snprintf(header, sizeof(header),
                  "ply\nformat binary_little_endian 1.0\ncomment orthofuse sparse map points\n"
                  "comment crs EPSG:%d\ncomment offset_e_m %.3f\ncomment offset_n_m %.3f\n"
                  "comment z ellipsoidal_height_m\nelement vertex %lld\nproperty float x\nproperty float y\n"
                  "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
                  epsg, s.offset_e_m, s.offset_n_m, static_cast<long long>(s.points));
    out << header;
    for (size_t i = 0; i < pts.size(); ++i) {
      const float xyz[3] = {static_cast<float>(pts[i].x() - s.offset_e_m), static_cast<float>(pts[i].y() - s.offset_n_m),
                            static_cast<float>(pts[i].z())};
      static_assert(sizeof(xyz) == 12, "PLY floats are 32-bit");
      out.write(reinterpret_cast<const char*>(xyz), sizeof(xyz));  // x86/ARM: little-endian already
      const std::array<uint8_t, 3> rgb = colours_rgb.empty() ? std::array<uint8_t, 3>{200, 200, 200} : colours_rgb[kept[i]];
      out.write(reinterpret_cast<const char*>(rgb.data()), 3);
    }
    if (!out) throw InputError(path, "write failed (disk full?)");
  }
  RenameIntoPlace(tmp, path);
  return s;
}

void WriteTrackGeoJson(const std::vector<TrackKeyframe>& keyframes, const std::vector<TrackFix>& fixes,
                       const LocalEnu& enu, const std::string& path) {
  GeoJsonWriter w(path, "track");
  w.AddField("kind", OFTString);
  w.AddField("id", OFTInteger64);
  w.AddField("map_id", OFTInteger);
  w.AddField("t_v_s", OFTReal);
  w.AddField("keyframes", OFTInteger);
  w.AddField("t_g_s", OFTReal);
  w.AddField("used", OFTInteger);
  w.AddField("residual_m", OFTReal);
  std::map<int, std::vector<const TrackKeyframe*>> by_map;
  for (const TrackKeyframe& k : keyframes) by_map[k.map_id].push_back(&k);
  for (auto& [map_id, list] : by_map) {
    std::stable_sort(list.begin(), list.end(), [](const auto* a, const auto* b) { return a->t_v_s < b->t_v_s; });
    if (list.size() < 2) continue;
    auto* line = new OGRLineString();
    for (const TrackKeyframe* k : list) {
      const Geodetic g = enu.Reverse(k->p_in_enu);
      line->addPoint(g.lon_deg, g.lat_deg, g.alt_m);
    }
    OGRFeatureUniquePtr f = w.NewFeature();
    f->SetField("kind", "track");
    f->SetField("map_id", map_id);
    f->SetField("keyframes", static_cast<int>(list.size()));
    w.Add(f.get(), line);
  }
  for (const TrackKeyframe& k : keyframes) {
    OGRFeatureUniquePtr f = w.NewFeature();
    f->SetField("kind", "keyframe");
    f->SetField("id", static_cast<GIntBig>(k.id));
    f->SetField("map_id", k.map_id);
    f->SetField("t_v_s", k.t_v_s);
    w.Add(f.get(), PointAt(enu, k.p_in_enu));
  }
  for (const TrackFix& fix : fixes) {
    OGRFeatureUniquePtr f = w.NewFeature();
    f->SetField("kind", "gps_fix");
    f->SetField("t_g_s", fix.t_g_s);
    f->SetField("used", fix.used ? 1 : 0);
    if (fix.residual_m >= 0) f->SetField("residual_m", fix.residual_m);
    else f->SetFieldNull(f->GetFieldIndex("residual_m"));
    w.Add(f.get(), PointAt(enu, fix.p_in_enu));
  }
  w.Finish();
}

void WriteFootprintsGeoJson(const std::vector<FootprintRecord>& footprints, const LocalEnu& enu,
                            const std::string& path) {
  GeoJsonWriter w(path, "footprints");
  w.AddField("id", OFTInteger64);
  w.AddField("t_v_s", OFTReal);
  w.AddField("order", OFTInteger);
  w.AddField("map_id", OFTInteger);
  for (const FootprintRecord& fp : footprints) {
    if (fp.ring_in_enu.size() < 3) continue;
    auto* ring = new OGRLinearRing();
    for (const Eigen::Vector3d& p : fp.ring_in_enu) {
      const Geodetic g = enu.Reverse(p);
      ring->addPoint(g.lon_deg, g.lat_deg);
    }
    ring->closeRings();
    auto* polygon = new OGRPolygon();
    polygon->addRingDirectly(ring);
    OGRFeatureUniquePtr f = w.NewFeature();
    f->SetField("id", static_cast<GIntBig>(fp.id));
    f->SetField("t_v_s", fp.t_v_s);
    f->SetField("order", fp.order);
    f->SetField("map_id", fp.map_id);
    w.Add(f.get(), polygon);  // RFC7946=YES orients the ring counter-clockwise
  }
  w.Finish();
}

}  // namespace orthofuse
