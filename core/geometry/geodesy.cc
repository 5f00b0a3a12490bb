#include "core/geometry/geodesy.h"

#include <GeographicLib/Geocentric.hpp>
#include <GeographicLib/UTMUPS.hpp>

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace orthofuse {
namespace {

using GeographicLib::UTMUPS;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr double kWebMercatorRadiusM = 6378137.0;
constexpr double kWebMercatorMaxLatDeg = 85.051128779806592;

std::string PointString(double a, double b) {
  std::ostringstream s;
  s.precision(12);
  s << "(" << a << ", " << b << ")";
  return s.str();
}

}  // namespace

Eigen::Vector3d EcefFromGeodetic(const Geodetic& geodetic) {
  Eigen::Vector3d p;
  GeographicLib::Geocentric::WGS84().Forward(geodetic.lat_deg, geodetic.lon_deg, geodetic.alt_m,
                                             p.x(), p.y(), p.z());
  return p;
}

Geodetic GeodeticFromEcef(const Eigen::Vector3d& p_in_ecef) {
  Geodetic g;
  GeographicLib::Geocentric::WGS84().Reverse(p_in_ecef.x(), p_in_ecef.y(), p_in_ecef.z(), g.lat_deg,
                                             g.lon_deg, g.alt_m);
  return g;
}

LocalEnu::LocalEnu(const Geodetic& origin)
    : origin_(origin),
      local_(origin.lat_deg, origin.lon_deg, origin.alt_m, GeographicLib::Geocentric::WGS84()) {}

Eigen::Vector3d LocalEnu::Forward(const Geodetic& geodetic) const {
  Eigen::Vector3d p;
  local_.Forward(geodetic.lat_deg, geodetic.lon_deg, geodetic.alt_m, p.x(), p.y(), p.z());
  return p;
}

Geodetic LocalEnu::Reverse(const Eigen::Vector3d& p_in_enu) const {
  Geodetic g;
  local_.Reverse(p_in_enu.x(), p_in_enu.y(), p_in_enu.z(), g.lat_deg, g.lon_deg, g.alt_m);
  return g;
}

Eigen::Matrix3d LocalEnu::EnuFromEcefRotation() const {
  const double phi = local_.LatitudeOrigin() * kDegToRad;
  const double lam = local_.LongitudeOrigin() * kDegToRad;
  const double sp = std::sin(phi), cp = std::cos(phi), sl = std::sin(lam), cl = std::cos(lam);
  Eigen::Matrix3d r;
  r << -sl, cl, 0.0,           // east
      -sp * cl, -sp * sl, cp,  // north
      cp * cl, cp * sl, sp;    // up
  return r;
}

Eigen::Vector2d MapProjection::Forward(double lat_deg, double lon_deg) const {
  Eigen::Vector2d en;
  if (!TryForward(LatLon{lat_deg, lon_deg}, &en)) {
    throw std::out_of_range("lat/lon " + PointString(lat_deg, lon_deg) + " is outside " + Name());
  }
  return en;
}

LatLon MapProjection::Reverse(double easting_m, double northing_m) const {
  LatLon p;
  if (!TryReverse(Eigen::Vector2d(easting_m, northing_m), &p)) {
    throw std::out_of_range("easting/northing " + PointString(easting_m, northing_m) +
                            " m is outside " + Name());
  }
  return p;
}

UtmProjection::UtmProjection(int zone, bool north) : zone_(zone), north_(north) {
  if (zone < 0 || zone > 60) {
    throw std::invalid_argument("UTM zone must be 1..60 (or 0 for UPS), got " +
                                std::to_string(zone));
  }
}

UtmProjection UtmProjection::ForFirstFix(double lat_deg, double lon_deg) {
  if (!std::isfinite(lat_deg) || !std::isfinite(lon_deg) || std::abs(lat_deg) > 90.0) {
    throw std::invalid_argument("no UTM/UPS zone for lat/lon " + PointString(lat_deg, lon_deg));
  }
  return UtmProjection(UTMUPS::StandardZone(lat_deg, lon_deg), lat_deg >= 0.0);
}

UtmProjection UtmProjection::FromEpsg(int epsg) {
  int zone = UTMUPS::INVALID;
  bool north = true;
  UTMUPS::DecodeEPSG(epsg, zone, north);
  if (zone == UTMUPS::INVALID) {
    throw std::invalid_argument(
        "EPSG:" + std::to_string(epsg) +
        " is not a WGS84 UTM/UPS code; expected 32601..32660 (UTM north), 32701..32760 "
        "(UTM south), 32661 (UPS north) or 32761 (UPS south)");
  }
  return UtmProjection(zone, north);
}

int UtmProjection::epsg() const { return UTMUPS::EncodeEPSG(zone_, north_); }

std::string UtmProjection::Name() const {
  const std::string hemi = north_ ? "N" : "S";
  const std::string code = " (EPSG:" + std::to_string(epsg()) + ")";
  if (zone_ == 0) return "UPS " + std::string(north_ ? "north" : "south") + code;
  return "UTM zone " + std::to_string(zone_) + hemi + code;
}

bool UtmProjection::ScaleAndConvergence(const LatLon& p, double* scale,
                                        double* convergence_deg) const {
  if (!std::isfinite(p.lat_deg) || !std::isfinite(p.lon_deg)) return false;
  try {
    int zone = 0;
    bool northp = true;
    double x = 0.0, y = 0.0, gamma = 0.0, k = 0.0;
    UTMUPS::Forward(p.lat_deg, p.lon_deg, zone, northp, x, y, gamma, k, zone_);
    *scale = k;
    *convergence_deg = gamma;
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

bool UtmProjection::TryForward(const LatLon& p, Eigen::Vector2d* en_m) const {
  if (!std::isfinite(p.lat_deg) || !std::isfinite(p.lon_deg)) return false;
  try {
    int zone = 0;
    bool northp = true;
    double x = 0.0, y = 0.0;
    // setzone = zone_: project into the session's zone even outside its standard extent.
    UTMUPS::Forward(p.lat_deg, p.lon_deg, zone, northp, x, y, zone_);
    if (northp != north_) UTMUPS::Transfer(zone, northp, x, y, zone_, north_, x, y, zone);
    *en_m = Eigen::Vector2d(x, y);
    return true;
  } catch (const std::exception&) {  // GeographicLib::GeographicErr: out of range
    return false;
  }
}

bool UtmProjection::TryReverse(const Eigen::Vector2d& en_m, LatLon* p) const {
  if (!en_m.allFinite()) return false;
  try {
    double lat = 0.0, lon = 0.0;
    UTMUPS::Reverse(zone_, north_, en_m.x(), en_m.y(), lat, lon);
    *p = LatLon{lat, lon};
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

bool WebMercatorProjection::TryForward(const LatLon& p, Eigen::Vector2d* en_m) const {
  if (!(std::abs(p.lat_deg) <= kWebMercatorMaxLatDeg) || !(std::abs(p.lon_deg) <= 180.0)) {
    return false;
  }
  const double phi = p.lat_deg * kDegToRad;
  *en_m = Eigen::Vector2d(kWebMercatorRadiusM * p.lon_deg * kDegToRad,
                          kWebMercatorRadiusM * std::log(std::tan(0.25 * kPi + 0.5 * phi)));
  return true;
}

bool WebMercatorProjection::TryReverse(const Eigen::Vector2d& en_m, LatLon* p) const {
  if (!en_m.allFinite()) return false;
  const double lon = en_m.x() / kWebMercatorRadiusM / kDegToRad;
  if (std::abs(lon) > 180.0 + 1e-9) return false;
  const double lat =
      (2.0 * std::atan(std::exp(en_m.y() / kWebMercatorRadiusM)) - 0.5 * kPi) / kDegToRad;
  if (std::abs(lat) > kWebMercatorMaxLatDeg + 1e-9) return false;
  *p = LatLon{lat, lon};
  return true;
}

std::unique_ptr<MapProjection> MapProjectionFromEpsg(int epsg) {
  if (epsg == 3857) return std::make_unique<WebMercatorProjection>();
  try {
    return std::make_unique<UtmProjection>(UtmProjection::FromEpsg(epsg));
  } catch (const std::invalid_argument&) {
    throw std::invalid_argument(
        "EPSG:" + std::to_string(epsg) +
        " is not a supported map CRS; expected a WGS84 UTM/UPS code (326zz, 327zz, 32661, "
        "32761) or 3857 (Web Mercator)");
  }
}

Eigen::Quaterniond EnuFromCameraDjiGimbal(const Eigen::Vector3d& ypr_deg) {
  const double d = M_PI / 180.0;
  const Eigen::Matrix3d ned_from_gimbal = (Eigen::AngleAxisd(ypr_deg.x() * d, Eigen::Vector3d::UnitZ()) *
                                           Eigen::AngleAxisd(ypr_deg.y() * d, Eigen::Vector3d::UnitY()) *
                                           Eigen::AngleAxisd(ypr_deg.z() * d, Eigen::Vector3d::UnitX()))
                                              .toRotationMatrix();
  // Gimbal axes: x forward (the optical axis), y right, z down. Camera: x right, y down, z forward.
  Eigen::Matrix3d gimbal_from_cam;
  gimbal_from_cam << 0, 0, 1,  //
      1, 0, 0,                 //
      0, 1, 0;
  Eigen::Matrix3d enu_from_ned;
  enu_from_ned << 0, 1, 0,  //
      1, 0, 0,              //
      0, 0, -1;
  return Eigen::Quaterniond(enu_from_ned * ned_from_gimbal * gimbal_from_cam).normalized();
}

}  // namespace orthofuse
