// The peer methods (PCL ICP, GICP, NDT and the thesis pipeline) recover a known rig motion on
// rendered Kinect frames; the pose graph pulls a drifted chain back onto the truth.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cstdio>
#include <sstream>

#include "TestWorlds.hpp"
#include "core/ColorRegistration.hpp"
#include "core/FrameSource.hpp"
#include "core/PeerRegistration.hpp"
#include "core/PoseGraph.hpp"
#include "scenes/MeshShapes.hpp"

namespace scanbench {
namespace {

double translationError(const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth) {
  return (truth.inverse() * estimate).translation().norm();
}
double rotationError(const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth) {
  return Eigen::AngleAxisd((truth.inverse() * estimate).rotation()).angle();
}

class PeerRegistrationTest : public testing::TinyTrackSuite {
 protected:
  /// A rig view with its color registered to depth, as the dataset reader gives it.
  RigView view(const Eigen::Isometry3d& T_world_cart, int index) {
    const RigCalibration rig = testing::railRig(*world_);
    RigFrame f = testing::renderRig(*world_, *caster_, sensor_, rig, T_world_cart, index);
    const KinectColorOptions& co = sensor_.options().color;
    for (Frame& fr : f.frames) {
      const Eigen::Isometry3d T_world_cam = T_world_cart * rig.cameras[fr.camera].T_cart_cam;
      fr.color = sensor_.renderColor(*caster_, *world_, T_world_cam, T_world_cam, 5, index * 8 + fr.camera);
      fr.bgr = registerColorToDepth(fr.depth_m, rig.cameras[fr.camera].intrinsics, fr.color,
                                    ColorCameraCalibration{co.intrinsics, co.T_depth_color()});
    }
    return makeRigView(f, rig, {});
  }
  /// The rail rig at two poses over a bare floor 15 cm below the railhead (nothing else); with
  /// `texture`, the floor has a concrete's albedo texture and the views carry registered color.
  std::pair<RigView, RigView> floorViews(const Eigen::Isometry3d& T_a, const Eigen::Isometry3d& T_b,
                                         bool texture = false) {
    World flat;
    flat.materials = {Material{"floor", {0.5f, 0.5f, 0.5f}, 0.5f, texture ? 0.35f : 0.0f}};
    Eigen::Isometry3d T_floor = Eigen::Isometry3d::Identity();
    T_floor.translate(Eigen::Vector3d(0, 0, world_->rail.rail_top_z_m - 0.15));
    addBox(flat.mesh, T_floor, {20.0, 10.0, 0.001}, 0);
    const RayCaster caster(flat.mesh);
    const RigCalibration rig = testing::railRig(*world_);
    const KinectColorOptions& co = sensor_.options().color;
    auto render = [&](const Eigen::Isometry3d& T, int k) {
      RigFrame f = testing::renderRig(flat, caster, sensor_, rig, T, k);
      if (texture) {
        for (Frame& fr : f.frames) {
          const Eigen::Isometry3d T_world_cam = T * rig.cameras[fr.camera].T_cart_cam;
          fr.color = sensor_.renderColor(caster, flat, T_world_cam, T_world_cam, 5, k * 8 + fr.camera);
          fr.bgr = registerColorToDepth(fr.depth_m, rig.cameras[fr.camera].intrinsics, fr.color,
                                        ColorCameraCalibration{co.intrinsics, co.T_depth_color()});
        }
      }
      return makeRigView(f, rig, {});
    };
    return {render(T_a, 0), render(T_b, 1)};
  }
};

TEST_F(PeerRegistrationTest, EveryPeerRecoversTheMotionFromAPerturbedStart) {
  const Eigen::Isometry3d T_a = testing::cartAt(*world_, 1.0);
  Eigen::Isometry3d T_b = testing::cartAt(*world_, 1.05);
  T_b.rotate(Eigen::AngleAxisd(0.002, Eigen::Vector3d(0.3, 1.0, 0.2).normalized()));
  const RigView a = view(T_a, 0), b = view(T_b, 1);
  Eigen::Isometry3d init = T_b;
  init.translation() += Eigen::Vector3d(0.005, 0.002, 0.0);
  init.rotate(Eigen::AngleAxisd(0.003, Eigen::Vector3d::UnitZ()));
  // Tolerances from NOTES.md's measurements of these libraries on such frames (PCL's
  // point-to-plane ICP is the least precise of them, about 1 mm).
  const std::vector<std::pair<RegistrationMethod, double>> cases = {
      {RegistrationMethod::kPclIcp, 2.5e-3},
      {RegistrationMethod::kPclGicp, 1.5e-3},
      {RegistrationMethod::kPclNdt, 1.5e-3},
      {RegistrationMethod::kThesis, 2.5e-3}};
  for (const auto& [method, tolerance] : cases) {
    PeerDiagnostics d;
    const RegistrationResult r = registerPeer(method, b, a, T_a, init, PeerOptions{}, IcpOptions{}, &d);
    const std::string name = registrationMethodName(method);
    EXPECT_TRUE(r.ok) << name << ": " << r.failure;
    EXPECT_TRUE(d.converged) << name;
    EXPECT_GT(d.source_points, 5000) << name;
    EXPECT_LT(translationError(r.T_map_cart, T_b), tolerance) << name;
    EXPECT_LT(rotationError(r.T_map_cart, T_b), 3e-3) << name;
    // The start was 5.4 mm off: each method moved the pose most of the way.
    EXPECT_LT(translationError(r.T_map_cart, T_b), 0.6 * translationError(init, T_b)) << name;
  }
}

TEST_F(PeerRegistrationTest, ThesisFeaturesFindTheMotionFromAStandstillGuess) {
  // The thesis's SIFT+RANSAC stage is its global initial guess: from "not moved" it finds the
  // 5 cm along the track that point-to-point ICP alone would stop short of.
  const Eigen::Isometry3d T_a = testing::cartAt(*world_, 1.0);
  const Eigen::Isometry3d T_b = testing::cartAt(*world_, 1.05);
  const RigView a = view(T_a, 0), b = view(T_b, 1);
  PeerDiagnostics d;
  const RegistrationResult r =
      registerPeer(RegistrationMethod::kThesis, b, a, T_a, T_a, PeerOptions{}, IcpOptions{}, &d);
  EXPECT_GE(d.feature_inliers, PeerOptions{}.min_feature_inliers);
  EXPECT_LE(d.feature_inliers, d.feature_matches);
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_LT(translationError(r.T_map_cart, T_b), 3e-3);
}

TEST_F(PeerRegistrationTest, EmptyOrDisjointInputIsAReportedFailure) {
  const Eigen::Isometry3d T_a = testing::cartAt(*world_, 0.5);
  const Eigen::Isometry3d T_far = testing::cartAt(*world_, 2.0);
  const RigView a = view(T_a, 0), far = view(T_far, 1);
  RigView empty = a;
  for (auto& c : empty.clouds) {
    std::fill(c.valid.begin(), c.valid.end(), 0);
    std::fill(c.has_normal.begin(), c.has_normal.end(), 0);
    std::fill(c.planar.begin(), c.planar.end(), 0);
  }
  for (const char* name : {"pcl_icp", "pcl_gicp", "pcl_ndt", "thesis"}) {
    const RegistrationMethod m = parseRegistrationMethod(name);
    const RegistrationResult e = registerPeer(m, empty, a, T_a, T_a, PeerOptions{}, IcpOptions{});
    EXPECT_FALSE(e.ok) << name;
    EXPECT_FALSE(e.failure.empty()) << name;
    PeerDiagnostics d;
    const RegistrationResult f = registerPeer(m, far, a, T_a, T_far, PeerOptions{}, IcpOptions{}, &d);
    EXPECT_FALSE(f.ok) << name;
    // The thesis's features: the chance consensus of a few matches between frames 1.5 m apart
    // (the rail and its ties look alike) is refused, and ICP starts from the prior.
    EXPECT_EQ(d.feature_inliers, 0) << name;
  }
  EXPECT_THROW(parseRegistrationMethod("icp"), std::invalid_argument);
}

TEST_F(PeerRegistrationTest, AFlatFloorIsDetectedAsDegenerate) {
  // Over a bare plane nothing fixes the motion along it (nor the turn about its normal): every
  // method's pose is flagged, not chained as if it were right.
  const Eigen::Isometry3d T_a = testing::cartAt(*world_, 1.0), T_b = testing::cartAt(*world_, 1.05);
  const auto [a, b] = floorViews(T_a, T_b);
  Eigen::Isometry3d init = T_b;
  init.translation().x() += 0.01;
  const RegistrationResult ours = registerToFrame(b, a, T_a, init, IcpOptions{});
  EXPECT_FALSE(ours.ok);
  EXPECT_NE(ours.failure.find("ill-conditioned"), std::string::npos) << ours.failure;
  EXPECT_GT(ours.inlier_ratio, 0.8);  // the surfaces do overlap: degenerate, not disjoint
  EXPECT_TRUE(ours.degenerate);
  const RegistrationResult icp =
      registerPeer(RegistrationMethod::kPclIcp, b, a, T_a, init, PeerOptions{}, IcpOptions{});
  EXPECT_FALSE(icp.ok);
  EXPECT_NE(icp.failure.find("ill-conditioned"), std::string::npos) << icp.failure;
}

TEST_F(PeerRegistrationTest, DegenerateDirectionsComeFromThePrior) {
  // Over the bare floor, started 1 cm ahead, 3 mm high and rolled 5 mrad: the floor fixes
  // height, roll and pitch, which are solved; along, across and yaw stay where the prior put
  // them (without the remapping they would wander on the normals' noise).
  const Eigen::Isometry3d T_a = testing::cartAt(*world_, 1.0), T_b = testing::cartAt(*world_, 1.05);
  const auto [a, b] = floorViews(T_a, T_b);
  Eigen::Isometry3d init = T_b;
  init.translation() += Eigen::Vector3d(0.01, 0.0, 0.003);
  init.rotate(Eigen::AngleAxisd(0.005, Eigen::Vector3d::UnitX()));
  const RegistrationResult r = registerToFrame(b, a, T_a, init, IcpOptions{});
  EXPECT_TRUE(r.degenerate);
  EXPECT_EQ(r.prior_directions, 3);
  const Eigen::Isometry3d E = T_b.inverse() * r.T_map_cart;
  EXPECT_LT(std::abs(E.translation().z()), 0.5e-3);                     // solved
  EXPECT_LT(std::abs(Eigen::AngleAxisd(E.rotation()).angle()), 1e-3);   // roll solved
  EXPECT_NEAR(E.translation().x(), 0.01, 1e-3);                         // kept from the prior
  EXPECT_NEAR(E.translation().y(), 0.0, 1e-3);
}

TEST_F(PeerRegistrationTest, TheColorTermConstrainsWhatAFlatFloorLeavesOpen) {
  // A textured floor: its geometry fixes height, roll and pitch only, so ours takes the color
  // term and recovers along, across and yaw from a start off in all three (a wheel odometry's
  // few millimetres); without the term those stay at the start.
  const Eigen::Isometry3d T_a = testing::cartAt(*world_, 1.0), T_b = testing::cartAt(*world_, 1.05);
  const auto [a, b] = floorViews(T_a, T_b, true);
  Eigen::Isometry3d init = T_b;
  init.translation() += Eigen::Vector3d(0.003, -0.002, 0.002);
  init.rotate(Eigen::AngleAxisd(0.002, Eigen::Vector3d::UnitZ()));
  IcpOptions color;
  color.photometric.weight_m = 0.5;
  const RegistrationResult r = registerToFrame(b, a, T_a, init, color);
  ASSERT_TRUE(r.ok) << r.failure;
  EXPECT_GT(r.photometric_correspondences, 1000);
  const Eigen::Isometry3d E = T_b.inverse() * r.T_map_cart;
  EXPECT_LT(E.translation().norm(), 0.3e-3) << E.translation().transpose();
  EXPECT_LT(Eigen::AngleAxisd(E.rotation()).angle(), 0.3e-3);

  {  // the same pose bit for bit on one thread (fresh views: their textures are made again)
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    const auto [a1, b1] = floorViews(T_a, T_b, true);
    EXPECT_TRUE(registerToFrame(b1, a1, T_a, init, color).T_map_cart.isApprox(r.T_map_cart, 0.0));
  }
  const RegistrationResult geometric = registerToFrame(b, a, T_a, init, IcpOptions{});
  EXPECT_TRUE(geometric.degenerate);
  EXPECT_EQ(geometric.photometric_correspondences, 0);
  EXPECT_NEAR((T_b.inverse() * geometric.T_map_cart).translation().x(), 0.003, 0.5e-3);
  // Where the geometry is well-conditioned the term is not asked for: the rail frames' pose
  // is the geometry's alone, bit for bit.
  const RigView ra = view(T_a, 2), rb = view(T_b, 3);
  const RegistrationResult rail_color = registerToFrame(rb, ra, T_a, T_b, color);
  const RegistrationResult rail = registerToFrame(rb, ra, T_a, T_b, IcpOptions{});
  ASSERT_TRUE(rail.ok) << rail.failure;
  EXPECT_EQ(rail_color.photometric_correspondences, 0);
  EXPECT_TRUE(rail_color.T_map_cart.isApprox(rail.T_map_cart, 0.0));
}

TEST_F(PeerRegistrationTest, ALampsPatternFixedInTheImageComesOffTheColorTerm) {
  // The lamps move with the camera: they light each pixel's view alike in every frame, a pattern
  // fixed in the image (here a hot spot and a sharp bright band, as a rail head's highlight),
  // which the high-pass does not take off and which pulls the color term towards standing
  // still. Taken off as the cameras' lamp shading, the floor's motion comes back.
  const Eigen::Isometry3d T_a = testing::cartAt(*world_, 1.0), T_b = testing::cartAt(*world_, 1.05);
  Eigen::Isometry3d init = T_b;
  init.translation() += Eigen::Vector3d(0.003, -0.002, 0.002);
  init.rotate(Eigen::AngleAxisd(0.002, Eigen::Vector3d::UnitZ()));
  IcpOptions color;
  color.photometric.weight_m = 0.5;
  const auto lamps = [](int width, int height) {
    cv::Mat log_gain(height, width, CV_32F);
    for (int v = 0; v < height; ++v)
      for (int u = 0; u < width; ++u) {
        const double r2 = std::pow(u - 0.4 * width, 2) + std::pow(v - 0.5 * height, 2);
        log_gain.at<float>(v, u) = float(0.5 * std::exp(-r2 / (2 * 60.0 * 60.0)) + (v % 40 < 3 ? 0.4 : 0.0));
      }
    return log_gain;
  };
  const auto lit = [&](bool shading_known) {
    auto views = floorViews(T_a, T_b, true);
    for (RigView* view : {&views.first, &views.second})
      for (OrganizedCloud& cloud : view->clouds) {
        const cv::Mat log_gain = lamps(cloud.width, cloud.height);
        cv::Mat gain, bgr;
        cv::exp(log_gain, gain);
        cloud.bgr.convertTo(bgr, CV_32FC3);
        cv::Mat gain3;
        cv::merge(std::vector<cv::Mat>{gain, gain, gain}, gain3);
        bgr = bgr.mul(gain3);
        cv::Mat black;
        cv::inRange(cloud.bgr, cv::Scalar::all(0), cv::Scalar::all(0), black);
        bgr.convertTo(cloud.bgr, CV_8UC3);
        cloud.bgr.setTo(cv::Scalar::all(0), black);  // unseen stays unseen
        if (shading_known) cloud.lamp_shading = log_gain - cv::mean(log_gain)[0];
      }
    return views;
  };
  const auto error = [&](bool shading_known) {
    const auto [a, b] = lit(shading_known);
    const RegistrationResult r = registerToFrame(b, a, T_a, init, color);
    EXPECT_TRUE(r.ok) << r.failure;
    return T_b.inverse() * r.T_map_cart;
  };
  const Eigen::Isometry3d pulled = error(false), fixed = error(true);
  std::printf("lamps' pattern: pulled %.3f mm along, %.3f mrad; taken off %.3f mm, %.3f mrad\n",
              pulled.translation().x() * 1e3, Eigen::AngleAxisd(pulled.rotation()).angle() * 1e3,
              fixed.translation().norm() * 1e3, Eigen::AngleAxisd(fixed.rotation()).angle() * 1e3);
  // Short of the motion and turned (measured: -0.24 mm along, 0.74 mrad), against 0.011 mm
  // and 0.033 mrad with the pattern taken off.
  EXPECT_LT(pulled.translation().x(), -0.15e-3) << pulled.translation().transpose();
  EXPECT_GT(Eigen::AngleAxisd(pulled.rotation()).angle(), 0.4e-3);
  EXPECT_LT(fixed.translation().norm(), 0.05e-3) << fixed.translation().transpose();
  EXPECT_LT(Eigen::AngleAxisd(fixed.rotation()).angle(), 0.15e-3);
}

TEST(PhotometricTexture, LampShadingIsEachPixelsMeanOverTheFrames) {
  // Frames of ever new surfaces under one fixed pattern: the per-pixel mean log intensity
  // holds the pattern, the surfaces averaged out; a texture less it is the surface's own.
  const int w = 160, h = 120, frames = 80;
  cv::Mat pattern(h, w, CV_32F);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u)
      pattern.at<float>(v, u) = float(0.3 * std::cos(u / 25.0) + (v % 30 < 2 ? 0.35 : 0.0));
  cv::Mat valid(h, w, CV_8UC1, cv::Scalar(1));
  valid(cv::Rect(0, 0, 20, 20)).setTo(0);  // never seen
  std::uint32_t state = 11;
  const auto surface = [&] {
    cv::Mat bgr(h, w, CV_8UC3);
    for (int v = 0; v < h; ++v)
      for (int u = 0; u < w; ++u) {
        state = state * 1664525u + 1013904223u;
        bgr.at<cv::Vec3b>(v, u) = cv::Vec3b::all(std::uint8_t(60 + 60 * double(state >> 24) / 255.0));
      }
    return bgr;
  };
  const auto lit = [&](const cv::Mat& bgr) {
    cv::Mat out(bgr.size(), CV_8UC3);
    for (int v = 0; v < h; ++v)
      for (int u = 0; u < w; ++u)
        out.at<cv::Vec3b>(v, u) =
            cv::Vec3b::all(cv::saturate_cast<std::uint8_t>(bgr.at<cv::Vec3b>(v, u)[0] * std::exp(pattern.at<float>(v, u))));
    return out;
  };
  LampShading lamps;
  EXPECT_TRUE(lamps.estimate().empty());
  for (int k = 0; k < frames; ++k) lamps.add(lit(surface()), valid);
  EXPECT_EQ(lamps.frames(), frames);
  const cv::Mat shading = lamps.estimate();
  ASSERT_EQ(shading.type(), CV_32FC1);
  const cv::Rect seen(20, 20, w - 20, h - 20);
  const cv::Mat expected = pattern(seen) - cv::mean(pattern(seen))[0];
  cv::Mat off = shading(seen) - expected;
  off -= cv::mean(off)[0];
  EXPECT_LT(cv::norm(off, cv::NORM_L2) / std::sqrt(double(off.total())), 0.03);
  EXPECT_EQ(cv::countNonZero(shading(cv::Rect(0, 0, 20, 20))), 0);  // none where never seen

