// Track alignment: circular curves, clothoid spirals, cant and grade against closed forms.
#include <gtest/gtest.h>

#include <cmath>

#include "scenes/TrackAlignment.hpp"

namespace scanbench {
namespace {

TrackAlignmentOptions oneCurve(double radius_m, double superelevation_mm = 0.0, double grade = 0.0) {
  TrackAlignmentOptions o;
  o.curves.push_back({5.0, 20.0, 30.0, radius_m, superelevation_mm});
  o.grade_percent = grade;
  return o;
}

TEST(TrackAlignment, DefaultIsTheIdentity) {
  const TrackAlignment a;
  EXPECT_TRUE(a.identity());
  const Eigen::Vector3d p(3.2, -0.7, 0.18);
  EXPECT_EQ(a.toWorld(p), p);
  EXPECT_EQ(a.station(p), 3.2);
  EXPECT_TRUE(TrackAlignment(TrackAlignmentOptions{}, 50.0).identity());
}

TEST(TrackAlignment, CircularBodyLiesOnItsCircle) {
  for (double radius : {60.0, -150.0}) {
    const TrackAlignment a(oneCurve(radius), 100.0);
    // Centre of the body's circle from the frame at its middle: R along the horizontal left.
    const Eigen::Isometry3d T = a.T_world_track(5.0 + 20.0 + 15.0);
    const Eigen::Vector3d centre = T.translation() + radius * T.linear().col(1);
    for (double s = 25.0; s <= 55.0; s += 1.5)
      EXPECT_NEAR((a.toWorld({s, 0, 0}) - centre).norm(), std::abs(radius), 1e-6) << "station " << s;
    EXPECT_NEAR(a.curvature(40.0), 1.0 / radius, 1e-12);
    EXPECT_NEAR(a.curvature(15.0), 0.5 / radius, 1e-12);  // halfway along the spiral
    // Heading turned by (spiral + body) / R after the curve; tangent again beyond it.
    EXPECT_NEAR(a.heading(80.0), (20.0 + 30.0) / radius, 1e-12);
    EXPECT_NEAR(a.curvature(90.0), 0.0, 0.0);
  }
}

TEST(TrackAlignment, SpiralIsAClothoid) {
  // Clothoid with A^2 = R L at its end s = L (series: x = L - L^5/(40 A^4) + L^9/(3456 A^8),
  // y = L^3/(6 A^2) - L^7/(336 A^6) + L^11/(42240 A^10)), from the tangent point.
  const double R = 50.0, L = 20.0, A2 = R * L;
  const TrackAlignment a(oneCurve(R), 100.0);
  const Eigen::Vector3d p = a.toWorld({5.0 + L, 0, 0}) - a.toWorld({5.0, 0, 0});
  EXPECT_NEAR(p.x(), L - std::pow(L, 5) / (40 * A2 * A2) + std::pow(L, 9) / (3456 * std::pow(A2, 4)), 1e-6);
  EXPECT_NEAR(p.y(), std::pow(L, 3) / (6 * A2) - std::pow(L, 7) / (336 * std::pow(A2, 3)) +
                         std::pow(L, 11) / (42240 * std::pow(A2, 5)), 1e-6);
}

TEST(TrackAlignment, CantRaisesTheOuterRailAndGradeRaisesTheTrack) {
  const double e_mm = 100.0, grade = 2.0;
  const TrackAlignment left(oneCurve(200.0, e_mm, grade), 100.0);
  const double s = 40.0;  // in the body
  const double half = left.options().cant_base_m / 2;
  const Eigen::Vector3d l = left.toWorld({s, half, 0}), r = left.toWorld({s, -half, 0});
  // A left-hand curve's outer rail is the right one. Cant is measured square to the tangent, so
  // on a grade the rails' difference in height is e cos(pitch).
  EXPECT_NEAR(r.z() - l.z(), e_mm * 1e-3 * std::cos(std::atan(grade / 100)), 1e-9);
  EXPECT_NEAR(left.toWorld({s, 0, 0}).z(), s * std::sin(std::atan(grade / 100)), 1e-9);
  EXPECT_NEAR(left.cantAngle(15.0), std::asin(0.5 * e_mm * 1e-3 / (2 * half)), 1e-12);  // ramps
  const TrackAlignment right(oneCurve(-200.0, e_mm), 100.0);
  EXPECT_NEAR(right.toWorld({s, half, 0}).z() - right.toWorld({s, -half, 0}).z(), e_mm * 1e-3, 1e-9);
  // Stations are arc length along the graded centreline.
  const double ds = 0.5;
  EXPECT_NEAR((left.toWorld({s + ds, 0, 0}) - left.toWorld({s, 0, 0})).norm(), ds, 1e-5);
}

TEST(TrackAlignment, StationInvertsTheMap) {
  const TrackAlignment a(oneCurve(40.0, 80.0, -1.5), 120.0);
  for (double s : {-3.0, 0.0, 7.3, 24.9, 41.0, 60.2, 119.5})
    for (double y : {-0.9, 0.0, 1.2}) EXPECT_NEAR(a.station(a.toWorld({s, y, 0.2})), s, 1e-6);
}

TEST(TrackAlignment, RejectsImpossibleCurves) {
  std::string error;
  TrackAlignmentOptions o = oneCurve(5.0);
  EXPECT_FALSE(o.IsValid(100.0, &error));
  EXPECT_NE(error.find("radius"), std::string::npos);
  o = oneCurve(100.0);
  o.curves.push_back({40.0, 5.0, 5.0, 100.0, 0.0});  // overlaps the first
  EXPECT_FALSE(o.IsValid(100.0, &error));
  EXPECT_NE(error.find("previous curve"), std::string::npos);
  o = oneCurve(100.0);
  EXPECT_FALSE(o.IsValid(60.0, &error));  // ends at 75 m
  o.curves[0].spiral_m = 0.0;
  o.curves[0].superelevation_mm = 50.0;
  EXPECT_FALSE(o.IsValid(100.0, &error));
  EXPECT_THROW(TrackAlignment(oneCurve(5.0), 100.0), std::invalid_argument);
}

}  // namespace
}  // namespace scanbench
