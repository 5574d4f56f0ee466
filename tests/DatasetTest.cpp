// Datasets round-trip through the TUM layout; corrupt files give errors naming the file.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <tuple>
#include <opencv2/imgcodecs.hpp>

#include "TestWorlds.hpp"
#include "core/Error.hpp"
#include "core/PointMap.hpp"
#include "core/PriorMap.hpp"
#include "core/TumDataset.hpp"

namespace scanbench {
namespace {

RigFrame syntheticFrame(int index, const RigCalibration& rig) {
  RigFrame f;
  f.index = index;
  for (std::size_t c = 0; c < rig.cameras.size(); ++c) {
    const auto& K = rig.cameras[c].intrinsics;
    Frame fr;
    fr.t = 10.0 + 0.5 * index + 0.001 * c;
    fr.camera = int(c);
    fr.depth_m = cv::Mat(K.height, K.width, CV_32FC1);
    fr.bgr = cv::Mat(K.height, K.width, CV_8UC3);
    cv::randu(fr.depth_m, 0.5, 4.5);
    cv::randu(fr.bgr, 0, 255);
    fr.depth_m.at<float>(0, 0) = 0.0f;  // invalid stays invalid
    f.frames.push_back(fr);
  }
  return f;
}

TEST(TumDataset, WriteReadRoundTrip) {
  const std::string dir = testing::tempDir("dataset") + "/ds";
  RigCalibration rig = testing::railRig(buildRailWorld(testing::tinyTrack()));
  rig.cameras[1].clock_offset_s = 0.004;
  std::vector<RigFrame> written;
  {
    TumDatasetWriter writer(dir, rig);
    for (int k = 0; k < 3; ++k) {
      written.push_back(syntheticFrame(k, rig));
      std::vector<Eigen::Isometry3d> poses = {rig.cameras[0].T_cart_cam, rig.cameras[1].T_cart_cam};
      writer.write(written.back(), &poses);
    }
    writer.finish();
  }
  const TumDatasetReader reader(dir);
  ASSERT_EQ(reader.size(), 3u);
  ASSERT_EQ(reader.calibration().cameras.size(), 2u);
  EXPECT_DOUBLE_EQ(reader.calibration().depth_scale, 5000.0);
  EXPECT_DOUBLE_EQ(reader.calibration().cameras[1].clock_offset_s, 0.004);
  EXPECT_TRUE(reader.calibration().cameras[0].T_cart_cam.isApprox(rig.cameras[0].T_cart_cam, 1e-12));
  for (int k = 0; k < 3; ++k) {
    const RigFrame r = reader.read(k);
    for (int c = 0; c < 2; ++c) {
      const Frame& a = written[k].frames[c];
      const Frame& b = r.frames[c];
      EXPECT_NEAR(b.t, a.t, 1e-6);
      cv::Mat diff;
      cv::absdiff(a.depth_m, b.depth_m, diff);
      double max_diff;
      cv::minMaxLoc(diff, nullptr, &max_diff);
      // Half a quantisation step, plus the float32 spacing at 4.5 m (4.8e-7 m).
      EXPECT_LE(max_diff, 0.5 / 5000.0 + 1e-6);
      EXPECT_EQ(b.depth_m.at<float>(0, 0), 0.0f);
      EXPECT_EQ(cv::norm(a.bgr, b.bgr, cv::NORM_INF), 0.0);
    }
  }
  const Trajectory gt = reader.groundTruth(1);
  ASSERT_EQ(gt.size(), 3u);
  EXPECT_TRUE(gt[2].T.isApprox(rig.cameras[1].T_cart_cam, 1e-8));
}

TEST(RigSchedule, GroupsFramesTakenTogetherAndKeepsOtherRatesApart) {
  // One rate, the second camera 3 ms late: one rig frame per tick, both cameras in it.
  const RigSchedule same = groupRigFrames({{0.0, 0.2, 0.4}, {0.003, 0.203, 0.403}}, 0.02);
  ASSERT_EQ(same.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    ASSERT_EQ(same[i].size(), 2u);
    EXPECT_EQ(same[i][0].camera, 0);
    EXPECT_EQ(same[i][1].camera, 1);
    EXPECT_EQ(same[i][0].k, i);
    EXPECT_EQ(same[i][1].k, i);
  }
  // 5 and 2 FPS: together at 0 and 1 s, each alone in between (0.5 s lies 0.1 s from the
  // first camera's frames, far beyond the tolerance).
  const RigSchedule mixed = groupRigFrames({{0.0, 0.2, 0.4, 0.6, 0.8, 1.0}, {0.0, 0.5, 1.0}}, 0.02);
  const std::vector<std::vector<int>> cameras = {{0, 1}, {0}, {0}, {1}, {0}, {0}, {0, 1}};
  ASSERT_EQ(mixed.size(), cameras.size());
  for (std::size_t i = 0; i < mixed.size(); ++i) {
    std::vector<int> got;
    for (const RigMember& m : mixed[i]) got.push_back(m.camera);
    EXPECT_EQ(got, cameras[i]) << "rig frame " << i;
  }
  EXPECT_EQ(mixed[3][0].k, 1u);  // the second camera's 0.5 s frame
  EXPECT_EQ(mixed[6][0].k, 5u);
  EXPECT_EQ(mixed[6][1].k, 2u);
  // A stream that runs on past the others' end keeps its frames (alone).
  EXPECT_EQ(groupRigFrames({{0.0, 0.5, 1.0}, {0.0}}, 0.02).size(), 3u);
}

TEST(TumDataset, CamerasAtTheirOwnRatesReadAsRigFramesOfTheCamerasThatCaptured) {
  const std::string dir = testing::tempDir("dataset_rates") + "/ds";
  RigCalibration rig = testing::railRig(buildRailWorld(testing::tinyTrack()));
  rig.cameras[1].clock_offset_s = 0.25;  // its clock runs 0.25 s ahead: the reader takes it out
  {
    TumDatasetWriter writer(dir, rig);
    for (int k = 0; k < 5; ++k) {
      RigFrame f = syntheticFrame(k, rig);
      f.frames[0].t = 10.0 + 0.2 * k;
      f.frames[1].t = 10.25 + 0.2 * k;  // its own clock
      if (k % 2) f.frames.pop_back();  // the second camera at half the rate
      writer.write(f);
    }
    writer.finish();
  }
  const TumDatasetReader reader(dir);
  ASSERT_EQ(reader.size(), 5u);
  for (std::size_t i = 0; i < 5; ++i) {
    const RigFrame r = reader.read(i);
    ASSERT_EQ(r.frames.size(), i % 2 ? 1u : 2u) << "rig frame " << i;
    EXPECT_EQ(r.frames[0].camera, 0);
    EXPECT_NEAR(r.frames[0].t, 10.0 + 0.2 * i, 1e-6);
    if (r.frames.size() == 2) {
      EXPECT_NEAR(r.frames[1].t, 10.25 + 0.2 * i, 1e-6);
    }
  }
  EXPECT_THROW(reader.files(1, 1), std::out_of_range);
  EXPECT_EQ(reader.members(2).size(), 2u);
  EXPECT_EQ(reader.members(2)[1].k, 1u);
}

TEST(TumDataset, CorruptDepthImageNamesTheFile) {
  const std::string dir = testing::tempDir("corrupt") + "/ds";
  const RigCalibration rig = testing::railRig(buildRailWorld(testing::tinyTrack()));
  {
    TumDatasetWriter writer(dir, rig);
    writer.write(syntheticFrame(0, rig));
    writer.finish();
  }
  const std::string victim = dir + "/cam1/depth/" + formatTimestamp(10.001) + ".png";
  ASSERT_TRUE(std::filesystem::exists(victim));
  std::ofstream(victim, std::ios::trunc) << "not a png";
  const TumDatasetReader reader(dir);
  try {
    reader.read(0);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(victim), std::string::npos) << e.what();
  }
}

TEST(TumDataset, MissingCalibrationIsInputError) {
  const std::string dir = testing::tempDir("nocalib");
  EXPECT_THROW(TumDatasetReader{dir}, InputError);
}

TEST(TumDataset, RealTumDirectoryWithMillimetreDepth) {
  // A recording laid out by hand as real datasets are: depth in mm (scale 1000), rgb stamps
  // slightly off the depth stamps.
  const std::string dir = testing::tempDir("realtum");
  std::filesystem::create_directories(dir + "/cam0/depth");
  std::filesystem::create_directories(dir + "/cam0/rgb");
  RigCalibration rig;
  rig.depth_scale = 1000.0;
  rig.cameras.resize(1);
  rig.cameras[0].intrinsics.width = 8;
  rig.cameras[0].intrinsics.height = 6;
  writeCalibration(dir + "/calibration.yaml", rig);
  cv::Mat depth(6, 8, CV_16UC1, cv::Scalar(1234));
  cv::imwrite(dir + "/cam0/depth/1.000.png", depth);
  cv::imwrite(dir + "/cam0/rgb/1.003.png", cv::Mat(6, 8, CV_8UC3, cv::Scalar(1, 2, 3)));
  std::ofstream(dir + "/cam0/depth.txt") << "# depth\n1.000 depth/1.000.png\n";
  std::ofstream(dir + "/cam0/rgb.txt") << "1.003 rgb/1.003.png\n";
  const TumDatasetReader reader(dir);
  const RigFrame f = reader.read(0);
  EXPECT_FLOAT_EQ(f.frames[0].depth_m.at<float>(2, 3), 1.234f);
  EXPECT_EQ(f.frames[0].bgr.at<cv::Vec3b>(0, 0), cv::Vec3b(1, 2, 3));
}

TEST(WheelOdometry, ReadsInterpolatesAndNamesBadLines) {
  const std::string dir = testing::tempDir("odometry");
  const std::string path = dir + "/odometry.txt";
  std::ofstream(path) << "# timestamp left_counts right_counts distance_m\n"
                         "0.00 0 0 0.000\n0.01 10 12 0.002\n0.02 20 22 0.004\n";
  const WheelOdometry o = WheelOdometry::read(path);
  ASSERT_EQ(o.t.size(), 3u);
  EXPECT_NEAR(*o.at(0.015), 0.003, 1e-12);
  EXPECT_NEAR(*o.at(0.02), 0.004, 1e-12);
  EXPECT_FALSE(o.at(0.03).has_value());
  EXPECT_FALSE(o.at(-0.01).has_value());
  std::ofstream(path) << "0.00 0 0 0.000\n0.01 10 twelve 0.002\n";
  try {
    WheelOdometry::read(path);
    FAIL() << "malformed line accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("odometry.txt:2"), std::string::npos) << e.what();
  }
  std::ofstream(path) << "0.01 0 0 0.000\n0.01 10 12 0.002\n";
  EXPECT_THROW(WheelOdometry::read(path), InputError);
}

TEST(ImuLog, IntegratesTheGyroLessItsBiasAndNamesBadLines) {
  const std::string dir = testing::tempDir("imu");
  {
    // 200 Hz; a yaw rate rising linearly from 0.1 rad/s at t = 0 by 0.2 rad/s^2, a roll rate
    // of 0.05 rad/s, and a bias of 0.002 rad/s on z.
    std::ofstream out(dir + "/imu.txt");
    out << "# timestamp gx gy gz ax ay az\n";
    for (int k = 0; k <= 400; ++k) {
      const double t = k / 200.0;
      out << t << " 0.05 0 " << 0.1 + 0.2 * t + 0.002 << " 0 0 9.81\n";
    }
  }
  const ImuLog log = ImuLog::read(dir + "/imu.txt");
  ASSERT_EQ(log.t.size(), 401u);
  EXPECT_FALSE(log.rotationBetween(-0.1, 1.0, Eigen::Vector3d::Zero()));
  EXPECT_FALSE(log.rotationBetween(1.0, 2.5, Eigen::Vector3d::Zero()));
  // Between samples, 0.5023 .. 1.2011 s: yaw 0.1 dt + 0.1 (t1^2 - t0^2), roll 0.05 dt. The two
  // rates do not commute, but that turns the axis, not the angle (to second order).
  const auto R = log.rotationBetween(0.5023, 1.2011, Eigen::Vector3d(0, 0, 0.002));
  ASSERT_TRUE(R);
  const double yaw_rate_integral = 0.1 * (1.2011 - 0.5023) + 0.1 * (1.2011 * 1.2011 - 0.5023 * 0.5023);
  const Eigen::AngleAxisd aa(*R);
  EXPECT_NEAR(aa.angle(), std::hypot(yaw_rate_integral, 0.05 * (1.2011 - 0.5023)), 2e-4);
  EXPECT_GT(aa.axis().z(), 0.95);
  // Without the bias, 0.002 rad/s x 0.6988 s more yaw.
  const Eigen::AngleAxisd biased(*log.rotationBetween(0.5023, 1.2011, Eigen::Vector3d::Zero()));
  EXPECT_NEAR(biased.angle() - aa.angle(), 0.002 * 0.6988, 5e-5);
  std::ofstream(dir + "/bad.txt") << "0 0 0 0 0 0 9.8\n0.005 0 0 x 0 0 9.8\n";
  try {
    ImuLog::read(dir + "/bad.txt");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.txt:2"), std::string::npos) << e.what();
  }
}

TEST(PointMap, PlyRoundTripAndNearest) {
  std::vector<MapPoint> pts(100);
  for (int i = 0; i < 100; ++i) {
    pts[i].position = Eigen::Vector3f(0.01f * i, 0.5f, -0.25f);
    pts[i].normal = Eigen::Vector3f::UnitZ();
    pts[i].rgb = {std::uint8_t(i), 7, 200};
    pts[i].observations = 3 + i;
    pts[i].spread_m = 0.001f * float(i);
    pts[i].frames = 1 + i % 4;
  }
  const std::string path = testing::tempDir("ply") + "/map.ply";
  writePly(path, pts);
  const auto back = readPly(path);
  ASSERT_EQ(back.size(), pts.size());
  for (int i = 0; i < 100; ++i) {
    EXPECT_EQ(back[i].position, pts[i].position);
    EXPECT_EQ(back[i].normal, pts[i].normal);
    EXPECT_EQ(back[i].rgb, pts[i].rgb);
    EXPECT_EQ(back[i].observations, pts[i].observations);
    EXPECT_EQ(back[i].spread_m, pts[i].spread_m);
    EXPECT_EQ(back[i].frames, pts[i].frames);
  }
  const PointMap map(back);
  std::size_t k;
  double d2;
  ASSERT_TRUE(map.nearest({0.304, 0.5, -0.25}, 0.01, &k, &d2));
  EXPECT_EQ(k, 30u);
  EXPECT_FALSE(map.nearest({0.3, 0.6, -0.25}, 0.05, &k, &d2));

  std::ofstream(path, std::ios::binary | std::ios::trunc)
      << "ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\n"
         "property float y\nproperty float z\nend_header\n" << "short";
  EXPECT_THROW(readPly(path), InputError);
}

// A map written as its points come is the file writePly writes for them all at once, and
// nothing lands before commit().
TEST(PointMap, StreamedPlyIsTheSameFile) {
  std::vector<MapPoint> pts(2500);
  for (int i = 0; i < 2500; ++i) {
    pts[i].position = Eigen::Vector3f(0.002f * i, 0.1f * (i % 7), -0.25f);
    pts[i].normal = Eigen::Vector3f::UnitZ();
    pts[i].rgb = {std::uint8_t(i % 251), 7, 200};
    pts[i].observations = 1 + i;
    pts[i].frames = 1 + i % 3;
  }
  const std::string dir = testing::tempDir("ply_stream");
  writePly(dir + "/whole.ply", pts);
  {
    PlyMapWriter w(dir + "/streamed.ply");
    for (std::size_t a = 0; a < pts.size(); a += 999)
      w.append(std::vector<MapPoint>(pts.begin() + a, pts.begin() + std::min(pts.size(), a + 999)));
    EXPECT_FALSE(std::filesystem::exists(dir + "/streamed.ply"));
    EXPECT_EQ(w.size(), pts.size());
    w.commit();
  }
  auto bytes = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  EXPECT_EQ(bytes(dir + "/streamed.ply"), bytes(dir + "/whole.ply"));
  EXPECT_EQ(readPly(dir + "/streamed.ply").size(), pts.size());
  {
    PlyMapWriter abandoned(dir + "/abandoned.ply");
    abandoned.append(pts);
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/abandoned.ply"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/abandoned.ply.partial"));
}