  PhotometricOptions o;
  o.weight_m = 0.5;
  const cv::Mat bare = surface();
  const cv::Mat under = lit(bare);
  const cv::Mat all_valid(h, w, CV_8UC1, cv::Scalar(1));
  const Texture own = makeTexture(bare, all_valid, o), corrected = makeTexture(under, all_valid, o, shading),
                raw = makeTexture(under, all_valid, o);
  const cv::Rect inside(30, 30, 100, 60);
  const auto rms = [&](const cv::Mat& a, const cv::Mat& b) {
    return cv::norm(a(inside), b(inside), cv::NORM_L2) / std::sqrt(double(inside.area()));
  };
  const double texture_rms = cv::norm(own.value(inside), cv::NORM_L2) / std::sqrt(double(inside.area()));
  EXPECT_LT(rms(corrected.value, own.value), 0.25 * texture_rms);
  EXPECT_GT(rms(raw.value, own.value), 0.5 * texture_rms);
}

TEST(PhotometricTexture, IgnoresShadingAndAnImageWithoutTexture) {
  // The texture is the log intensity less its local mean: a smooth shading factor over the
  // image leaves it nearly as it was, and a constant fill (a recording without color) has none.
  cv::Mat bgr(120, 160, CV_8UC3), shaded(120, 160, CV_8UC3);
  std::uint32_t state = 7;
  for (int v = 0; v < bgr.rows; ++v)
    for (int u = 0; u < bgr.cols; ++u) {
      state = state * 1664525u + 1013904223u;
      const double albedo = 90 + 60 * double(state >> 24) / 255.0;
      const double shade = 0.7 + 0.5 * u / double(bgr.cols);  // a lamp's falloff across the view
      bgr.at<cv::Vec3b>(v, u) = cv::Vec3b::all(cv::saturate_cast<std::uint8_t>(albedo));
      shaded.at<cv::Vec3b>(v, u) = cv::Vec3b::all(cv::saturate_cast<std::uint8_t>(albedo * shade));
    }
  const cv::Mat valid(bgr.size(), CV_8UC1, cv::Scalar(1));
  PhotometricOptions o;
  o.weight_m = 0.5;
  const Texture t = makeTexture(bgr, valid, o), ts = makeTexture(shaded, valid, o);
  ASSERT_FALSE(t.empty());
  double diff = 0, spread = 0;
  int n = 0;
  for (int v = 20; v < 100; ++v)
    for (int u = 20; u < 140; ++u) {
      const float a = t.value.at<float>(v, u), b = ts.value.at<float>(v, u);
      ASSERT_FALSE(std::isnan(a));
      diff += (a - b) * (a - b);
      spread += a * a;
      ++n;
    }
  EXPECT_LT(std::sqrt(diff / n), 0.1 * std::sqrt(spread / n));
  EXPECT_TRUE(std::isnan(t.value.at<float>(0, 0)));  // the blur window leaves the image
  EXPECT_TRUE(makeTexture(cv::Mat(bgr.size(), CV_8UC3, cv::Scalar::all(128)), valid, o).empty());
  EXPECT_TRUE(makeTexture(bgr, cv::Mat::zeros(bgr.size(), CV_8UC1), o).empty());
  // A cloud keeps one texture per blur (skip edges of the pose graph ask for blurrier ones),
  // shared by its copies.
  OrganizedCloud cloud;
  cloud.width = bgr.cols, cloud.height = bgr.rows;
  cloud.valid.assign(std::size_t(bgr.total()), 1);
  cloud.bgr = bgr;
  const OrganizedCloud copy = cloud;
  PhotometricOptions blurrier = o;
  blurrier.blur_px = 4.0;
  const Texture& sharp = cloud.texture(o);
  const Texture& blurred = copy.texture(blurrier);
  EXPECT_EQ(&cloud.texture(o), &sharp);
  EXPECT_EQ(&cloud.texture(blurrier), &blurred);
  EXPECT_NE(&sharp, &blurred);
  const cv::Rect inside(20, 20, 120, 80);  // clear of the NaN border
  EXPECT_EQ(cv::norm(sharp.value(inside), t.value(inside), cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(sharp.du(inside), blurred.du(inside), cv::NORM_INF), 0.0);
}

Eigen::Isometry3d along(double x, double yaw = 0.0) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, 0, 0);
  T.rotate(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  return T;
}

TEST(PoseGraph, SkipEdgesPullADriftedChainBack) {
  // 40 poses 5 cm apart. Consecutive edges each overstate the step by 0.5 mm (a chain of them
  // ends 19.5 mm long); edges spanning 4 steps are exact and carry as much information.
  const int n = 40;
  PoseGraph g;
  Eigen::Isometry3d chained = along(0);
  for (int i = 0; i < n; ++i) {
    if (i > 0) chained = chained * along(0.0505);
    g.addPose(chained);
  }
  const Information6 info = 1e6 * Information6::Identity();
  for (int i = 1; i < n; ++i) g.addRelative(i, i - 1, along(0.0505), info);
  for (int i = 4; i < n; ++i) g.addRelative(i, i - 4, along(0.2), 4.0 * info);
  g.fix(0);
  const PoseGraphSummary s = g.optimize(PoseGraphOptions{});
  EXPECT_TRUE(s.converged);
  EXPECT_LT(s.final_cost, s.initial_cost);
  EXPECT_EQ(s.relative_edges, 39 + 36);
  const double end_error = std::abs(g.pose(n - 1).translation().x() - 0.05 * (n - 1));
  EXPECT_LT(end_error, 0.25 * 0.0195);  // a quarter of the chain's error or less
  EXPECT_NEAR(g.pose(0).translation().x(), 0.0, 1e-12);  // the fixed pose stays
}

TEST(PoseGraph, InformationActsInTheBodyFrame) {
  // Pose 1 is turned 90 deg about z, so its body x is the map's y. A relative edge that is
  // certain only along body x moves it along map y to the measurement, and leaves map x to the
  // weak absolute edge.
  PoseGraph g;
  g.addPose(along(0));
  g.addPose(along(1.0, M_PI / 2));
  g.fix(0);
  Information6 info_x = Information6::Identity() * 1e-6;
  info_x(3, 3) = 1e6;  // v_x
  for (int k = 0; k < 3; ++k) info_x(k, k) = 1e6;
  Eigen::Isometry3d Z = along(1.0, M_PI / 2);
  Z.translation().y() = 0.02;  // measured 2 cm to the map's left
  Z.translation().x() = 1.05;  // and 5 cm further, which this edge is unsure of
  g.addRelative(1, 0, Z, info_x);
  g.addAbsolute(1, along(1.0, M_PI / 2), 1.0 * Information6::Identity());
  g.optimize(PoseGraphOptions{});
  EXPECT_NEAR(g.pose(1).translation().y(), 0.02, 1e-4);
  EXPECT_NEAR(g.pose(1).translation().x(), 1.0, 1e-3);
}

TEST(PoseGraph, WritesG2oWithItsInformationMappedToG2osError) {
  // Pose 1 seen from pose 0 with a full, correlated information. g2o's edge "0 1" measures
  // T_0^-1 T_1 with its information on (translation, quaternion vector part) of
  // Z^-1 T_0^-1 T_1: for pose 1 turned a little off the measurement, that quadratic form must
  // equal ours on (omega, v) (twice the vector part, and the translation).
  PoseGraph g;
  g.addPose(along(0));
  const Eigen::Isometry3d Z = along(0.05, 0.01);
  Eigen::Isometry3d T1 = Z;
  T1.rotate(Eigen::AngleAxisd(2e-3, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()));
  T1.translation() += Eigen::Vector3d(1e-3, -2e-3, 0.5e-3);
  g.addPose(T1);
  g.fix(0);
  Eigen::Matrix<double, 6, 6> A;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) A(r, c) = std::sin(1.0 + 7 * r + 3 * c);
  const Information6 info = 1e6 * (A * A.transpose() + Information6::Identity());
  g.addRelative(1, 0, Z, info);
  std::ostringstream text;
  g.writeG2o(text);

