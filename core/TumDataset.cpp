#include "core/TumDataset.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <tbb/parallel_for.h>

#include "core/AtomicFile.hpp"
#include "core/CalibrationFormats.hpp"
#include "core/ColorRegistration.hpp"
#include "core/DepthExr.hpp"
#include "core/Error.hpp"

namespace fs = std::filesystem;

namespace scanbench {

std::string formatTimestamp(double t) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6f", t);
  return buf;
}

namespace {

struct IndexLine {
  double t;
  std::string path;
};

std::vector<IndexLine> readIndex(const std::string& path, bool required) {
  std::vector<IndexLine> lines;
  std::ifstream in(path);
  if (!in) {
    if (required) throw InputError(path + ": index file not found");
    return lines;
  }
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream ss(line);
    IndexLine entry;
    if (!(ss >> entry.t >> entry.path))
      throw InputError(path + ":" + std::to_string(line_no) + ": expected 'timestamp path'");
    if (!lines.empty() && entry.t < lines.back().t)
      throw InputError(path + ":" + std::to_string(line_no) + ": time stamps must increase");
    lines.push_back(entry);
  }
  return lines;
}

}  // namespace

TumDatasetReader::TumDatasetReader(std::string directory, double association_tolerance_s)
    : TumDatasetReader(std::move(directory), [association_tolerance_s] {
        SourceOptions o;
        o.association_tolerance_s = association_tolerance_s;
        return o;
      }()) {}

TumDatasetReader::TumDatasetReader(std::string directory, const SourceOptions& options)
    : directory_(std::move(directory)) {
  if (!fs::is_directory(directory_)) throw InputError(directory_ + ": not a dataset directory");
  plain_ = !fs::exists(directory_ + "/calibration.yaml") && fs::exists(directory_ + "/depth.txt");
  if (!options.calibration_path.empty()) {
    calibration_ = loadCalibrationFile(options.calibration_path);
    if (!plain_ && fs::exists(directory_ + "/calibration.yaml"))
      calibration_.depth_scale = readCalibration(directory_ + "/calibration.yaml").depth_scale;
  } else if (options.intrinsics) {
    calibration_.cameras.resize(1);
  } else if (plain_) {
    throw InputError(directory_ + ": a plain TUM RGB-D directory has no calibration: give the depth camera's "
                     "intrinsics (--intrinsics fx,fy,cx,cy or --calibration FILE)");
  } else {
    calibration_ = readCalibration(directory_ + "/calibration.yaml");
  }
  if (options.depth_scale) {
    if (!(*options.depth_scale > 0)) throw InputError("depth scale must be > 0");
    calibration_.depth_scale = *options.depth_scale;
  }
  if (plain_ && calibration_.cameras.size() != 1)
    throw InputError(options.calibration_path + ": a plain TUM RGB-D directory has one camera, the calibration " +
                     std::to_string(calibration_.cameras.size()));
  if (fs::exists(directory_ + "/cart/odometry.txt"))
    odometry_ = WheelOdometry::read(directory_ + "/cart/odometry.txt");
  if (fs::exists(directory_ + "/cart/imu.txt")) imu_ = ImuLog::read(directory_ + "/cart/imu.txt");
  for (std::size_t c = 0; c < calibration_.cameras.size(); ++c) {
    CameraFiles files;
    files.dir = plain_ ? directory_ : directory_ + "/" + calibration_.cameras[c].name;
    for (const auto& l : readIndex(files.dir + "/depth.txt", true))
      files.depth.push_back({l.t, files.dir + "/" + l.path});
    const auto rgb = readIndex(files.dir + "/rgb.txt", false);
    for (const auto& d : files.depth) {
      const auto it = std::lower_bound(rgb.begin(), rgb.end(), d.t,
                                       [](const IndexLine& l, double t) { return l.t < t; });
      std::optional<Entry> best;
      double best_dt = options.association_tolerance_s;
      for (auto cand : {it, it == rgb.begin() ? it : it - 1}) {
        if (cand == rgb.end()) continue;
        const double dt = std::abs(cand->t - d.t);
        if (dt <= best_dt) {
          best_dt = dt;
          best = Entry{cand->t, files.dir + "/" + cand->path};
        }
      }
      files.rgb.push_back(best);
    }
    cameras_.push_back(std::move(files));
  }
  // Rig frames from the cameras' stamps on the cart's clock.
  std::vector<std::vector<double>> stamps(cameras_.size());
  for (std::size_t c = 0; c < cameras_.size(); ++c) {
    if (cameras_[c].depth.empty()) throw InputError(cameras_[c].dir + "/depth.txt: no frames");
    for (const auto& d : cameras_[c].depth) stamps[c].push_back(d.t - calibration_.cameras[c].clock_offset_s);
  }
  schedule_ = groupRigFrames(stamps, options.rig_tolerance_s);
  size_ = schedule_.size();
  if (size_ == 0) throw InputError(directory_ + ": dataset has no frames");
  if (options.intrinsics) {
    // The size is the recording's own: its first depth image's.
    const std::string& first = cameras_[0].depth[0].path;
    const cv::Mat probe = cv::imread(first, cv::IMREAD_UNCHANGED);
    if (probe.empty()) throw InputError(first + ": missing or unreadable depth image");
    PinholeCamera& k = calibration_.cameras[0].intrinsics;
    k = PinholeCamera{};
    k.width = probe.cols;
    k.height = probe.rows;
    const auto& [fx, fy, cx, cy] = *options.intrinsics;
    k.fx = fx, k.fy = fy, k.cx = cx, k.cy = cy;
    k.k1 = k.k2 = k.k3 = k.p1 = k.p2 = 0;
    if (std::string e; !k.IsValid(&e)) throw InputError("--intrinsics: " + e);
  }
}