// A prior map read by region from its PLY gives what filtering all its points would, in the
// map's order; read in the order scanbench writes (along the track), a region reads only the
// blocks around it, in any other order more of them but the same points. Malformed maps are
// refused naming the file.
TEST(PriorMap, RegionsReadFromThePlyAreTheMapsOwn) {
  const std::size_t n = 5 * PriorMap::kBlockPoints + 123;
  std::vector<MapPoint> along(n);
  for (std::size_t i = 0; i < n; ++i) {
    along[i].position = Eigen::Vector3f(1e-4f * float(i), 0.01f * float(i % 37), 0.001f * float(i % 5));
    along[i].normal = Eigen::Vector3f::UnitZ();
    along[i].observations = std::uint32_t(1 + i % 9);
    along[i].frames = std::uint32_t(i % 4);
  }
  std::vector<MapPoint> shuffled(n);  // from both ends in turn: every block spans the map
  for (std::size_t i = 0; i < n; ++i) shuffled[i] = along[i % 2 == 0 ? i / 2 : n - 1 - i / 2];
  const std::string dir = testing::tempDir("prior_map");
  const Eigen::AlignedBox2d box(Eigen::Vector2d(10.0, 0.05), Eigen::Vector2d(17.5, 0.2));
  std::size_t reads[2] = {0, 0};
  for (int k = 0; k < 2; ++k) {
    const std::vector<MapPoint>& pts = k == 0 ? along : shuffled;
    writePly(dir + "/map.ply", pts);
    const PriorMap file = PriorMap::open(dir + "/map.ply");
    const PriorMap held(pts);
    EXPECT_EQ(file.size(), n);
    EXPECT_EQ(file.heldPoints(), nullptr);
    ASSERT_NE(held.heldPoints(), nullptr);
    EXPECT_NEAR(file.bounds().max().x(), 1e-4 * double(n - 1), 1e-4);
    std::vector<MapPoint> expected;
    for (const MapPoint& p : pts)
      if (box.contains(p.position.head<2>().cast<double>())) expected.push_back(p);
    ASSERT_GT(expected.size(), 1000u);
    for (const PriorMap* m : {&file, &held}) {
      const std::vector<MapPoint> got = m->region(box);
      ASSERT_EQ(got.size(), expected.size());
      for (std::size_t i = 0; i < got.size(); ++i) {
        ASSERT_EQ(got[i].position, expected[i].position) << i;
        ASSERT_EQ(got[i].observations, expected[i].observations) << i;
        ASSERT_EQ(got[i].frames, expected[i].frames) << i;
      }
    }
    reads[k] = file.blocksRead();
    std::size_t all = 0;
    file.forEachBlock([&](const std::vector<MapPoint>& b) { all += b.size(); });
    EXPECT_EQ(all, n);
  }
  EXPECT_LE(reads[0], 2u);  // 7.5 m of the 60 m: the one or two blocks it spans
  EXPECT_EQ(reads[1], 6u);
  // No normals, no points, not a PLY: refused, naming the file.
  std::ofstream(dir + "/bare.ply") << "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                                      "property float z\nend_header\n0 0 0\n";
  std::ofstream(dir + "/empty.ply") << "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
                                       "property float z\nend_header\n";
  std::ofstream(dir + "/junk.ply") << "not a ply";
  std::ofstream(dir + "/huge.ply") << "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n"
                                      "property float x\nproperty float y\nproperty float z\nend_header\n0123456789ab";
  for (const char* f : {"bare.ply", "empty.ply", "junk.ply", "absent.ply", "huge.ply"}) {
    try {
      PriorMap::open(dir + "/" + f);
      ADD_FAILURE() << f << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(f), std::string::npos) << e.what();
    }
  }
}