  std::istringstream in(text.str());
  std::string line, tag;
  std::vector<Eigen::Isometry3d> vertices;
  int fixed = -1, edges = 0;
  Eigen::Isometry3d measured = Eigen::Isometry3d::Identity();
  Information6 g2o_info = Information6::Zero();
  int from = -1, to = -1;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream f(line);
    f >> tag;
    const auto pose = [&] {
      double x, y, z, qx, qy, qz, qw;
      f >> x >> y >> z >> qx >> qy >> qz >> qw;
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = Eigen::Quaterniond(qw, qx, qy, qz).toRotationMatrix();
      T.translation() = Eigen::Vector3d(x, y, z);
      return T;
    };
    if (tag == "VERTEX_SE3:QUAT") {
      int id;
      f >> id;
      EXPECT_EQ(id, static_cast<int>(vertices.size()));
      vertices.push_back(pose());
    } else if (tag == "FIX") {
      f >> fixed;
    } else if (tag == "EDGE_SE3:QUAT") {
      f >> from >> to;
      measured = pose();
      for (int r = 0; r < 6; ++r)
        for (int c = r; c < 6; ++c) f >> g2o_info(r, c), g2o_info(c, r) = g2o_info(r, c);
      ++edges;
    } else {
      ADD_FAILURE() << "unexpected line: " << line;
    }
    EXPECT_FALSE(f.fail()) << line;
  }
  ASSERT_EQ(vertices.size(), 2u);
  EXPECT_EQ(fixed, 0);
  EXPECT_EQ(edges, 1);
  EXPECT_EQ(from, 0);
  EXPECT_EQ(to, 1);
  EXPECT_TRUE(vertices[1].isApprox(T1, 1e-15));
  EXPECT_TRUE(measured.isApprox(Z, 1e-15));

  // g2o's error and ours of the same edge, at the same poses.
  const Eigen::Isometry3d E = measured.inverse() * vertices[0].inverse() * vertices[1];
  Eigen::Quaterniond q(E.rotation());
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  Eigen::Matrix<double, 6, 1> e_g2o, e_ours;
  e_g2o << E.translation(), q.vec();
  e_ours << 2 * q.vec(), E.translation();
  const double chi2_g2o = e_g2o.dot(g2o_info * e_g2o), chi2_ours = e_ours.dot(info * e_ours);
  EXPECT_GT(chi2_ours, 1.0);
  EXPECT_NEAR(chi2_g2o, chi2_ours, 1e-9 * chi2_ours);
}