TumDatasetReader::Files TumDatasetReader::files(std::size_t index, int camera) const {
  const CameraFiles& c = cameras_.at(camera);
  const auto& members = schedule_.at(index);
  const auto m = std::find_if(members.begin(), members.end(), [camera](const RigMember& r) { return r.camera == camera; });
  if (m == members.end())
    throw std::out_of_range("rig frame " + std::to_string(index) + " has no frame of camera " + std::to_string(camera));
  index = m->k;
  Files f;
  f.t_depth = c.depth.at(index).t;
  f.depth_path = c.depth[index].path;
  if (const auto& rgb = c.rgb[index]) {
    f.t_color = rgb->t;
    f.color_path = rgb->path;
  }
  return f;
}

cv::Mat TumDatasetReader::readDepth(const std::string& path, int camera) const {
  cv::Mat depth_m;
  const bool exr = path.size() > 4 && path.compare(path.size() - 4, 4, ".exr") == 0;
  if (exr) {
    depth_m = readDepthExr(path);
  } else {
    const cv::Mat raw = cv::imread(path, cv::IMREAD_UNCHANGED);
    if (raw.empty()) throw InputError(path + ": missing or unreadable depth image");
    if (raw.type() != CV_16UC1) throw InputError(path + ": depth image must be 16-bit single channel");
    raw.convertTo(depth_m, CV_32F, 1.0 / calibration_.depth_scale);
  }
  checkDepthSize(depth_m, calibration_.cameras.at(camera).intrinsics, path);
  return depth_m;
}

RigFrame TumDatasetReader::read(std::size_t index) const {
  RigFrame rig;
  rig.index = static_cast<int>(index);
  for (const RigMember& m : schedule_.at(index)) {
    const std::size_t c = static_cast<std::size_t>(m.camera);
    const std::size_t k = m.k;
    const auto& entry = cameras_[c].depth.at(k);
    Frame frame;
    frame.t = entry.t;
    frame.camera = static_cast<int>(c);
    frame.depth_m = readDepth(entry.path, static_cast<int>(c));
    cv::Mat color;
    if (const auto& rgb = cameras_[c].rgb[k]) {
      color = cv::imread(rgb->path, cv::IMREAD_COLOR);
      if (color.empty()) throw InputError(rgb->path + ": missing or unreadable color image");
    }
    attachColor(frame, color, calibration_.cameras[c], cameras_[c].rgb[k] ? cameras_[c].rgb[k]->path : "");
    rig.frames.push_back(std::move(frame));
  }
  return rig;
}