// A voxel counts the frames whose points it averaged: each integrate() call is one frame, however
// many of its pixels fall in the voxel.
TEST(VoxelAccumulator, CountsTheFramesThatSawEachVoxel) {
  OrganizedCloud cloud;
  cloud.width = 2, cloud.height = 1;
  cloud.points = {Eigen::Vector3f(0.0011f, 0.0011f, 0.0011f), Eigen::Vector3f(0.0012f, 0.0012f, 0.0012f)};
  cloud.normals.assign(2, Eigen::Vector3f::UnitZ());
  cloud.valid = cloud.has_normal = {1, 1};
  cloud.edge_normal = cloud.planar = {0, 0};
  VoxelAccumulator acc(0.005);
  acc.integrate(cloud, Eigen::Isometry3d::Identity(), 1);  // both pixels: one voxel, one frame
  Eigen::Isometry3d moved = Eigen::Isometry3d::Identity();
  moved.translation().x() = 0.01;  // the next frame sees the first voxel and another
  acc.integrate(cloud, Eigen::Isometry3d::Identity(), 1);
  acc.integrate(cloud, moved, 1);
  const auto pts = acc.points();
  ASSERT_EQ(pts.size(), 2u);
  EXPECT_EQ(pts[0].observations, 4u);
  EXPECT_EQ(pts[0].frames, 2u);
  EXPECT_EQ(pts[1].observations, 2u);
  EXPECT_EQ(pts[1].frames, 1u);
}