/// A rotation by `pitch` about y.
Eigen::Isometry3d pitchedBy(double pitch) {
  return Eigen::Isometry3d(Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()));
}

TEST(PoseGraph, GravityHoldsPitchWhereTheChainDrifts) {
  // 200 level poses 0.5 s apart along map x at 0.1 m/s, surging by +-0.1 m/s over 12.6 s
  // (+-0.05 m/s^2: the force's direction tilts by up to 5 mrad with it). Each registration
  // edge reads the pitch 50 urad short, with much information: chained, the path bends, about
  // 49 mm off level at the end. The accelerometer about each pose reads the specific force in
  // the cart's axes with a bias (about 2 mrad of tilt) and 2e-3 m/s^2 (0.2 mrad) of noise. With
  // its edges the path comes back to a tenth of that and every pose's pitch to within 0.5 mrad:
  // the acceleration is taken from the positions, not read as tilt.
  const int n = 200;
  const double dt = 0.5, g0 = 9.80665, pitch_bias = -50e-6;
  const Eigen::Vector3d bias(0.02, -0.01, 0.03);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 2e-3);
  const auto x = [&](int i) { return 0.1 * i * dt + 0.2 * std::sin(0.5 * i * dt); };
  PoseGraph g, g_without;
  Eigen::Isometry3d chained = Eigen::Isometry3d::Identity();
  std::vector<Eigen::Isometry3d> measured(n);
  for (int i = 0; i < n; ++i) {
    if (i > 0) {
      measured[i] = along(x(i - 1)).inverse() * along(x(i)) * pitchedBy(pitch_bias);
      chained = chained * measured[i];
    }
    g.addPose(chained);
    g_without.addPose(chained);
  }
  for (int i = 1; i < n; ++i) {
    g.addRelative(i, i - 1, measured[i], 1e8 * Information6::Identity());
    g_without.addRelative(i, i - 1, measured[i], 1e8 * Information6::Identity());
  }
  for (int i = 1; i + 1 < n; ++i) {
    // The hat-weighted mean of the acceleration, from the mean velocities either side.
    const double a = ((x(i + 1) - x(i)) - (x(i) - x(i - 1))) / (dt * dt);
    const Eigen::Vector3d f = Eigen::Vector3d(a, 0, g0) + bias + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    g.addGravity(i - 1, i, i + 1, (i - 1) * dt, i * dt, (i + 1) * dt, f, Eigen::Vector3d::Constant(2e-3));
  }
  g.fix(0);
  g_without.fix(0);
  const PoseGraphSummary s = g.optimize(PoseGraphOptions{});
  g_without.optimize(PoseGraphOptions{});
  EXPECT_TRUE(s.converged);
  EXPECT_EQ(s.gravity_edges, n - 2);
  const auto worst = [&](const PoseGraph& graph, double* z, double* pitch) {
    *z = *pitch = 0;
    for (int i = 0; i < n; ++i) {
      const Eigen::Isometry3d T = graph.pose(i);
      *z = std::max(*z, std::abs(T.translation().z()));
      *pitch = std::max(*pitch, std::abs(std::asin(T.linear()(0, 2))));
    }
  };
  double z, pitch, z_without, pitch_without;
  worst(g, &z, &pitch);
  worst(g_without, &z_without, &pitch_without);
  EXPECT_NEAR(z_without, 0.049, 0.005);  // the chain, unchanged without gravity
  EXPECT_NEAR(pitch_without, 50e-6 * (n - 1), 1e-6);
  EXPECT_LT(z, 0.1 * z_without);
  EXPECT_LT(pitch, 0.5e-3);
  // Bad edges are refused by name.
  EXPECT_THROW(g.addGravity(1, 1, 2, 0.0, 0.5, 1.0, Eigen::Vector3d(0, 0, g0), Eigen::Vector3d::Constant(1e-3)),
               std::invalid_argument);
  EXPECT_THROW(g.addGravity(0, 1, 2, 0.0, 0.5, 1.0, Eigen::Vector3d(0, 0, g0), Eigen::Vector3d::Zero()),
               std::invalid_argument);
  EXPECT_THROW(g.addGravity(0, 1, n, 0.0, 0.5, 1.0, Eigen::Vector3d(0, 0, g0), Eigen::Vector3d::Constant(1e-3)),
               std::out_of_range);
}

