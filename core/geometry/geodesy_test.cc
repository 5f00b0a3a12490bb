#include "core/geometry/geodesy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace orthofuse {
namespace {

// Points spread over the globe, including near both poles and on both sides of the
// antimeridian.
const std::vector<Geodetic> kPoints = {
    {27.082665, 112.780393, 0.0},  // phantom3-village origin
    {-33.8688, 151.2093, 55.0},    // Sydney
    {50.8225, -0.1372, 48.5},      // Brighton, UK
    {89.9999, 45.0, 120.0},        // near the north pole
    {-89.99, -120.0, 2800.0},      // near the south pole
    {0.0, 179.9999, 10.0},         // antimeridian, east side
    {-15.5, -179.9999, -30.0},     // antimeridian, west side
    {0.0, 0.0, 0.0},
};

double GroundDistanceM(const Geodetic& a, const Geodetic& b) {
  return (EcefFromGeodetic(a) - EcefFromGeodetic(b)).norm();
}

TEST(Geodesy, EcefKnownValues) {
  EXPECT_LT((EcefFromGeodetic({0, 0, 0}) - Eigen::Vector3d(6378137.0, 0, 0)).norm(), 1e-6);
  // Semi-minor axis b = a (1 - f), f = 1 / 298.257223563.
  const double b = 6378137.0 * (1.0 - 1.0 / 298.257223563);
  EXPECT_LT((EcefFromGeodetic({90, 0, 0}) - Eigen::Vector3d(0, 0, b)).norm(), 1e-6);
  EXPECT_LT((EcefFromGeodetic({0, 90, 100}) - Eigen::Vector3d(0, 6378237.0, 0)).norm(), 1e-6);
}

TEST(Geodesy, EcefRoundTrip) {
  for (const Geodetic& g : kPoints) {
    const Geodetic back = GeodeticFromEcef(EcefFromGeodetic(g));
    EXPECT_LT(GroundDistanceM(g, back), 1e-3) << g.lat_deg << " " << g.lon_deg;
    EXPECT_NEAR(back.alt_m, g.alt_m, 1e-3);
  }
}

TEST(Geodesy, EnuRoundTripAndAxes) {
  for (const Geodetic& origin : kPoints) {
    const LocalEnu enu(origin);
    EXPECT_LT(enu.Forward(origin).norm(), 1e-6);
    for (const Eigen::Vector3d& p :
         {Eigen::Vector3d(1500, -800, 120), Eigen::Vector3d(-20000, 35000, -50)}) {
      const Geodetic g = enu.Reverse(p);
      EXPECT_LT((enu.Forward(g) - p).norm(), 1e-3);
      EXPECT_LT(GroundDistanceM(enu.Reverse(enu.Forward(g)), g), 1e-3);
    }
  }
  // Axes: x east, y north, z up.
  const LocalEnu enu(kPoints[0]);
  const Eigen::Vector3d north = enu.Forward({kPoints[0].lat_deg + 0.001, kPoints[0].lon_deg, 0});
  const Eigen::Vector3d east = enu.Forward({kPoints[0].lat_deg, kPoints[0].lon_deg + 0.001, 0});
  const Eigen::Vector3d up = enu.Forward({kPoints[0].lat_deg, kPoints[0].lon_deg, 10});
  EXPECT_GT(north.y(), 110.0);
  EXPECT_LT(std::abs(north.x()), 1e-6);
  EXPECT_GT(east.x(), 99.0);
  EXPECT_LT(std::abs(east.y()), 0.01);
  EXPECT_NEAR(up.z(), 10.0, 1e-6);
  EXPECT_LT(up.head<2>().norm(), 1e-6);
}

TEST(Geodesy, EnuRotationMatchesForward) {
  const Geodetic origin = kPoints[2];
  const LocalEnu enu(origin);
  const Eigen::Vector3d p_in_ecef = EcefFromGeodetic(origin) + Eigen::Vector3d(30, -40, 50);
  const Eigen::Vector3d expected = enu.Forward(GeodeticFromEcef(p_in_ecef));
  EXPECT_LT((enu.EnuFromEcefRotation() * Eigen::Vector3d(30, -40, 50) - expected).norm(), 1e-6);
}

struct UtmCase {
  const char* what;
  double lat_deg, lon_deg;
  int zone;
  bool north;
  int epsg;
  double easting_m, northing_m;  // from PROJ (gdaltransform, GDAL 3.6.2), independent
};

const UtmCase kUtmCases[] = {
    {"phantom3-village", 27.082665, 112.780393, 49, true, 32649, 676529.429988, 2996840.158513},
    {"Sydney", -33.8688, 151.2093, 56, false, 32756, 334368.633648, 6250948.345385},
    {"Brighton UK", 50.8225, -0.1372, 30, true, 32630, 701630.132495, 5633992.828631},
    // Norway exception: standard zone 31 at 5.3 E, but 32V covers 3..12 E there.
    {"Bergen", 60.3913, 5.3221, 32, true, 32632, 297353.932729, 6700648.345232},
    // Svalbard exception: 32X does not exist; 33X covers 9..21 E.
    {"Ny-Alesund", 78.9250, 11.9300, 33, true, 32633, 434194.652463, 8763334.008107},
    {"south of 80 S", -85.0, 30.0, 0, false, 32761, 2277728.695691, 2481040.211657},
    {"north of 84 N", 86.0, -40.0, 0, true, 32661, 1714429.758234, 1659670.638438},
};

TEST(Geodesy, UtmZoneHemisphereEpsgAndCoordinates) {
  for (const UtmCase& c : kUtmCases) {
    SCOPED_TRACE(c.what);
    const UtmProjection utm = UtmProjection::ForFirstFix(c.lat_deg, c.lon_deg);
    EXPECT_EQ(utm.zone(), c.zone);
    EXPECT_EQ(utm.north(), c.north);
    EXPECT_EQ(utm.epsg(), c.epsg);
    const Eigen::Vector2d en = utm.Forward(c.lat_deg, c.lon_deg);
    EXPECT_NEAR(en.x(), c.easting_m, 1e-3);
    EXPECT_NEAR(en.y(), c.northing_m, 1e-3);
    const LatLon back = utm.Reverse(en.x(), en.y());
    EXPECT_LT(GroundDistanceM({back.lat_deg, back.lon_deg, 0}, {c.lat_deg, c.lon_deg, 0}), 1e-3);
    const UtmProjection same = UtmProjection::FromEpsg(c.epsg);
    EXPECT_EQ(same.zone(), c.zone);
    EXPECT_EQ(same.north(), c.north);
  }
}

TEST(Geodesy, UtmNames) {
  EXPECT_EQ(UtmProjection(49, true).Name(), "UTM zone 49N (EPSG:32649)");
  EXPECT_EQ(UtmProjection(56, false).Name(), "UTM zone 56S (EPSG:32756)");
  EXPECT_EQ(UtmProjection(0, false).Name(), "UPS south (EPSG:32761)");
  EXPECT_TRUE(UtmProjection(0, true).is_ups());
}

TEST(Geodesy, ZoneIsKeptAcrossZoneBorders) {
  const UtmProjection utm = UtmProjection::ForFirstFix(27.082665, 112.780393);  // 49N
  ASSERT_EQ(utm.zone(), 49);
  // 114.3 E is in zone 50; the session keeps 49 (PROJ: EPSG:32649 of this point).
  const Eigen::Vector2d en = utm.Forward(27.1, 114.3);
  EXPECT_NEAR(en.x(), 827226.576903, 1e-3);
  EXPECT_NEAR(en.y(), 3001807.150923, 1e-3);
  EXPECT_EQ(UtmProjection::ForFirstFix(27.1, 114.3).zone(), 50);
  // Continuous across the border at 114 E: 10 m apart on the ground, ~10 m apart in 49N.
  const Eigen::Vector2d west = utm.Forward(27.1, 114.0 - 0.00005);
  const Eigen::Vector2d east = utm.Forward(27.1, 114.0 + 0.00005);
  double k = 0.0, gamma = 0.0;
  ASSERT_TRUE(utm.ScaleAndConvergence({27.1, 114.0}, &k, &gamma));
  const double ground_m = GroundDistanceM({27.1, 114.0 - 0.00005, 0}, {27.1, 114.0 + 0.00005, 0});
  EXPECT_NEAR((east - west).norm(), ground_m * k, 1e-3);
  // Across the equator a northern session keeps its false northing: negative northings.
  const Eigen::Vector2d south = utm.Forward(-0.01, 112.78);
  EXPECT_NEAR(south.x(), 698101.514813, 1e-3);
  EXPECT_NEAR(south.y(), -1105.837665, 1e-3);
  const LatLon back = utm.Reverse(south.x(), south.y());
  EXPECT_NEAR(back.lat_deg, -0.01, 1e-9);
  EXPECT_NEAR(back.lon_deg, 112.78, 1e-9);
  // Across the antimeridian, zone 1 keeps going west into "zone 60".
  const UtmProjection z1 = UtmProjection::ForFirstFix(0.01, -179.99);
  EXPECT_EQ(z1.epsg(), 32601);
  EXPECT_NEAR(z1.Forward(0.01, -179.99).x(), 167135.730021, 1e-3);
  EXPECT_LT(z1.Forward(0.01, 179.99).x(), 167135.730021 - 2000.0);
}

TEST(Geodesy, UtmScaleAndConvergence) {
  const UtmProjection utm(49, true);
  double k = 0.0, gamma = 0.0;
  ASSERT_TRUE(utm.ScaleAndConvergence({27.0, 111.0}, &k, &gamma));  // central meridian
  EXPECT_NEAR(k, 0.9996, 1e-9);
  EXPECT_NEAR(gamma, 0.0, 1e-9);
}

TEST(Geodesy, OutOfRangeIsReportedNotThrownByTry) {
  const UtmProjection utm(49, true);
  Eigen::Vector2d en(-1, -1);
  EXPECT_FALSE(utm.TryForward({27.0, -60.0}, &en));  // the other side of the earth
  EXPECT_FALSE(utm.TryForward({NAN, 112.0}, &en));
  EXPECT_EQ(en, Eigen::Vector2d(-1, -1));
  EXPECT_THROW(utm.Forward(27.0, -60.0), std::out_of_range);
  LatLon p;
  EXPECT_FALSE(utm.TryReverse(Eigen::Vector2d(5e6, 3e6), &p));
  EXPECT_THROW(UtmProjection::ForFirstFix(91.0, 0.0), std::invalid_argument);
  EXPECT_THROW(UtmProjection(61, true), std::invalid_argument);
}

TEST(Geodesy, FromEpsgRejectsOtherCodes) {
  for (int bad : {4326, 3857, 32600, 32662, 32700, 32762, 25832, 0, -1}) {
    try {
      UtmProjection::FromEpsg(bad);
      ADD_FAILURE() << "EPSG:" << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("EPSG:" + std::to_string(bad) + " is not a WGS84 UTM/UPS code"),
                std::string::npos)
          << what;
    }
  }
  EXPECT_EQ(UtmProjection::FromEpsg(32601).zone(), 1);
  EXPECT_EQ(UtmProjection::FromEpsg(32760).zone(), 60);
  EXPECT_FALSE(UtmProjection::FromEpsg(32760).north());
}

