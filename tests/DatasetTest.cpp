// Datasets round-trip through the TUM layout; corrupt files give errors naming the file.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "TestWorlds.hpp"
#include "core/Error.hpp"
#include "core/PointMap.hpp"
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

TEST(PointMap, PlyRoundTripAndNearest) {
  std::vector<MapPoint> pts(100);
  for (int i = 0; i < 100; ++i) {
    pts[i].position = Eigen::Vector3f(0.01f * i, 0.5f, -0.25f);
    pts[i].normal = Eigen::Vector3f::UnitZ();
    pts[i].rgb = {std::uint8_t(i), 7, 200};
  }
  const std::string path = testing::tempDir("ply") + "/map.ply";
  writePly(path, pts);
  const auto back = readPly(path);
  ASSERT_EQ(back.size(), pts.size());
  for (int i = 0; i < 100; ++i) {
    EXPECT_EQ(back[i].position, pts[i].position);
    EXPECT_EQ(back[i].normal, pts[i].normal);
    EXPECT_EQ(back[i].rgb, pts[i].rgb);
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

}  // namespace
}  // namespace scanbench