TEST(PoseGraph, AWalkingAccelerometerBiasIsNotReadAsPitch) {
  // 200 level poses 0.5 s apart along map x at 0.1 m/s, the registrations exact with 10 urad
  // and 10 um of std. The accelerometer's bias along the cart's x walks from 0 to 3e-3 m/s^2
  // over the 100 s (0.3 mrad of tilt), as a bias walk of 3e-4 m/s^2/sqrt(s) does, under
  // 2e-3 m/s^2 of noise. Held to one tilt for the run, the poses' pitch follows the bias's walk
  // (0.27 mrad from the first pose's at worst, the path 0.35 mm off its chord); with the walk in
  // the model it goes into the tilts, and the path stays level (0.06 mrad, 0.08 mm).
  const int n = 200;
  const double dt = 0.5, g0 = 9.80665;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 2e-3);
  const auto build = [&](PoseGraph& g) {
    for (int i = 0; i < n; ++i) g.addPose(along(0.05 * i));
    Information6 info = Information6::Identity() / (10e-6 * 10e-6);
    for (int i = 1; i < n; ++i) g.addRelative(i, i - 1, along(0.05 * (i - 1)).inverse() * along(0.05 * i), info);
    for (int i = 1; i + 1 < n; ++i) {
      const double bias_x = 3e-3 * i / (n - 1);
      const Eigen::Vector3d f = Eigen::Vector3d(bias_x, 0, g0) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      g.addGravity(i - 1, i, i + 1, (i - 1) * dt, i * dt, (i + 1) * dt, f, Eigen::Vector3d::Constant(2e-3));
    }
    g.fix(0);
  };
  PoseGraph constant, walking;
  build(constant);
  build(walking);
  PoseGraphOptions options;
  EXPECT_TRUE(constant.optimize(options).converged);
  options.accel_bias_walk = 3e-4;
  const PoseGraphSummary s = walking.optimize(options);
  EXPECT_TRUE(s.converged);
  const auto worst = [&](const PoseGraph& graph, double* z, double* pitch) {
    *z = *pitch = 0;
    // Against the level line through the first and the last pose (the alignment's freedom).
    const Eigen::Vector3d a = graph.pose(0).translation(), b = graph.pose(n - 1).translation();
    for (int i = 0; i < n; ++i) {
      const Eigen::Isometry3d T = graph.pose(i);
      const double line_z = a.z() + (b.z() - a.z()) * (T.translation().x() - a.x()) / (b.x() - a.x());
      *z = std::max(*z, std::abs(T.translation().z() - line_z));
      *pitch = std::max(*pitch, std::abs(std::asin(T.linear()(0, 2)) - std::asin(graph.pose(0).linear()(0, 2))));
    }
  };
  double z_constant, pitch_constant, z_walking, pitch_walking;
  worst(constant, &z_constant, &pitch_constant);
  worst(walking, &z_walking, &pitch_walking);
  EXPECT_GT(pitch_constant, 0.2e-3);  // the bias's walk read as pitch
  EXPECT_GT(z_constant, 0.25e-3);
  EXPECT_LT(pitch_walking, 0.3 * pitch_constant);
  EXPECT_LT(z_walking, 0.3 * z_constant);
  PoseGraphOptions bad;
  bad.accel_bias_walk = -1e-4;
  EXPECT_FALSE(bad.IsValid(nullptr));
}

