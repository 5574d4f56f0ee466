// Real capture in place of the simulator: plain TUM RGB-D directories, calibrations as real
// rigs store them, ROS bags as kinect2_bridge records them, and bags round-tripping datasets.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <rosbag/bag.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>

#include "TestWorlds.hpp"
#include "core/CalibrationFormats.hpp"
#include "core/Error.hpp"
#include "core/Rosbag.hpp"
#include "core/TumDataset.hpp"

namespace scanbench {
namespace {

namespace fs = std::filesystem;

template <typename F>
std::string inputError(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

/// A freiburg-style recording: rgb/ and depth/ at the top, depth in TUM's 5000 per metre,
/// color stamps a few ms off depth's, a mocap ground truth at its own rate.
std::string plainTum(const std::string& name, int width, int height) {
  const std::string dir = testing::tempDir(name);
  fs::create_directories(dir + "/rgb");
  fs::create_directories(dir + "/depth");
  std::ofstream depth_txt(dir + "/depth.txt"), rgb_txt(dir + "/rgb.txt"), gt(dir + "/groundtruth.txt");
  depth_txt << "# depth maps\n# file: 'rgbd_dataset_freiburg1_xyz.bag'\n# timestamp filename\n";
  rgb_txt << "# color images\n# file: 'rgbd_dataset_freiburg1_xyz.bag'\n# timestamp filename\n";
  gt << "# ground truth trajectory\n# timestamp tx ty tz qx qy qz qw\n";
  for (int k = 0; k < 3; ++k) {
    const std::string td = formatTimestamp(1305031102.160407 + 0.0333 * k);
    const std::string tc = formatTimestamp(1305031102.175304 + 0.0333 * k);
    cv::Mat depth(height, width, CV_16UC1, cv::Scalar(5000 + 1000 * k));
    depth.at<uint16_t>(0, 0) = 0;
    cv::imwrite(dir + "/depth/" + td + ".png", depth);
    cv::imwrite(dir + "/rgb/" + tc + ".png", cv::Mat(height, width, CV_8UC3, cv::Scalar(10 * k, 20, 30)));
    depth_txt << td << " depth/" << td << ".png\n";
    rgb_txt << tc << " rgb/" << tc << ".png\n";
  }
  for (int k = 0; k < 20; ++k)
    gt << formatTimestamp(1305031102.1 + 0.01 * k) << " " << 0.01 * k << " 0 1.5 0 0 0 1\n";
  return dir;
}

TEST(RealCapture, PlainTumDirectoryReadsWithIntrinsicsFromTheCommandLine) {
  const std::string dir = plainTum("plaintum", 640, 480);
  EXPECT_NE(inputError([&] { TumDatasetReader r(dir, SourceOptions{}); }).find("--intrinsics"), std::string::npos);
  SourceOptions o;
  o.intrinsics = std::array<double, 4>{525.0, 525.0, 319.5, 239.5};
  const auto source = openFrameSource(dir, o);
  ASSERT_EQ(source->size(), 3u);
  const PinholeCamera& k = source->calibration().cameras.at(0).intrinsics;
  EXPECT_EQ(k.width, 640);
  EXPECT_EQ(k.height, 480);
  EXPECT_DOUBLE_EQ(k.fx, 525.0);
  EXPECT_FALSE(k.hasDistortion());
  const RigFrame f = source->read(2);
  EXPECT_DOUBLE_EQ(f.frames[0].t, std::stod(formatTimestamp(1305031102.160407 + 0.0666)));
  EXPECT_FLOAT_EQ(f.frames[0].depth_m.at<float>(5, 5), 7000.0f / 5000.0f);  // TUM's 5000 per metre
  EXPECT_EQ(f.frames[0].depth_m.at<float>(0, 0), 0.0f);
  EXPECT_EQ(f.frames[0].bgr.at<cv::Vec3b>(1, 1), cv::Vec3b(20, 20, 30));  // associated at +15 ms
  EXPECT_EQ(source->groundTruth(0).size(), 20u);
  // Millimetre depth: the scale from the command line.
  o.depth_scale = 1000.0;
  EXPECT_FLOAT_EQ(openFrameSource(dir, o)->read(0).frames[0].depth_m.at<float>(5, 5), 5.0f);
  // A tolerance tighter than the color's offset leaves the frames grey.
  o.association_tolerance_s = 0.01;
  EXPECT_EQ(openFrameSource(dir, o)->read(0).frames[0].bgr.at<cv::Vec3b>(1, 1), cv::Vec3b(128, 128, 128));
}

TEST(RealCapture, CameraInfoYamlGivesTheIntrinsicsAndTheirSizeIsChecked) {
  const std::string dir = plainTum("camerainfo", 640, 480);
  const std::string info = dir + "/camera_info.yaml";
  std::ofstream(info) << "image_width: 640\nimage_height: 480\ncamera_name: depth\n"
                         "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [517.3, 0, 318.6, 0, 516.5, 255.3, 0, 0, 1]\n"
                         "distortion_model: plumb_bob\n"
                         "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0.2624, -0.9531, -0.0054, 0.0026, 1.1633]\n"
                         "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n";
  const RigCalibration rig = loadCalibrationFile(info);
  ASSERT_EQ(rig.cameras.size(), 1u);
  EXPECT_DOUBLE_EQ(rig.cameras[0].intrinsics.fy, 516.5);
  EXPECT_DOUBLE_EQ(rig.cameras[0].intrinsics.p1, -0.0054);
  EXPECT_DOUBLE_EQ(rig.cameras[0].intrinsics.k3, 1.1633);
  SourceOptions o;
  o.calibration_path = info;
  EXPECT_EQ(openFrameSource(dir, o)->read(0).frames[0].depth_m.cols, 640);
  // The same calibration on 512x424 frames: an error naming the frame's file and both sizes.
  const std::string small = plainTum("camerainfo_small", 512, 424);
  const std::string e = inputError([&] { openFrameSource(small, o)->read(0); });
  EXPECT_NE(e.find(small + "/depth/"), std::string::npos) << e;
  EXPECT_NE(e.find("512x424"), std::string::npos) << e;
  EXPECT_NE(e.find("640x480"), std::string::npos) << e;
  std::ofstream(dir + "/bad.yaml") << "image_width: 640\nimage_height: 480\ncamera_matrix: {data: [1, 2, 3]}\n";
  EXPECT_NE(inputError([&] { loadCalibrationFile(dir + "/bad.yaml"); }).find("9 values"), std::string::npos);
  std::ofstream(dir + "/other.yaml") << "hello: 1\n";
  EXPECT_NE(inputError([&] { loadCalibrationFile(dir + "/other.yaml"); }).find("not a calibration"), std::string::npos);
}

TEST(RealCapture, Iai_kinect2CalibrationFolder) {
  const std::string dir = testing::tempDir("iai");
  const auto write = [&](const std::string& name, const std::function<void(cv::FileStorage&)>& f) {
    cv::FileStorage fs(dir + "/" + name, cv::FileStorage::WRITE);
    f(fs);
  };
  write("calib_ir.yaml", [](cv::FileStorage& fs) {
    fs << "cameraMatrix" << (cv::Mat_<double>(3, 3) << 365.1, 0, 257.2, 0, 365.3, 203.9, 0, 0, 1);
    fs << "distortionCoefficients" << (cv::Mat_<double>(1, 5) << 0.09, -0.27, 0.001, -0.002, 0.095);
  });
  EXPECT_FALSE(loadCalibrationFile(dir).cameras[0].color);  // depth camera alone
  write("calib_color.yaml", [](cv::FileStorage& fs) {
    fs << "cameraMatrix" << (cv::Mat_<double>(3, 3) << 1060.7, 0, 956.2, 0, 1061.8, 537.1, 0, 0, 1);
    fs << "distortionCoefficients" << (cv::Mat_<double>(1, 5) << 0.04, -0.05, 0, 0, 0.01);
  });
  EXPECT_NE(inputError([&] { loadCalibrationFile(dir); }).find("calib_pose.yaml"), std::string::npos);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitY()).toRotationMatrix();
  write("calib_pose.yaml", [&](cv::FileStorage& fs) {
    cv::Mat r(3, 3, CV_64F);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r.at<double>(i, j) = R(i, j);
    fs << "rotation" << r << "translation" << (cv::Mat_<double>(3, 1) << -0.052, 0.0003, 0.0011);
  });
  write("calib_depth.yaml", [](cv::FileStorage& fs) { fs << "depthShift" << -18.7; });
  double shift = 0;
  const RigCalibration rig = loadCalibrationFile(dir, &shift);
  const CameraCalibration& cam = rig.cameras.at(0);
  EXPECT_EQ(cam.intrinsics.width, 512);
  EXPECT_DOUBLE_EQ(cam.intrinsics.cx, 257.2);
  EXPECT_DOUBLE_EQ(cam.intrinsics.p2, -0.002);
  ASSERT_TRUE(cam.color);
  EXPECT_EQ(cam.color->intrinsics.width, 1920);
  EXPECT_DOUBLE_EQ(cam.color->intrinsics.fy, 1061.8);
  // calib_pose takes depth coordinates to color's: the color camera sits at -R^T t in depth's.
  const Eigen::Vector3d t(-0.052, 0.0003, 0.0011);
  EXPECT_TRUE(cam.color->T_depth_color.translation().isApprox(-R.transpose() * t, 1e-12));
  EXPECT_DOUBLE_EQ(shift, -18.7);
  EXPECT_NE(inputError([&] { loadCalibrationFile(testing::tempDir("iai_empty")); }).find("calib_ir.yaml"),
            std::string::npos);
}

RigFrame frameOf(int index, const RigCalibration& rig) {
  RigFrame f;
  f.index = index;
  for (std::size_t c = 0; c < rig.cameras.size(); ++c) {
    const auto& K = rig.cameras[c].intrinsics;
    Frame fr;
    fr.t = 20.0 + 0.5 * index + 0.003 * c;
    fr.camera = int(c);
    fr.depth_m = cv::Mat(K.height, K.width, CV_32FC1);
    cv::randu(fr.depth_m, 0.5, 4.5);
    fr.depth_m.at<float>(3, 3) = 0.0f;
    if (const auto& cc = rig.cameras[c].color) {  // the color camera's own image, JPEG
      fr.color = cv::Mat(cc->intrinsics.height, cc->intrinsics.width, CV_8UC3);
      cv::randu(fr.color, 0, 255);
      fr.t_color = fr.t + 0.004;
    } else {
      fr.bgr = cv::Mat(K.height, K.width, CV_8UC3);
      cv::randu(fr.bgr, 0, 255);
    }
    f.frames.push_back(fr);
  }
  return f;
}

/// Two cameras: one with a color camera (raw JPEG, registered on reading), one registered.
std::string writeDataset(const std::string& dir, double depth_scale) {
  RigCalibration rig = testing::railRig(buildRailWorld(testing::tinyTrack()));
  rig.depth_scale = depth_scale;
  ColorCameraCalibration cc;
  cc.intrinsics = PinholeCamera{};
  cc.intrinsics.width = 320, cc.intrinsics.height = 180;
  cc.intrinsics.fx = cc.intrinsics.fy = 280;
  cc.intrinsics.cx = 160, cc.intrinsics.cy = 90;
  cc.intrinsics.k1 = cc.intrinsics.k2 = cc.intrinsics.k3 = 0;
  cc.T_depth_color.translation() = Eigen::Vector3d(0.052, 0, 0);
  rig.cameras[0].color = cc;
  TumDatasetWriter writer(dir, rig);
  for (int k = 0; k < 3; ++k) {
    std::vector<Eigen::Isometry3d> poses = {rig.cameras[0].T_cart_cam, rig.cameras[1].T_cart_cam};
    poses[0].translation().x() += 0.05 * k;
    writer.write(frameOf(k, rig), &poses);
  }
  writer.finish();
  return dir;
}

void expectSameFrames(const FrameSource& a, const FrameSource& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    const RigFrame fa = a.read(i), fb = b.read(i);
    ASSERT_EQ(fa.frames.size(), fb.frames.size());
    for (std::size_t c = 0; c < fa.frames.size(); ++c) {
      EXPECT_NEAR(fa.frames[c].t, fb.frames[c].t, 1e-9);
      EXPECT_EQ(cv::norm(fa.frames[c].depth_m, fb.frames[c].depth_m, cv::NORM_INF), 0.0) << "frame " << i;
      EXPECT_EQ(cv::norm(fa.frames[c].bgr, fb.frames[c].bgr, cv::NORM_INF), 0.0) << "frame " << i;
    }
  }
}

TEST(RealCapture, BagRoundTripsADatasetFrameForFrame) {
  const std::string root = testing::tempDir("bagroundtrip");
  for (const auto& [encoding, scale] : {std::pair<std::string, double>{"32FC1", 5000.0}, {"16UC1", 1000.0}}) {
    SCOPED_TRACE(encoding);
    const TumDatasetReader tum(writeDataset(root + "/tum_" + encoding, scale));
    const std::string bag = root + "/" + encoding + ".bag";
    RosbagWriteOptions wo;
    wo.depth_encoding = encoding;
    writeRosbag(tum, bag, wo);
    EXPECT_FALSE(fs::exists(bag + ".partial"));
    const RosbagReader reader({bag});
    ASSERT_EQ(reader.topics().size(), 2u);
    EXPECT_EQ(reader.topics()[0].depth, "/cam0/sd/image_depth");
    EXPECT_EQ(reader.topics()[0].color, "/cam0/hd/image_color/compressed");
    EXPECT_EQ(reader.topics()[1].color, "/cam1/sd/image_color_rect");
    EXPECT_TRUE(reader.calibration().cameras[1].T_cart_cam.isApprox(tum.calibration().cameras[1].T_cart_cam, 1e-12));
    expectSameFrames(tum, reader);
    const Trajectory gt = reader.groundTruth(0), gt_tum = tum.groundTruth(0);
    ASSERT_EQ(gt.size(), 3u);
    EXPECT_TRUE(gt[2].T.isApprox(gt_tum[2].T, 1e-12));
    // And back to a dataset: the same frames again, the color camera's JPEG bytes unchanged.
    const std::string back = root + "/back_" + encoding;
    EXPECT_EQ(convertRosbag(reader, back), 3u);
    const TumDatasetReader again(back);
    expectSameFrames(tum, again);
    const auto read = [](const std::string& p) {
      std::ifstream in(p, std::ios::binary);
      return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    };
    EXPECT_EQ(read(*tum.files(1, 0).color_path), read(*again.files(1, 0).color_path));
    EXPECT_EQ(again.groundTruth(1).size(), 3u);
  }
}

/// A bag as iai_kinect2's kinect2_bridge records it: sd depth in mm with its camera_info,
/// registered color compressed, stamps in the header (the bag's receipt times are later).
std::string kinect2BridgeBag(const std::string& path, int frames, const std::string& depth_encoding = "16UC1",
                             int depth_width = 512, const std::string& base = "/kinect2") {
  rosbag::Bag bag(path, rosbag::bagmode::Write);
  for (int k = 0; k < frames; ++k) {
    std_msgs::Header h;
    h.stamp = ros::Time(1600000000.0 + 0.1 * k);
    h.seq = k;
    h.frame_id = "kinect2_ir_optical_frame";
    const ros::Time received = h.stamp + ros::Duration(0.03);
    sensor_msgs::Image depth;
    depth.header = h;
    depth.width = depth_width, depth.height = 424;
    depth.encoding = depth_encoding;
    depth.step = depth.width * 2;
    cv::Mat mm(424, depth_width, CV_16UC1, cv::Scalar(800 + k));
    depth.data.assign(mm.ptr<uint8_t>(), mm.ptr<uint8_t>() + mm.total() * 2);
    bag.write(base + "/sd/image_depth_rect", received, depth);
    sensor_msgs::CameraInfo info;
    info.header = h;
    info.width = 512, info.height = 424;
    info.distortion_model = "plumb_bob";
    info.D = {0, 0, 0, 0, 0};
    info.K = {365.5, 0, 254.9, 0, 365.5, 205.4, 0, 0, 1};
    bag.write(base + "/sd/camera_info", received, info);
    sensor_msgs::CompressedImage color;
    color.header = h;
    color.header.stamp = h.stamp + ros::Duration(0.002);
    color.format = "bgr8; jpeg compressed bgr8";
    cv::imencode(".jpg", cv::Mat(424, 512, CV_8UC3, cv::Scalar(40, 80, 120)), color.data);
    bag.write(base + "/sd/image_color_rect/compressed", received + ros::Duration(0.01), color);
  }
  bag.close();
  return path;
}

TEST(RealCapture, Kinect2BridgeBagReadsInMillimetresWithCameraInfo) {
  const std::string dir = testing::tempDir("kinect2bag");
  const RosbagReader reader({kinect2BridgeBag(dir + "/k2.bag", 4)});
  ASSERT_EQ(reader.size(), 4u);
  EXPECT_EQ(reader.calibration().cameras[0].name, "kinect2");
  EXPECT_DOUBLE_EQ(reader.calibration().cameras[0].intrinsics.fx, 365.5);
  EXPECT_EQ(reader.topics()[0].color, "/kinect2/sd/image_color_rect/compressed");
  const RigFrame f = reader.read(2);
  EXPECT_NEAR(f.frames[0].t, 1600000000.2, 1e-6);  // the header's stamp, not the receipt time
  EXPECT_FLOAT_EQ(f.frames[0].depth_m.at<float>(100, 100), 0.802f);
  const cv::Vec3b c = f.frames[0].bgr.at<cv::Vec3b>(200, 200);
  EXPECT_NEAR(c[2], 120, 3);
  // Converted: millimetres stay millimetres (depth scale 1000), exactly.
  const std::string ds = dir + "/dataset";
  convertRosbag(reader, ds);
  const TumDatasetReader tum(ds);
  EXPECT_DOUBLE_EQ(tum.calibration().depth_scale, 1000.0);
  EXPECT_EQ(cv::imread(tum.files(3, 0).depth_path, cv::IMREAD_UNCHANGED).at<uint16_t>(7, 7), 803);
  expectSameFrames(reader, tum);
}

TEST(RealCapture, BadBagsGiveErrorsNamingTheBagTopicAndMessage) {
  const std::string dir = testing::tempDir("badbags");
  const std::string good = kinect2BridgeBag(dir + "/good.bag", 3);
  // Truncated: the end of the file (with its index) is gone.
  {
    std::ifstream in(good, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(dir + "/truncated.bag", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
    std::ofstream(dir + "/garbage.bag", std::ios::binary) << "not a bag at all";
  }
  for (const char* name : {"/truncated.bag", "/garbage.bag"}) {
    const std::string e = inputError([&] { RosbagReader r({dir + name}); });
    EXPECT_NE(e.find(dir + name), std::string::npos) << e;
  }
  // No depth topic: the message lists what the bag has.
  {
    rosbag::Bag bag(dir + "/nodepth.bag", rosbag::bagmode::Write);
    sensor_msgs::CameraInfo info;
    info.header.stamp = ros::Time(5.0);
    bag.write("/kinect2/sd/camera_info", ros::Time(5.0), info);
  }
  const std::string e1 = inputError([&] { RosbagReader r({dir + "/nodepth.bag"}); });
  EXPECT_NE(e1.find("no depth topic"), std::string::npos) << e1;
  EXPECT_NE(e1.find("/kinect2/sd/camera_info"), std::string::npos) << e1;
  // Depth of another size than its camera_info: names the topic and message.
  const RosbagReader wide({kinect2BridgeBag(dir + "/wide.bag", 2, "16UC1", 640)});
  const std::string e2 = inputError([&] { wide.read(1); });
  EXPECT_NE(e2.find("/kinect2/sd/image_depth_rect message 1"), std::string::npos) << e2;
  EXPECT_NE(e2.find("640x424"), std::string::npos) << e2;
  // An encoding depth cannot be in.
  const RosbagReader rgb({kinect2BridgeBag(dir + "/rgb.bag", 1, "rgb8")});
  EXPECT_NE(inputError([&] { rgb.read(0); }).find("depth encoding 'rgb8'"), std::string::npos);
  // One camera's recording split over two bags is one camera.
  EXPECT_EQ(RosbagReader({good, kinect2BridgeBag(dir + "/more.bag", 2)}).size(), 5u);
  // Two cameras, a bag each, and nothing saying where they are on the rig.
  const std::string e3 =
      inputError([&] { RosbagReader r({good, kinect2BridgeBag(dir + "/b.bag", 1, "16UC1", 512, "/kinect2_b")}); });
  EXPECT_NE(e3.find("2 cameras and no calibration"), std::string::npos) << e3;
  std::ofstream(dir + "/info.yaml") << "nothing: here\n";
  SourceOptions o;
  o.calibration_path = dir + "/info.yaml";
  EXPECT_NE(inputError([&] { RosbagReader r({good}, o); }).find(dir + "/info.yaml"), std::string::npos);
}

}  // namespace
}  // namespace scanbench
