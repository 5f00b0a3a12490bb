#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <GeographicLib/LocalCartesian.hpp>

#include <memory>
#include <string>

namespace orthofuse {

// Geodesy on WGS84 through GeographicLib. Frames used across orthofuse:
//   ECEF   earth-centred, earth-fixed, metres (x through lat 0 / lon 0, z through the north
//          pole).
//   ENU    local tangent plane at an origin (GeographicLib::LocalCartesian): x east,
//          y north, z up, metres. The georeference maps SLAM's local frame into this one.
//   map    a projected CRS for the tiles, identified by its EPSG code: UTM/UPS (the zone of
//          the first fix, kept for the whole session) or Web Mercator (EPSG:3857).
// Everything here is a pure function of its inputs or an immutable object: thread-safe.

// A geodetic position: WGS84 latitude and longitude in degrees (north, east positive) and
// height above the WGS84 ellipsoid in metres (not above mean sea level).
struct Geodetic {
  double lat_deg = 0.0;
  double lon_deg = 0.0;
  double alt_m = 0.0;
};

// Latitude/longitude in degrees, WGS84, when no height is involved.
struct LatLon {
  double lat_deg = 0.0;
  double lon_deg = 0.0;
};

// p_in_ecef (metres) of a geodetic position.
Eigen::Vector3d EcefFromGeodetic(const Geodetic& geodetic);
// The geodetic position of p_in_ecef (metres); longitude in [-180, 180].
Geodetic GeodeticFromEcef(const Eigen::Vector3d& p_in_ecef);

// The ENU frame at a fixed origin (x east, y north, z up, metres).
//
//   LocalEnu enu(Geodetic{27.082665, 112.780393, 0.0});
//   Eigen::Vector3d p_in_enu = enu.Forward(fix);
//   Geodetic back = enu.Reverse(p_in_enu);
class LocalEnu {
 public:
  explicit LocalEnu(const Geodetic& origin);

  // p_in_enu (metres) of a geodetic position. Exact (via ECEF) at any distance.
  Eigen::Vector3d Forward(const Geodetic& geodetic) const;
  // The geodetic position of p_in_enu (metres).
  Geodetic Reverse(const Eigen::Vector3d& p_in_enu) const;
  // The rotation taking ECEF directions into ENU at the origin (enu_from_ecef), e.g. for
  // velocities: v_in_enu = EnuFromEcefRotation() * v_in_ecef.
  Eigen::Matrix3d EnuFromEcefRotation() const;

  const Geodetic& origin() const { return origin_; }

 private:
  Geodetic origin_;
  GeographicLib::LocalCartesian local_;
};

// A map projection identified by its EPSG code: geographic <-> (easting, northing) metres.
// Implementations are immutable and thread-safe.
class MapProjection {
 public:
  virtual ~MapProjection() = default;

  // The EPSG code of the projected CRS (e.g. 32649 for UTM 49N, 3857 for Web Mercator).
  virtual int epsg() const = 0;
  // Human-readable name, e.g. "UTM zone 49N (EPSG:32649)".
  virtual std::string Name() const = 0;
  // (easting, northing) in metres; false, leaving *en_m untouched, when the point is
  // outside the projection's valid range (never throws; safe inside stage threads).
  virtual bool TryForward(const LatLon& p, Eigen::Vector2d* en_m) const = 0;
  // Geographic position of (easting, northing) metres; false outside the valid range.
  virtual bool TryReverse(const Eigen::Vector2d& en_m, LatLon* p) const = 0;

  // As TryForward / TryReverse, but throw std::out_of_range naming the point.
  Eigen::Vector2d Forward(double lat_deg, double lon_deg) const;
  LatLon Reverse(double easting_m, double northing_m) const;
};

// UTM (zones 1..60) or UPS (zone 0) on WGS84, in one fixed zone and hemisphere.
//
// A session picks the zone from its first fix and keeps it: points in a neighbouring zone
// are projected into the session's zone (GeographicLib's transverse Mercator stays exact
// far outside the zone), and points across the equator keep the session's hemisphere and
// false northing (a "north" session gets negative northings south of the equator), so the
// tile grid never jumps. Range limits are GeographicLib's: UTM eastings in [0, 1000] km,
// northings in [-9100, 9600] km (north) or [900, 19600] km (south); UPS [1200, 2800] km
// (north) or [700, 3300] km (south) — wider than any single flight.
//
//   UtmProjection map = UtmProjection::ForFirstFix(27.082665, 112.780393);  // 49N, 32649
//   Eigen::Vector2d en = map.Forward(lat, lon);
class UtmProjection final : public MapProjection {
 public:
  // zone in 1..60 (UTM) or 0 (UPS); north = northern hemisphere. Throws
  // std::invalid_argument for a zone outside 0..60.
  UtmProjection(int zone, bool north);

  // The standard zone of the point (GeographicLib::UTMUPS::StandardZone: the Norway and
  // Svalbard exceptions included, UPS north of 84 N and south of 80 S) and its hemisphere
  // (north when lat >= 0). Throws std::invalid_argument when lat is not in [-90, 90] or a
  // value is not finite.
  static UtmProjection ForFirstFix(double lat_deg, double lon_deg);
  // From an EPSG code: 326zz (UTM zz north), 327zz (UTM zz south), 32661 (UPS north),
  // 32761 (UPS south). Throws std::invalid_argument naming the code otherwise.
  static UtmProjection FromEpsg(int epsg);

  int zone() const { return zone_; }  // 1..60, 0 for UPS
  bool north() const { return north_; }
  bool is_ups() const { return zone_ == 0; }
  int epsg() const override;
  std::string Name() const override;
  bool TryForward(const LatLon& p, Eigen::Vector2d* en_m) const override;
  bool TryReverse(const Eigen::Vector2d& en_m, LatLon* p) const override;
  // Point scale factor k and meridian convergence (degrees) at `p`; 1 / k converts map
  // metres to ground metres. False outside the valid range.
  bool ScaleAndConvergence(const LatLon& p, double* scale, double* convergence_deg) const;

 private:
  int zone_;
  bool north_;
};

// Spherical Web Mercator (EPSG:3857) on a = 6378137 m, as used by XYZ web tiles. Valid for
// |lat| <= 85.051129 degrees.
class WebMercatorProjection final : public MapProjection {
 public:
  int epsg() const override { return 3857; }
  std::string Name() const override { return "Web Mercator (EPSG:3857)"; }
  bool TryForward(const LatLon& p, Eigen::Vector2d* en_m) const override;
  bool TryReverse(const Eigen::Vector2d& en_m, LatLon* p) const override;
};

// The projection for a configured EPSG code: UTM/UPS codes as UtmProjection::FromEpsg, or
// 3857. Throws std::invalid_argument naming the code and the accepted ones otherwise.
std::unique_ptr<MapProjection> MapProjectionFromEpsg(int epsg);

// The camera's orientation (enu_from_cam; camera x right, y down, z along the optical axis)
// from a DJI gimbal attitude: yaw clockwise from north, pitch up positive (-90 = nadir), roll
// right positive, degrees, applied z-y-x in north-east-down. In a local ENU frame near the
// fix this ignores meridian convergence (< 0.01 degrees per km at mid latitudes).
Eigen::Quaterniond EnuFromCameraDjiGimbal(const Eigen::Vector3d& yaw_pitch_roll_deg);

}  // namespace orthofuse