TEST(PoseGraph, EachEdgeLengthsPitchBiasComesOutAgainstGravity) {
  // 200 level poses 0.5 s apart along map x at 0.1 m/s. Every registration over one frame reads
  // the pitch 20 urad low, every one over two frames 20 urad high (10 urad and 10 um of std
  // each); the accelerometer is level with a constant bias and 2e-3 m/s^2 of noise. The two
  // lengths disagree on the path's bend, and the graph splits the difference against gravity:
  // the poses pitch off level. With a pitch bias per length solved for, gravity shows each one
  // (the edges' lengths set apart by their bias groups), and the path stays level.
  const int n = 200;
  const double dt = 0.5, g0 = 9.80665;
  const double bias_of[3] = {0.0, -20e-6, 20e-6};
  std::mt19937_64 rng(13);
  std::normal_distribution<double> noise(0.0, 2e-3);
  const auto build = [&](PoseGraph& g) {
    for (int i = 0; i < n; ++i) g.addPose(along(0.05 * i));
    const Information6 info = Information6::Identity() / (10e-6 * 10e-6);
    for (int i = 1; i < n; ++i)
      for (int gap = 1; gap <= 2 && gap <= i; ++gap)
        g.addRelative(i, i - gap, along(0.05 * (i - gap)).inverse() * along(0.05 * i) * pitchedBy(bias_of[gap]), info,
                      RelativeSource::registration, gap);
    for (int i = 1; i + 1 < n; ++i) {
      const Eigen::Vector3d f =
          Eigen::Vector3d(0.01, -0.02, g0) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      g.addGravity(i - 1, i, i + 1, (i - 1) * dt, i * dt, (i + 1) * dt, f, Eigen::Vector3d::Constant(2e-3));
    }
    g.fix(0);
  };
  PoseGraph plain, biased;
  build(plain);
  build(biased);
  PoseGraphOptions options;
  EXPECT_TRUE(plain.optimize(options).converged);
  EXPECT_TRUE(plain.optimize(options).edge_pitch_bias.empty());
  options.edge_pitch_bias_sigma_rad = 100e-6;
  const PoseGraphSummary s = biased.optimize(options);
  EXPECT_TRUE(s.converged);
  ASSERT_EQ(s.edge_pitch_bias.size(), 2u);
  for (const auto& [group, b] : s.edge_pitch_bias) {
    ASSERT_TRUE(group == 1 || group == 2) << group;
    EXPECT_NEAR(b, bias_of[group], 2e-6) << "group " << group;
  }
  const auto worstPitch = [&](const PoseGraph& graph) {
    double worst = 0;
    for (int i = 0; i < n; ++i)
      worst = std::max(worst, std::abs(std::asin(graph.pose(i).linear()(0, 2)) - std::asin(graph.pose(0).linear()(0, 2))));
    return worst;
  };
  EXPECT_GT(worstPitch(plain), 0.1e-3);
  EXPECT_LT(worstPitch(biased), 0.25 * worstPitch(plain));  // 0.30 mrad -> 0.05
}