std::optional<double> WheelOdometry::at(double time) const {
  if (t.empty() || time < t.front() || time > t.back()) return std::nullopt;
  const auto it = std::lower_bound(t.begin(), t.end(), time);
  const std::size_t j = static_cast<std::size_t>(it - t.begin());
  if (j == 0 || t[j] == time) return distance_m[j];
  const double a = (time - t[j - 1]) / (t[j] - t[j - 1]);
  return distance_m[j - 1] + a * (distance_m[j] - distance_m[j - 1]);
}

namespace {

/// Calls `row(numbers)` for each row of a text file of time-stamped numbers ('#' comments and
/// blank lines skipped): `columns` finite numbers, the first (the time stamp) increasing.
/// Throws InputError naming the file and line, with `expected` for a malformed row.
template <typename Row>
void forEachTimedRow(const std::string& path, std::size_t columns, const std::string& expected, Row&& row) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open");
  std::string line;
  int number = 0;
  std::vector<double> v(columns);
  double last_t = -std::numeric_limits<double>::infinity();
  while (std::getline(in, line)) {
    ++number;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream text(line);
    bool good = true;
    for (double& x : v) good = good && static_cast<bool>(text >> x) && std::isfinite(x);
    if (!good) throw InputError(path + ":" + std::to_string(number) + ": expected '" + expected + "'");
    if (!(v[0] > last_t)) throw InputError(path + ":" + std::to_string(number) + ": time stamp does not increase");
    last_t = v[0];
    row(v);
  }
}

}  // namespace

WheelOdometry WheelOdometry::read(const std::string& path) {
  WheelOdometry o;
  forEachTimedRow(path, 4, "timestamp left_counts right_counts distance_m", [&](const std::vector<double>& v) {
    o.t.push_back(v[0]);
    o.distance_m.push_back(v[3]);
  });
  return o;
}

ImuLog ImuLog::read(const std::string& path) {
  ImuLog log;
  forEachTimedRow(path, 7, "timestamp gx gy gz ax ay az", [&](const std::vector<double>& v) {
    log.t.push_back(v[0]);
    log.gyro.emplace_back(v[1], v[2], v[3]);
    log.accel.emplace_back(v[4], v[5], v[6]);
  });
  return log;
}

Trajectory TumDatasetReader::groundTruth(int camera) const {
  const std::string path = cameras_.at(camera).dir + "/groundtruth.txt";
  if (!fs::exists(path)) return {};
  return readTumTrajectory(path);
}

struct TumDatasetWriter::CameraStreams {
  AtomicOfstream depth_txt;
  AtomicOfstream rgb_txt;
  Trajectory truth;
  CameraStreams(const std::string& dir)
      : depth_txt(dir + "/depth.txt"), rgb_txt(dir + "/rgb.txt") {}
};

TumDatasetWriter::TumDatasetWriter(std::string directory, RigCalibration calibration,
                                   DatasetWriteOptions options)
    : directory_(std::move(directory)), calibration_(std::move(calibration)), options_(std::move(options)) {
  if (options_.color_format != "jpg" && options_.color_format != "png")
    throw std::invalid_argument("color format must be jpg or png");
  fs::create_directories(directory_);
  for (const auto& cam : calibration_.cameras) {
    const std::string dir = directory_ + "/" + cam.name;
    fs::create_directories(dir + "/depth");
    fs::create_directories(dir + "/rgb");
    if (options_.exr) fs::create_directories(dir + "/exr");
    auto s = std::make_unique<CameraStreams>(dir);
    s->depth_txt.stream() << "# depth maps: 16-bit PNG, metres x " << calibration_.depth_scale
                          << ", 0 = invalid\n# timestamp filename\n";
    s->rgb_txt.stream() << (cam.color ? "# color camera images (intrinsics and pose in calibration.yaml)\n"
                                      : "# color images registered to depth\n")
                        << "# timestamp filename\n";
    streams_.push_back(std::move(s));
  }
}

TumDatasetWriter::~TumDatasetWriter() = default;