// A camera 0.7 m above a plane, moving 5 m along x: finishing the tiles out of its reach after
// every frame gives the very points of keeping them all open, with a fraction of them open at
// any time; coming back to a finished tile opens it again, and says so.
TEST(VoxelAccumulator, FinishedTilesGiveTheSamePointsWithFewOpen) {
  OrganizedCloud cloud;
  cloud.width = 121, cloud.height = 121;
  for (int v = 0; v < cloud.height; ++v)
    for (int u = 0; u < cloud.width; ++u) {
      const float x = 0.01f * (u - 60) + 0.0013f * float((u * 7 + v * 3) % 5), y = 0.01f * (v - 60);
      cloud.points.emplace_back(x, y, -0.7f + 0.002f * std::sin(7.0f * x + 3.0f * y));
    }
  const std::size_t n = cloud.points.size();
  cloud.normals.assign(n, Eigen::Vector3f::UnitZ());
  cloud.valid.assign(n, 1), cloud.has_normal.assign(n, 1);
  cloud.edge_normal.assign(n, 0), cloud.planar.assign(n, 1);
  VoxelAccumulator all(0.005), tiled(0.005);
  std::size_t most_open = 0;
  auto pose = [](double x) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(x, 0.0, 0.7);
    return T;
  };
  for (int k = 0; k <= 100; ++k) {
    const Eigen::Isometry3d T = pose(0.05 * k);
    all.integrate(cloud, T, 1);
    tiled.integrate(cloud, T, 1);
    tiled.finishOutOfReach({T.translation()});
    most_open = std::max(most_open, tiled.openVoxels());
  }
  EXPECT_EQ(tiled.reopenedVoxels(), 0u);
  ASSERT_EQ(tiled.size(), all.size());
  EXPECT_LT(most_open, all.size() / 2);
  auto sorted = [](std::vector<MapPoint> p) {
    std::sort(p.begin(), p.end(), [](const MapPoint& a, const MapPoint& b) {
      return std::make_tuple(a.position.x(), a.position.y(), a.position.z()) <
             std::make_tuple(b.position.x(), b.position.y(), b.position.z());
    });
    return p;
  };
  const std::vector<MapPoint> a = sorted(all.points()), b = sorted(tiled.takePoints());
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].position, b[i].position) << i;
    ASSERT_EQ(a[i].normal, b[i].normal) << i;
    ASSERT_EQ(a[i].observations, b[i].observations) << i;
    ASSERT_EQ(a[i].frames, b[i].frames) << i;
    ASSERT_EQ(a[i].spread_m, b[i].spread_m) << i;
  }
  EXPECT_EQ(tiled.size(), 0u);  // taken

  // Two cameras 1.5 m apart, the second at half the rate: finished against both cameras' last
  // places, no tile is finished before the second camera is done with it; against the
  // cameras of the frame alone, the second camera's tiles are finished under it.
  for (const bool last_places : {true, false}) {
    VoxelAccumulator rig(0.005), whole(0.005);
    for (int k = 0; k <= 60; ++k) {
      const Eigen::Isometry3d T0 = pose(0.05 * k);
      Eigen::Isometry3d T1 = T0;
      T1.translation().y() += 1.5;
      std::vector<Eigen::Vector3d> origins = {T0.translation()};
      rig.integrate(cloud, T0, 1), whole.integrate(cloud, T0, 1);
      if (k % 2 == 0) {
        rig.integrate(cloud, T1, 1), whole.integrate(cloud, T1, 1);
        origins.push_back(T1.translation());
      } else if (last_places) {
        origins.push_back(pose(0.05 * (k - 1)).translation() + Eigen::Vector3d(0, 1.5, 0));
      }
      rig.finishOutOfReach(origins);
    }
    if (last_places) {
      EXPECT_EQ(rig.reopenedVoxels(), 0u);
      EXPECT_EQ(rig.points().size(), whole.size());
    } else {
      EXPECT_GT(rig.reopenedVoxels(), 0u);
    }
  }

  // Out and back: the first tiles were finished, so the way back opens them again.
  VoxelAccumulator back(0.005);
  for (int k : {0, 40, 80, 0}) {
    back.integrate(cloud, pose(0.05 * k), 1);
    back.finishOutOfReach({pose(0.05 * k).translation()});
  }
  EXPECT_GT(back.reopenedVoxels(), 0u);
}

}  // namespace
}  // namespace scanbench