TEST(PoseGraph, GyroEdgesSharpenEachIntervalsTurnAndFindTheBias) {
  // 400 poses 0.5 s apart along a straight line. Each registration edge reads the heading
  // change with 100 urad of noise (everything else exact); the gyro reads each interval's with
  // 60 urad of white noise plus an unknown bias of 1 mrad/s that walks. With the gyro's edges
  // each interval's heading change comes out with about half the registrations' error alone
  // (100 and 60 urad fused: 51), and the bias is found. (The heading itself, a random walk
  // of both, is no fair test on one draw: its error is the walk's.)
  const int n = 400;
  const double dt = 0.5, sigma_reg = 100e-6, sigma_gyro = 60e-6;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> unit(0.0, 1.0);
  Information6 info = 1e12 * Information6::Identity();
  info(2, 2) = 1.0 / (sigma_reg * sigma_reg);
  PoseGraph g, g_without;
  double heading = 0.0, bias = 1e-3;
  std::vector<double> bias_truth;
  for (int i = 0; i < n; ++i) {
    for (PoseGraph* p : {&g, &g_without}) p->addPose(along(0.05 * i, heading));
    if (i == 0) continue;
    const double step = sigma_reg * unit(rng);
    heading += step;  // the chain's start: the registrations' heading
    const Eigen::Isometry3d Z = along(0.05, step);
    for (PoseGraph* p : {&g, &g_without}) p->addRelative(i, i - 1, Z, info);
    // The gyro's rotation less a bias of 0 (its own is unknown here): the true one (none),
    // turned by the bias and the noise.
    const double gyro_yaw = bias * dt + sigma_gyro * unit(rng);
    g.addGyro(i - 1, i, (i - 1) * dt, i * dt, Eigen::AngleAxisd(gyro_yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
              sigma_gyro);
    bias_truth.push_back(bias);
    bias += 2e-5 * std::sqrt(dt) * unit(rng);
  }
  g.fix(0);
  g_without.fix(0);
  const PoseGraphSummary s = g.optimize(PoseGraphOptions{});
  g_without.optimize(PoseGraphOptions{});
  EXPECT_EQ(s.gyro_edges, n - 1);
  EXPECT_TRUE(s.converged);
  const auto rmsStepError = [&](const PoseGraph& graph) {  // truth: no turn at all
    double sum = 0;
    for (int i = 1; i < n; ++i) {
      const Eigen::Matrix3d R = graph.pose(i - 1).rotation().transpose() * graph.pose(i).rotation();
      const double yaw = std::atan2(R(1, 0), R(0, 0));
      sum += yaw * yaw;
    }
    return std::sqrt(sum / (n - 1));
  };
  const double with = rmsStepError(g), without = rmsStepError(g_without);
  EXPECT_NEAR(without, sigma_reg, 0.1 * sigma_reg);  // the registrations' own
  EXPECT_LT(with, 0.6 * without);
  EXPECT_NEAR(s.gyro_bias_first.z(), bias_truth.front(), 1e-4);
  EXPECT_NEAR(s.gyro_bias_last.z(), bias_truth.back(), 1e-4);
  EXPECT_NEAR(s.gyro_bias_last.x(), 0.0, 1e-4);
  // Bad edges are refused by name.
  EXPECT_THROW(g.addGyro(1, 1, 0.0, 0.5, Eigen::Matrix3d::Identity(), sigma_gyro), std::out_of_range);
  EXPECT_THROW(g.addGyro(0, 1, 0.5, 0.5, Eigen::Matrix3d::Identity(), sigma_gyro), std::invalid_argument);
  EXPECT_THROW(g.addGyro(0, 1, 0.0, 0.5, Eigen::Matrix3d::Identity(), 0.0), std::invalid_argument);
  EXPECT_THROW(g.addGyro(0, 1, 0.0, 0.5, Eigen::Matrix3d::Identity(), sigma_gyro), std::invalid_argument);  // out of order
}

TEST(ImuLog, SpecificForceAboutIsTheHatMeanWithItsStd) {
  // Samples at 200 Hz of a force rising linearly in time plus white noise of 0.01 m/s^2 on y.
  ImuLog log;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 0.01);
  for (int k = 0; k <= 600; ++k) {
    const double t = k * 0.005;
    log.t.push_back(t);
    log.gyro.push_back(Eigen::Vector3d::Zero());
    log.accel.push_back(Eigen::Vector3d(2.0 * t, noise(rng), 9.8));
  }
  // Intervals of 0.4 and 1.2 s about t1 = 1.0: the hat's centroid is (0.6 + 1.0 + 2.2) / 3.
  const auto m = log.specificForceAbout(0.6, 1.0, 2.2);
  ASSERT_TRUE(m.has_value());
  EXPECT_NEAR(m->mean.x(), 2.0 * (0.6 + 1.0 + 2.2) / 3, 1e-3);
  EXPECT_NEAR(m->mean.z(), 9.8, 1e-12);
  // 319 samples under a hat of 1.6 s: the mean's std is 0.01 sqrt(sum w^2) / sum w, 0.65e-3.
  EXPECT_NEAR(m->sigma.y(), 0.01 * std::sqrt(4.0 / 3 / 320), 0.15e-3);
  EXPECT_NEAR(m->sigma.z(), 0.0, 1e-12);
  EXPECT_FALSE(log.specificForceAbout(-0.1, 1.0, 2.0).has_value());  // before the record
  EXPECT_FALSE(log.specificForceAbout(1.0, 1.0, 2.0).has_value());   // not t0 < t1 < t2
  EXPECT_FALSE(log.specificForceAbout(1.0, 1.01, 1.02).has_value()); // too few samples
}

TEST(PoseGraph, BodyInformationRotatesTheLeftPerturbation) {
  // H certain only about map-frame translation along y; the pose is turned 90 deg about z, so
  // in the body frame that is translation along -x.
  Information6 H = Information6::Zero();
  H(4, 4) = 100.0;
  const Information6 B = bodyInformation(H, along(0, M_PI / 2), 1.0, 1e-3, 1.0);
  EXPECT_NEAR(B(3, 3), 100.0, 1e-9);
  EXPECT_NEAR(B(4, 4), 0.0, 1e-9);
}

}  // namespace
}  // namespace scanbench