void TumDatasetWriter::write(const RigFrame& rig, const std::vector<Eigen::Isometry3d>* T_world_cam) {
  // Encode every image of the rig frame in parallel (PNG encoding dominates writing), then
  // write them in camera order.
  std::vector<Encoded> encoded(rig.frames.size());
  for (const Frame& f : rig.frames)
    if (!f.color.empty() && !calibration_.cameras.at(f.camera).color)
      throw std::invalid_argument("dataset writer: camera " + calibration_.cameras.at(f.camera).name +
                                  " has color camera images but no color camera in its calibration");
  const int jobs_per_frame = options_.exr ? 3 : 2;
  tbb::parallel_for(std::size_t{0}, rig.frames.size() * jobs_per_frame, [&](std::size_t job) {
    const Frame& f = rig.frames[job / jobs_per_frame];
    const std::vector<int> png_params = {cv::IMWRITE_PNG_COMPRESSION, 1};
    Encoded& e = encoded[job / jobs_per_frame];
    if (job % jobs_per_frame == 0) {
      cv::Mat depth16;
      f.depth_m.convertTo(depth16, CV_16U, calibration_.depth_scale);  // saturates, rounds
      // Depth beyond the 16-bit range would wrap; those pixels are marked invalid instead.
      depth16.setTo(0, f.depth_m > 65535.0 / calibration_.depth_scale);
      cv::imencode(".png", depth16, e.depth_png, png_params);
    } else if (job % jobs_per_frame == 1) {
      if (!f.color.empty() && options_.color_format == "jpg")
        cv::imencode(".jpg", f.color, e.color, {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality});
      else if (!f.color.empty() || !f.bgr.empty())
        cv::imencode(".png", f.color.empty() ? f.bgr : f.color, e.color, png_params);
    } else {
      e.exr = encodeDepthExr(f);
    }
  });
  for (std::size_t k = 0; k < rig.frames.size(); ++k) {
    const Frame& f = rig.frames[k];
    Encoded& e = encoded[k];
    e.camera = f.camera;
    e.t_depth = f.t;
    const bool raw_color = !f.color.empty();
    e.t_color = raw_color ? f.t_color : f.t;
    e.color_ext = raw_color ? options_.color_format : std::string("png");
    writeEncoded(e);
    if (T_world_cam) addGroundTruth(f.camera, f.t, T_world_cam->at(f.camera));
  }
}

void TumDatasetWriter::writeEncoded(const Encoded& e) {
  auto& s = *streams_.at(e.camera);
  const std::string dir = directory_ + "/" + calibration_.cameras[e.camera].name;
  const std::string stamp = formatTimestamp(e.t_depth);
  const std::string depth_rel = "depth/" + stamp + ".png";
  const std::string rgb_rel = "rgb/" + formatTimestamp(e.t_color) + "." + e.color_ext;
  const std::string exr_rel = "exr/" + stamp + ".exr";
  const auto put = [&](const std::string& rel, const void* data, std::size_t size) {
    std::ofstream out(dir + "/" + rel, std::ios::binary | std::ios::trunc);
    out.write(static_cast<const char*>(data), std::streamsize(size));
    if (!out) throw std::runtime_error(dir + "/" + rel + ": cannot write frame");
    bytes_ += size;
  };
  put(depth_rel, e.depth_png.data(), e.depth_png.size());
  s.depth_txt.stream() << stamp << " " << depth_rel << "\n";
  if (!e.color.empty()) {
    put(rgb_rel, e.color.data(), e.color.size());
    s.rgb_txt.stream() << formatTimestamp(e.t_color) << " " << rgb_rel << "\n";
  }
  if (!e.exr.empty()) {
    if (!options_.exr) throw std::invalid_argument("dataset writer: EXR given but not enabled");
    put(exr_rel, e.exr.data(), e.exr.size());
  }
}

void TumDatasetWriter::addGroundTruth(int camera, double t, const Eigen::Isometry3d& T_world_cam) {
  streams_.at(camera)->truth.push_back({t, T_world_cam});
}

void TumDatasetWriter::finish() {
  if (finished_) return;
  writeCalibration(directory_ + "/calibration.yaml", calibration_);
  for (std::size_t c = 0; c < streams_.size(); ++c) {
    auto& s = *streams_[c];
    s.depth_txt.commit();
    s.rgb_txt.commit();
    if (!s.truth.empty())
      writeTumTrajectory(directory_ + "/" + calibration_.cameras[c].name + "/groundtruth.txt",
                         s.truth, "true camera pose in world (simulation)");
  }
  finished_ = true;
}

}  // namespace scanbench