TEST(Geodesy, WebMercatorAndFactory) {
  const auto merc = MapProjectionFromEpsg(3857);
  EXPECT_EQ(merc->epsg(), 3857);
  const Eigen::Vector2d en = merc->Forward(27.082665, 112.780393);
  EXPECT_NEAR(en.x(), 12554655.920225, 1e-3);  // PROJ, EPSG:3857
  EXPECT_NEAR(en.y(), 3133803.450088, 1e-3);
  const LatLon back = merc->Reverse(en.x(), en.y());
  EXPECT_NEAR(back.lat_deg, 27.082665, 1e-10);
  EXPECT_NEAR(back.lon_deg, 112.780393, 1e-10);
  Eigen::Vector2d unused;
  EXPECT_FALSE(merc->TryForward({86.0, 0.0}, &unused));
  EXPECT_EQ(MapProjectionFromEpsg(32756)->Name(), "UTM zone 56S (EPSG:32756)");
  EXPECT_THROW(MapProjectionFromEpsg(4326), std::invalid_argument);
}

TEST(DjiGimbal, NadirLevelAndHeadingsGiveTheExpectedCameraAxes) {
  auto axes = [](double yaw, double pitch, double roll) {
    return EnuFromCameraDjiGimbal(Eigen::Vector3d(yaw, pitch, roll)).toRotationMatrix();
  };
  // Nadir, heading north: optical axis down, image right east, image down south.
  Eigen::Matrix3d r = axes(0, -90, 0);
  EXPECT_TRUE(r.col(2).isApprox(Eigen::Vector3d(0, 0, -1), 1e-12));
  EXPECT_TRUE(r.col(0).isApprox(Eigen::Vector3d(1, 0, 0), 1e-12));
  EXPECT_TRUE(r.col(1).isApprox(Eigen::Vector3d(0, -1, 0), 1e-12));
  // Nadir, heading east (yaw 90, clockwise from north): image top east, image right south.
  r = axes(90, -90, 0);
  EXPECT_TRUE(r.col(1).isApprox(Eigen::Vector3d(-1, 0, 0), 1e-12));
  EXPECT_TRUE(r.col(0).isApprox(Eigen::Vector3d(0, -1, 0), 1e-12));
  // Level, heading north: looking north, image down is down.
  r = axes(0, 0, 0);
  EXPECT_TRUE(r.col(2).isApprox(Eigen::Vector3d(0, 1, 0), 1e-12));
  EXPECT_TRUE(r.col(1).isApprox(Eigen::Vector3d(0, 0, -1), 1e-12));
  // Pitched 30 degrees down from level, heading north: the axis dips below the horizon.
  r = axes(0, -30, 0);
  EXPECT_NEAR(r.col(2).z(), -0.5, 1e-12);
  EXPECT_NEAR(r.col(2).y(), std::sqrt(3.0) / 2, 1e-12);
}

}  // namespace
}  // namespace orthofuse
