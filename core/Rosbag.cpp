#include "core/Rosbag.hpp"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <geometry_msgs/PoseStamped.h>
#include <map>
#include <mutex>
#include <nav_msgs/Odometry.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <std_msgs/String.h>

#include "core/AtomicFile.hpp"
#include "core/CalibrationFormats.hpp"
#include "core/Error.hpp"

namespace fs = std::filesystem;

namespace scanbench {

namespace {

constexpr const char* kCalibrationTopic = "/scanbench/calibration";
constexpr const char* kOdometryTopic = "/cart/odom";
constexpr const char* kImuTopic = "/cart/imu";

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

/// A ROS time in seconds, to the microsecond: the resolution of this project's TUM files, so
/// that a bag and the dataset it was written from give the same doubles (N / 1e6 is the double
/// nearest the decimal, as parsing "S.UUUUUU" gives; sec + 1e-9 nsec can differ in the last bit).
double seconds(const ros::Time& t) {
  const long long us = static_cast<long long>(t.sec) * 1000000LL + (static_cast<long long>(t.nsec) + 500) / 1000;
  return static_cast<double>(us) / 1e6;
}

std::string stampText(const ros::Time& t) { return formatTimestamp(seconds(t)); }

/// Depth topics by preference: rectified before raw, the depth's own resolution before the
/// color's (kinect2_bridge's names).
const std::vector<std::string>& depthSuffixes() {
  static const std::vector<std::string> s = {"/sd/image_depth_rect", "/sd/image_depth", "/qhd/image_depth_rect",
                                             "/hd/image_depth_rect"};
  return s;
}

}  // namespace

struct RosbagReader::Impl {
  std::vector<std::string> paths;
  std::vector<std::unique_ptr<rosbag::Bag>> bags;
  SourceOptions options;
  RigCalibration calibration;
  std::vector<CameraTopics> topics;
  // Per camera: the depth messages in time order, the color messages in time order.
  std::vector<std::vector<rosbag::MessageInstance>> depth, color;
  std::vector<std::vector<double>> depth_t;  // the depth messages' header stamps
  std::vector<std::vector<double>> color_t;
  std::vector<Trajectory> truth;
  std::optional<WheelOdometry> odometry;
  std::optional<ImuLog> imu;
  double units_per_m = 1000.0;
  RigSchedule schedule;  // rig frames from the depth messages' stamps (groupRigFrames)
  std::size_t size = 0;
  mutable std::mutex mutex;  // rosbag::Bag reads are not thread-safe

  std::string where() const {
    std::string w;
    for (const auto& p : paths) w += (w.empty() ? "" : ", ") + p;
    return w;
  }
  std::string messageWhere(const rosbag::MessageInstance& m, std::size_t k) const {
    return where() + ": " + m.getTopic() + " message " + std::to_string(k) + " (t=" + stampText(m.getTime()) + ")";
  }
  template <typename Msg>
  boost::shared_ptr<Msg> instantiate(const rosbag::MessageInstance& m, std::size_t k) const {
    boost::shared_ptr<Msg> msg;
    try {
      msg = m.instantiate<Msg>();
    } catch (const std::exception& e) {
      throw InputError(messageWhere(m, k) + ": unreadable message (" + e.what() + ")");
    }
    if (!msg) throw InputError(messageWhere(m, k) + ": not a " + std::string(ros::message_traits::datatype<Msg>()));
    return msg;
  }
};

namespace {

/// The stamp a message was taken at: its header's, or the bag's receipt time when unset.
template <typename Msg>
double stampOf(const Msg& msg, const rosbag::MessageInstance& m) {
  return msg.header.stamp.isZero() ? seconds(m.getTime()) : seconds(msg.header.stamp);
}

double headerStamp(const rosbag::MessageInstance& m) {
  if (auto im = m.instantiate<sensor_msgs::Image>()) return stampOf(*im, m);
  if (auto cm = m.instantiate<sensor_msgs::CompressedImage>()) return stampOf(*cm, m);
  return seconds(m.getTime());
}

}  // namespace

RosbagReader::RosbagReader(std::vector<std::string> bags, const SourceOptions& options)
    : impl_(std::make_unique<Impl>()) {
  Impl& I = *impl_;
  I.paths = std::move(bags);
  I.options = options;
  if (I.paths.empty()) throw InputError("no bag given");
  for (const auto& p : I.paths) {
    auto bag = std::make_unique<rosbag::Bag>();
    try {
      bag->open(p, rosbag::bagmode::Read);
    } catch (const std::exception& e) {
      throw InputError(p + ": not a readable ROS bag (" + e.what() + ")");
    }
    I.bags.push_back(std::move(bag));
  }
  // Topics and their types, over every bag.
  std::map<std::string, std::string> types;
  for (std::size_t b = 0; b < I.bags.size(); ++b) {
    rosbag::View all(*I.bags[b]);
    for (const rosbag::ConnectionInfo* c : all.getConnections()) {
      types[c->topic] = c->datatype;
    }
  }
  const auto viewOf = [&](const std::string& topic) {
    auto v = std::make_unique<rosbag::View>();
    for (auto& bag : I.bags) v->addQuery(*bag, rosbag::TopicQuery(topic));
    return v;
  };
  // Cameras: every base with a depth topic (the preferred one of its resolutions).
  std::map<std::string, std::string> depth_of;
  for (const auto& [topic, type] : types) {
    if (type != "sensor_msgs/Image") continue;
    for (const auto& suffix : depthSuffixes()) {
      if (!endsWith(topic, suffix)) continue;
      const std::string base = topic.substr(0, topic.size() - suffix.size());
      const auto rank = [&](const std::string& t) {
        for (std::size_t k = 0; k < depthSuffixes().size(); ++k)
          if (endsWith(t, depthSuffixes()[k])) return k;
        return depthSuffixes().size();
      };
      if (!depth_of.count(base) || rank(topic) < rank(depth_of[base])) depth_of[base] = topic;
    }
  }
  if (depth_of.empty()) {
    std::string listed;
    for (const auto& [topic, type] : types) listed += "\n  " + topic + " [" + type + "]";
    throw InputError(I.where() + ": no depth topic (BASE/sd/image_depth_rect, BASE/sd/image_depth, "
                     "BASE/qhd/image_depth_rect or BASE/hd/image_depth_rect as sensor_msgs/Image); the bag has:" +
                     (listed.empty() ? std::string(" no topics") : listed));
  }

  // Calibration: the option's file, the bag's own, or camera_info.
  std::optional<RigCalibration> calib;
  if (!options.calibration_path.empty()) {
    calib = loadCalibrationFile(options.calibration_path);
  } else if (types.count(kCalibrationTopic)) {
    auto v = viewOf(kCalibrationTopic);
    for (const rosbag::MessageInstance& m : *v) {
      const auto s = I.instantiate<std_msgs::String>(m, 0);
      calib = parseCalibration(s->data, I.where() + ": " + kCalibrationTopic);
      break;
    }
  }
  // Which base each calibrated camera is: /NAME when the bag has it, else in name order.
  std::vector<std::string> bases;
  for (const auto& [base, topic] : depth_of) bases.push_back(base);
  if (calib) {
    std::vector<std::string> ordered;
    bool by_name = true;
    for (const auto& cam : calib->cameras) by_name = by_name && depth_of.count("/" + cam.name);
    if (by_name) {
      for (const auto& cam : calib->cameras) ordered.push_back("/" + cam.name);
    } else {
      if (calib->cameras.size() != bases.size())
        throw InputError(I.where() + ": the calibration has " + std::to_string(calib->cameras.size()) +
                         " cameras, the bag " + std::to_string(bases.size()) + " depth topics");
      ordered = bases;
    }
    bases = ordered;
    I.calibration = *calib;
  } else {
    if (bases.size() > 1 && !options.intrinsics)
      throw InputError(I.where() + ": " + std::to_string(bases.size()) +
                       " cameras and no calibration of where they are on the rig: give --calibration FILE");
    I.calibration.cameras.resize(bases.size());
    for (std::size_t c = 0; c < bases.size(); ++c) {
      std::string name = bases[c].substr(bases[c].find_first_not_of('/'));
      std::replace(name.begin(), name.end(), '/', '_');
      I.calibration.cameras[c].name = name.empty() ? "cam" + std::to_string(c) : name;
    }
  }
  I.units_per_m = options.depth_scale ? *options.depth_scale : 1000.0;
  if (!(I.units_per_m > 0)) throw InputError("depth scale must be > 0");
  I.calibration.depth_scale = I.units_per_m;

  // A message's stamp; a message the bag cannot give back is an error naming it.
  const auto stampOrThrow = [&](const rosbag::MessageInstance& m, std::size_t k) {
    try {
      return headerStamp(m);
    } catch (const std::exception& e) {
      throw InputError(I.messageWhere(m, k) + ": unreadable message (" + e.what() + ")");
    }
  };
  for (std::size_t c = 0; c < bases.size(); ++c) {
    const std::string& base = bases[c];
    CameraTopics t;
    t.base = base;
    t.depth = depth_of.at(base);
    const std::string res = t.depth.substr(base.size(), t.depth.find('/', base.size() + 1) - base.size());  // "/sd"
    CameraCalibration& cam = I.calibration.cameras[c];
    // Intrinsics from camera_info when no calibration gave them.
    const std::string info = base + res + "/camera_info";
    if (!calib && !options.intrinsics) {
      if (!types.count(info))
        throw InputError(I.where() + ": no calibration for " + t.depth + ": the bag has no " + info +
                         "; give --calibration FILE or --intrinsics fx,fy,cx,cy");
      auto v = viewOf(info);
      bool found = false;
      for (const rosbag::MessageInstance& m : *v) {
        const auto ci = I.instantiate<sensor_msgs::CameraInfo>(m, 0);
        cam.intrinsics = cameraFromRosCameraInfo(int(ci->width), int(ci->height),
                                                 std::vector<double>(ci->K.begin(), ci->K.end()), ci->D,
                                                 ci->distortion_model, I.where() + ": " + info);
        found = true;
        break;
      }
      if (!found) throw InputError(I.where() + ": " + info + " has no message");
    }
    // Color: registered to depth at the depth's resolution, else the color camera's own.
    for (const std::string& cand : {base + res + "/image_color_rect", base + res + "/image_color_rect/compressed"})
      if (types.count(cand) && t.color.empty()) {
        t.color = cand;
        t.color_registered = true;
      }
    if (t.color.empty() && cam.color)
      for (const std::string& cand : {base + "/hd/image_color/compressed", base + "/hd/image_color",
                                      base + "/hd/image_color_rect/compressed", base + "/hd/image_color_rect"})
        if (types.count(cand) && t.color.empty()) t.color = cand;
    if (t.color_registered) cam.color.reset();  // already registered: no color camera to register with
    if (!t.color.empty()) {
      const std::string& type = types.at(t.color);
      const bool compressed = endsWith(t.color, "/compressed");
      if (type != (compressed ? "sensor_msgs/CompressedImage" : "sensor_msgs/Image"))
        throw InputError(I.where() + ": " + t.color + " is " + type + ", expected " +
                         (compressed ? "sensor_msgs/CompressedImage" : "sensor_msgs/Image"));
    }
    auto dv = viewOf(t.depth);
    std::vector<rosbag::MessageInstance> depth;
    std::vector<std::pair<double, std::size_t>> order;
    for (const rosbag::MessageInstance& m : *dv) {
      order.emplace_back(stampOrThrow(m, depth.size()), depth.size());
      depth.push_back(m);
    }
    std::stable_sort(order.begin(), order.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<rosbag::MessageInstance> sorted;
    std::vector<double> sorted_t;
    for (const auto& [ts, k] : order) sorted.push_back(depth[k]), sorted_t.push_back(ts);
    I.depth_t.push_back(std::move(sorted_t));
    t.depth_messages = sorted.size();
    I.depth.push_back(std::move(sorted));
    std::vector<rosbag::MessageInstance> colors;
    std::vector<double> color_t;
    if (!t.color.empty()) {
      auto cv_ = viewOf(t.color);
      std::vector<std::pair<double, std::size_t>> corder;
      std::vector<rosbag::MessageInstance> unsorted;
      for (const rosbag::MessageInstance& m : *cv_) {
        corder.emplace_back(stampOrThrow(m, unsorted.size()), unsorted.size());
        unsorted.push_back(m);
      }
      std::stable_sort(corder.begin(), corder.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
      for (const auto& [ts, k] : corder) {
        colors.push_back(unsorted[k]);
        color_t.push_back(ts);
      }
    }
    I.color.push_back(std::move(colors));
    I.color_t.push_back(std::move(color_t));
    // Ground truth of the camera (this project's simulated bags).
    Trajectory truth;
    if (types.count(base + "/groundtruth")) {
      auto v = viewOf(base + "/groundtruth");
      std::size_t k = 0;
      for (const rosbag::MessageInstance& m : *v) {
        const auto p = I.instantiate<geometry_msgs::PoseStamped>(m, k++);
        TimedPose tp;
        tp.t = seconds(p->header.stamp);
        const auto& q = p->pose.orientation;
        tp.T.linear() = Eigen::Quaterniond(q.w, q.x, q.y, q.z).normalized().toRotationMatrix();
        tp.T.translation() = Eigen::Vector3d(p->pose.position.x, p->pose.position.y, p->pose.position.z);
        truth.push_back(tp);
      }
    }
    I.truth.push_back(std::move(truth));
    I.topics.push_back(t);
  }
  if (options.intrinsics) {
    if (I.calibration.cameras.size() != 1)
      throw InputError("--intrinsics: the bag has " + std::to_string(I.calibration.cameras.size()) +
                       " cameras; give a calibration file instead");
    // The size is the frames' own.
    const auto im = I.instantiate<sensor_msgs::Image>(I.depth[0].at(0), 0);
    PinholeCamera k;
    k.width = int(im->width);
    k.height = int(im->height);
    std::tie(k.fx, k.fy, k.cx, k.cy) = std::tuple((*options.intrinsics)[0], (*options.intrinsics)[1],
                                                  (*options.intrinsics)[2], (*options.intrinsics)[3]);
    k.k1 = k.k2 = k.k3 = k.p1 = k.p2 = 0;
    if (std::string e; !k.IsValid(&e)) throw InputError("--intrinsics: " + e);
    I.calibration.cameras[0].intrinsics = k;
  }
  if (types.count(kOdometryTopic)) {
    auto v = viewOf(kOdometryTopic);
    WheelOdometry o;
    double distance = 0;
    std::optional<Eigen::Vector3d> last;
    bool along_x = true;
    std::vector<double> x;
    std::size_t k = 0;
    for (const rosbag::MessageInstance& m : *v) {
      const auto od = I.instantiate<nav_msgs::Odometry>(m, k++);
      const Eigen::Vector3d p(od->pose.pose.position.x, od->pose.pose.position.y, od->pose.pose.position.z);
      distance = last ? distance + (p - *last).norm() : p.norm();
      along_x = along_x && p.y() == 0 && p.z() == 0 && p.x() >= (last ? last->x() : 0.0);
      last = p;
      x.push_back(p.x());
      const double t = seconds(od->header.stamp);
      if (!o.t.empty() && t <= o.t.back())
        throw InputError(I.messageWhere(m, k - 1) + ": time stamp does not increase");
      o.t.push_back(t);
      o.distance_m.push_back(distance);
    }
    // This project's odometry is the distance itself, along x: taken as it is (the path's
    // summed steps would differ from it in the last bits).
    if (along_x) o.distance_m = x;
    if (!o.t.empty()) I.odometry = o;
  }
  if (types.count(kImuTopic)) {
    if (types.at(kImuTopic) != "sensor_msgs/Imu")
      throw InputError(I.where() + ": " + std::string(kImuTopic) + " is " + types.at(kImuTopic) + ", expected sensor_msgs/Imu");
    auto v = viewOf(kImuTopic);
    ImuLog log;
    std::size_t k = 0;
    for (const rosbag::MessageInstance& m : *v) {
      const auto im = I.instantiate<sensor_msgs::Imu>(m, k++);
      const double t = seconds(im->header.stamp.isZero() ? m.getTime() : im->header.stamp);
      if (!log.t.empty() && t <= log.t.back()) throw InputError(I.messageWhere(m, k - 1) + ": time stamp does not increase");
      log.t.push_back(t);
      log.gyro.emplace_back(im->angular_velocity.x, im->angular_velocity.y, im->angular_velocity.z);
      log.accel.emplace_back(im->linear_acceleration.x, im->linear_acceleration.y, im->linear_acceleration.z);
    }
    if (!log.t.empty()) I.imu = std::move(log);
  }
  std::vector<std::vector<double>> stamps(I.depth.size());
  for (std::size_t c = 0; c < I.depth.size(); ++c) {
    if (I.depth[c].empty()) throw InputError(I.where() + ": " + I.topics[c].depth + ": no frames");
    for (const double t : I.depth_t[c]) stamps[c].push_back(t - I.calibration.cameras.at(c).clock_offset_s);
  }
  I.schedule = groupRigFrames(stamps, options.rig_tolerance_s);
  I.size = I.schedule.size();
}

RosbagReader::~RosbagReader() = default;
const RigCalibration& RosbagReader::calibration() const { return impl_->calibration; }
const std::vector<RosbagReader::CameraTopics>& RosbagReader::topics() const { return impl_->topics; }
const WheelOdometry* RosbagReader::odometry() const { return impl_->odometry ? &*impl_->odometry : nullptr; }
const ImuLog* RosbagReader::imu() const { return impl_->imu ? &*impl_->imu : nullptr; }
Trajectory RosbagReader::groundTruth(int camera) const { return impl_->truth.at(camera); }
std::string RosbagReader::describe() const { return impl_->where(); }

std::size_t RosbagReader::size() const { return impl_->size; }

std::vector<std::string> bagFiles(const std::string& path) {
  std::vector<std::string> bags;
  if (fs::is_directory(path)) {
    for (const auto& e : fs::directory_iterator(path))
      if (e.is_regular_file() && e.path().extension() == ".bag") bags.push_back(e.path().string());
    std::sort(bags.begin(), bags.end());
  } else if (fs::is_regular_file(path)) {
    bags.push_back(path);
  } else {
    throw InputError(path + ": no such bag or directory");
  }
  return bags;
}

const std::vector<RigMember>& RosbagReader::members(std::size_t index) const { return impl_->schedule.at(index); }

RosbagReader::Stored RosbagReader::stored(std::size_t rig_index, int camera) const {
  const Impl& I = *impl_;
  const auto& members = I.schedule.at(rig_index);
  const auto member = std::find_if(members.begin(), members.end(), [camera](const RigMember& r) { return r.camera == camera; });
  if (member == members.end())
    throw std::out_of_range("rig frame " + std::to_string(rig_index) + " has no frame of camera " + std::to_string(camera));
  const std::size_t index = member->k;
  std::lock_guard<std::mutex> lock(I.mutex);
  Stored s;
  const rosbag::MessageInstance& m = I.depth.at(camera).at(index);
  const auto im = I.instantiate<sensor_msgs::Image>(m, index);
  const std::string where = I.messageWhere(m, index);
  s.t_depth = stampOf(*im, m);
  int type = -1;
  std::size_t bytes_per_pixel = 0;
  if (im->encoding == "16UC1" || im->encoding == "mono16") type = CV_16UC1, bytes_per_pixel = 2;
  else if (im->encoding == "32FC1") type = CV_32FC1, bytes_per_pixel = 4;
  else throw InputError(where + ": depth encoding '" + im->encoding + "' (expected 16UC1 in mm or 32FC1 in m)");
  if (im->is_bigendian) throw InputError(where + ": big-endian depth is not supported");
  if (im->width == 0 || im->height == 0 || im->step < im->width * bytes_per_pixel ||
      im->data.size() < std::size_t(im->step) * im->height)
    throw InputError(where + ": depth image data is truncated (" + std::to_string(im->data.size()) + " bytes for " +
                     std::to_string(im->width) + "x" + std::to_string(im->height) + ", step " +
                     std::to_string(im->step) + ")");
  s.depth = cv::Mat(int(im->height), int(im->width), type, const_cast<uint8_t*>(im->data.data()), im->step).clone();
  s.depth_units_per_m = I.units_per_m;
  // Color: the nearest message in time within the tolerance.
  const auto& ct = I.color_t.at(camera);
  if (!ct.empty()) {
    const auto it = std::lower_bound(ct.begin(), ct.end(), s.t_depth);
    std::optional<std::size_t> best;
    double best_dt = I.options.association_tolerance_s;
    for (auto cand : {it, it == ct.begin() ? it : it - 1}) {
      if (cand == ct.end()) continue;
      const double dt = std::abs(*cand - s.t_depth);
      if (dt <= best_dt) best_dt = dt, best = std::size_t(cand - ct.begin());
    }
    if (best) {
      const rosbag::MessageInstance& cm = I.color[camera][*best];
      const std::string cwhere = I.messageWhere(cm, *best);
      s.has_color = true;
      s.t_color = ct[*best];
      if (endsWith(I.topics[camera].color, "/compressed")) {
        const auto c = I.instantiate<sensor_msgs::CompressedImage>(cm, *best);
        const std::string f = c->format;
        if (f.find("jpeg") != std::string::npos || f.find("jpg") != std::string::npos) s.color_format = "jpg";
        else if (f.find("png") != std::string::npos) s.color_format = "png";
        else throw InputError(cwhere + ": compressed format '" + f + "' (expected jpeg or png)");
        s.color_bytes.assign(c->data.begin(), c->data.end());
      } else {
        const auto c = I.instantiate<sensor_msgs::Image>(cm, *best);
        int ctype = -1;
        std::size_t bpp = 0;
        if (c->encoding == "bgr8" || c->encoding == "rgb8") ctype = CV_8UC3, bpp = 3;
        else if (c->encoding == "bgra8" || c->encoding == "rgba8") ctype = CV_8UC4, bpp = 4;
        else if (c->encoding == "mono8") ctype = CV_8UC1, bpp = 1;
        else throw InputError(cwhere + ": color encoding '" + c->encoding + "' (expected bgr8, rgb8, bgra8, rgba8, mono8)");
        if (c->width == 0 || c->height == 0 || c->step < c->width * bpp ||
            c->data.size() < std::size_t(c->step) * c->height)
          throw InputError(cwhere + ": color image data is truncated");
        const cv::Mat raw(int(c->height), int(c->width), ctype, const_cast<uint8_t*>(c->data.data()), c->step);
        if (c->encoding == "bgr8") s.color_bgr = raw.clone();
        else if (c->encoding == "rgb8") cv::cvtColor(raw, s.color_bgr, cv::COLOR_RGB2BGR);
        else if (c->encoding == "bgra8") cv::cvtColor(raw, s.color_bgr, cv::COLOR_BGRA2BGR);
        else if (c->encoding == "rgba8") cv::cvtColor(raw, s.color_bgr, cv::COLOR_RGBA2BGR);
        else cv::cvtColor(raw, s.color_bgr, cv::COLOR_GRAY2BGR);
      }
    }
  }
  return s;
}

RigFrame RosbagReader::read(std::size_t index) const {
  RigFrame rig;
  rig.index = static_cast<int>(index);
  for (const RigMember& m : members(index)) {
    const std::size_t c = static_cast<std::size_t>(m.camera);
    const Stored s = stored(index, int(c));
    const std::string where = impl_->messageWhere(impl_->depth[c][m.k], m.k);
    Frame frame;
    frame.t = s.t_depth;
    frame.camera = int(c);
    if (s.depth.type() == CV_16UC1) s.depth.convertTo(frame.depth_m, CV_32F, 1.0 / s.depth_units_per_m);
    else frame.depth_m = s.depth;
    cv::patchNaNs(frame.depth_m, 0.0);  // 32FC1 marks invalid pixels with NaN
    frame.depth_m.setTo(0, frame.depth_m < 0);
    checkDepthSize(frame.depth_m, impl_->calibration.cameras[c].intrinsics, where);
    cv::Mat color = s.color_bgr;
    if (!s.color_bytes.empty()) {
      color = cv::imdecode(s.color_bytes, cv::IMREAD_COLOR);
      if (color.empty()) throw InputError(where + ": its color image (" + impl_->topics[c].color + ") does not decode");
    }
    attachColor(frame, color, impl_->calibration.cameras[c], where + ": " + impl_->topics[c].color);
    rig.frames.push_back(std::move(frame));
  }
  return rig;
}

namespace {

sensor_msgs::CameraInfo cameraInfo(const PinholeCamera& k, const std_msgs::Header& header) {
  sensor_msgs::CameraInfo ci;
  ci.header = header;
  ci.width = k.width;
  ci.height = k.height;
  ci.distortion_model = "plumb_bob";
  ci.D = {k.k1, k.k2, k.p1, k.p2, k.k3};
  ci.K = {k.fx, 0, k.cx, 0, k.fy, k.cy, 0, 0, 1};
  ci.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  ci.P = {k.fx, 0, k.cx, 0, 0, k.fy, k.cy, 0, 0, 0, 1, 0};
  return ci;
}

ros::Time rosTime(double t, const std::string& where) {
  if (!(t > 0) || !std::isfinite(t)) throw InputError(where + ": time stamp " + std::to_string(t) + " cannot be a ROS time");
  return ros::Time(t);
}

}  // namespace

void writeRosbag(const TumDatasetReader& dataset, const std::string& path, const RosbagWriteOptions& options,
                 const std::function<void(std::size_t, std::size_t)>& progress) {
  if (options.depth_encoding != "16UC1" && options.depth_encoding != "32FC1")
    throw InputError("depth encoding '" + options.depth_encoding + "': expected 16UC1 or 32FC1");
  const RigCalibration& calib = dataset.calibration();
  const std::string partial = path + ".partial";
  try {
    rosbag::Bag bag(partial, rosbag::bagmode::Write);
    if (options.lz4) bag.setCompression(rosbag::compression::LZ4);
    const std::size_t n = dataset.size();
    for (std::size_t i = 0; i < n; ++i) {
      for (const RigMember& member : dataset.members(i)) {
        const std::size_t c = static_cast<std::size_t>(member.camera);
        const CameraCalibration& cam = calib.cameras[c];
        const std::string base = "/" + cam.name;
        const auto files = dataset.files(i, int(c));
        const ros::Time stamp = rosTime(files.t_depth, files.depth_path);
        if (i == 0 && &member == &dataset.members(0).front()) {
          std_msgs::String s;
          s.data = formatCalibration(calib);
          bag.write(kCalibrationTopic, stamp, s);
        }
        std_msgs::Header header;
        header.stamp = stamp;
        header.seq = uint32_t(member.k);
        header.frame_id = cam.name + "_ir_optical_frame";
        const cv::Mat depth_m = dataset.readDepth(files.depth_path, int(c));
        sensor_msgs::Image im;
        im.header = header;
        im.height = depth_m.rows;
        im.width = depth_m.cols;
        im.is_bigendian = 0;
        if (options.depth_encoding == "16UC1") {
          // Millimetres, as kinect2_bridge publishes (rounded: exact when the dataset's scale is 1000).
          cv::Mat mm;
          depth_m.convertTo(mm, CV_16U, 1000.0);
          im.encoding = "16UC1";
          im.step = im.width * 2;
          im.data.assign(mm.ptr<uint8_t>(), mm.ptr<uint8_t>() + mm.total() * 2);
        } else {
          im.encoding = "32FC1";
          im.step = im.width * 4;
          const cv::Mat d = depth_m.isContinuous() ? depth_m : depth_m.clone();
          im.data.assign(d.ptr<uint8_t>(), d.ptr<uint8_t>() + d.total() * 4);
        }
        // kinect2_bridge's raw depth: this project's depth images are not undistorted; the
        // camera_info carries the distortion.
        bag.write(base + "/sd/image_depth", stamp, im);
        bag.write(base + "/sd/camera_info", stamp, cameraInfo(cam.intrinsics, header));
        if (files.color_path) {
          std::ifstream in(*files.color_path, std::ios::binary);
          std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
          if (bytes.empty()) throw InputError(*files.color_path + ": missing or empty color image");
          std_msgs::Header ch = header;
          ch.stamp = rosTime(*files.t_color, *files.color_path);
          const bool jpeg = endsWith(*files.color_path, ".jpg") || endsWith(*files.color_path, ".jpeg");
          if (cam.color) {
            ch.frame_id = cam.name + "_rgb_optical_frame";
            sensor_msgs::CompressedImage ci;
            ci.header = ch;
            ci.format = jpeg ? "bgr8; jpeg compressed bgr8" : "bgr8; png compressed bgr8";
            ci.data = std::move(bytes);
            bag.write(base + "/hd/image_color/compressed", ch.stamp, ci);
            bag.write(base + "/hd/camera_info", ch.stamp, cameraInfo(cam.color->intrinsics, ch));
          } else {
            // Registered to depth already: raw pixels, as kinect2_bridge's sd/image_color_rect.
            const cv::Mat bgr = cv::imdecode(bytes, cv::IMREAD_COLOR);
            if (bgr.empty()) throw InputError(*files.color_path + ": unreadable color image");
            sensor_msgs::Image ci;
            ci.header = ch;
            ci.height = bgr.rows;
            ci.width = bgr.cols;
            ci.encoding = "bgr8";
            ci.step = ci.width * 3;
            const cv::Mat b = bgr.isContinuous() ? bgr : bgr.clone();
            ci.data.assign(b.ptr<uint8_t>(), b.ptr<uint8_t>() + b.total() * 3);
            bag.write(base + "/sd/image_color_rect", ch.stamp, ci);
          }
        }
      }
      if (progress) progress(i + 1, n);
    }
    for (std::size_t c = 0; c < calib.cameras.size(); ++c) {
      std::size_t k = 0;
      for (const TimedPose& p : dataset.groundTruth(int(c))) {
        geometry_msgs::PoseStamped ps;
        ps.header.stamp = rosTime(p.t, calib.cameras[c].name + "/groundtruth.txt");
        ps.header.seq = uint32_t(k++);
        ps.header.frame_id = "world";
        const Eigen::Quaterniond q(p.T.linear());
        ps.pose.position.x = p.T.translation().x();
        ps.pose.position.y = p.T.translation().y();
        ps.pose.position.z = p.T.translation().z();
        ps.pose.orientation.x = q.x(), ps.pose.orientation.y = q.y(), ps.pose.orientation.z = q.z();
        ps.pose.orientation.w = q.w();
        bag.write("/" + calib.cameras[c].name + "/groundtruth", ps.header.stamp, ps);
      }
    }
    if (const WheelOdometry* o = dataset.odometry()) {
      for (std::size_t k = 0; k < o->t.size(); ++k) {
        nav_msgs::Odometry od;
        od.header.stamp = ros::Time(std::max(0.0, o->t[k]));
        od.header.seq = uint32_t(k);
        od.header.frame_id = "odom";
        od.child_frame_id = "cart";
        od.pose.pose.position.x = o->distance_m[k];
        od.pose.pose.orientation.w = 1;
        // A bag's own times start at ros::TIME_MIN; the cart's clock at 0.
        bag.write(kOdometryTopic, std::max(od.header.stamp, ros::TIME_MIN), od);
      }
    }
    if (const ImuLog* imu = dataset.imu()) {
      for (std::size_t k = 0; k < imu->t.size(); ++k) {
        sensor_msgs::Imu m;
        m.header.stamp = ros::Time(std::max(0.0, imu->t[k]));
        m.header.seq = uint32_t(k);
        m.header.frame_id = "cart";
        m.orientation_covariance[0] = -1;  // no orientation estimate
        m.angular_velocity.x = imu->gyro[k].x(), m.angular_velocity.y = imu->gyro[k].y(),
        m.angular_velocity.z = imu->gyro[k].z();
        m.linear_acceleration.x = imu->accel[k].x(), m.linear_acceleration.y = imu->accel[k].y(),
        m.linear_acceleration.z = imu->accel[k].z();
        bag.write(kImuTopic, std::max(m.header.stamp, ros::TIME_MIN), m);
      }
    }
    bag.close();
  } catch (const rosbag::BagException& e) {
    std::error_code ec;
    fs::remove(partial, ec);
    throw std::runtime_error(path + ": cannot write the bag (" + e.what() + ")");
  } catch (...) {
    std::error_code ec;
    fs::remove(partial, ec);
    throw;
  }
  fs::rename(partial, path);
}

std::size_t convertRosbag(const RosbagReader& bag, const std::string& directory,
                          const std::function<void(std::size_t, std::size_t)>& progress) {
  RigCalibration calib = bag.calibration();
  const std::size_t n = bag.size();
  // 16UC1 depth keeps its units; float depth goes to TUM's 5000 per metre.
  bool all16 = true;
  // Each camera's first frame says how its depth is stored.
  std::vector<bool> seen(calib.cameras.size(), false);
  for (std::size_t i = 0; i < n; ++i)
    for (const RigMember& m : bag.members(i))
      if (!seen[m.camera]) {
        seen[m.camera] = true;
        all16 = all16 && bag.stored(i, m.camera).depth.type() == CV_16UC1;
      }
  calib.depth_scale = all16 ? bag.calibration().depth_scale : 5000.0;
  DatasetWriteOptions wo;
  TumDatasetWriter writer(directory, calib, wo);
  const std::vector<int> png = {cv::IMWRITE_PNG_COMPRESSION, 1};
  for (std::size_t i = 0; i < n; ++i) {
    for (const RigMember& m : bag.members(i)) {
      const std::size_t c = static_cast<std::size_t>(m.camera);
      const RosbagReader::Stored s = bag.stored(i, int(c));
      TumDatasetWriter::Encoded e;
      e.camera = int(c);
      e.t_depth = s.t_depth;
      cv::Mat depth16;
      if (s.depth.type() == CV_16UC1 && all16) {
        depth16 = s.depth;
      } else {
        cv::Mat m;
        if (s.depth.type() == CV_16UC1) s.depth.convertTo(m, CV_32F, 1.0 / s.depth_units_per_m);
        else m = s.depth.clone();
        cv::patchNaNs(m, 0.0);
        m.convertTo(depth16, CV_16U, calib.depth_scale);
        depth16.setTo(0, m > 65535.0 / calib.depth_scale);
      }
      cv::imencode(".png", depth16, e.depth_png, png);
      if (s.has_color) {
        e.t_color = s.t_color;
        if (!s.color_bytes.empty()) {
          e.color = s.color_bytes;
          e.color_ext = s.color_format;
        } else {
          cv::imencode(".png", s.color_bgr, e.color, png);
          e.color_ext = "png";
        }
      }
      writer.writeEncoded(e);
    }
    if (progress) progress(i + 1, n);
  }
  for (std::size_t c = 0; c < calib.cameras.size(); ++c)
    for (const TimedPose& p : bag.groundTruth(int(c))) writer.addGroundTruth(int(c), p.t, p.T);
  writer.finish();
  if (const WheelOdometry* o = bag.odometry()) {
    fs::create_directories(directory + "/cart");
    AtomicOfstream out(directory + "/cart/odometry.txt");
    out.stream() << "# wheel odometry from the bag's " << kOdometryTopic
                 << " (distance travelled; the encoder counts are not in the bag: 0)\n"
                 << "# timestamp left_counts right_counts distance_m\n";
    char line[96];
    for (std::size_t k = 0; k < o->t.size(); ++k) {
      std::snprintf(line, sizeof line, "%.6f 0 0 %.6f\n", o->t[k], o->distance_m[k]);
      out.stream() << line;
    }
    out.commit();
  }
  if (const ImuLog* imu = bag.imu()) {
    fs::create_directories(directory + "/cart");
    AtomicOfstream out(directory + "/cart/imu.txt");
    out.stream() << "# IMU from the bag's " << kImuTopic << " (cart axes)\n"
                 << "# timestamp gx gy gz (rad/s) ax ay az (specific force, m/s^2)\n";
    char line[256];
    for (std::size_t k = 0; k < imu->t.size(); ++k) {
      const Eigen::Vector3d& g = imu->gyro[k];
      const Eigen::Vector3d& a = imu->accel[k];
      std::snprintf(line, sizeof line, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f\n", imu->t[k], g.x(), g.y(), g.z(), a.x(),
                    a.y(), a.z());
      out.stream() << line;
    }
    out.commit();
  }
  return n;
}

}  // namespace scanbench
