#include "core/TumDataset.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <tbb/parallel_for.h>

#include "core/AtomicFile.hpp"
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
    : directory_(std::move(directory)) {
  if (!fs::is_directory(directory_)) throw InputError(directory_ + ": not a dataset directory");
  calibration_ = readCalibration(directory_ + "/calibration.yaml");
  if (fs::exists(directory_ + "/cart/odometry.txt"))
    odometry_ = WheelOdometry::read(directory_ + "/cart/odometry.txt");
  size_ = SIZE_MAX;
  for (std::size_t c = 0; c < calibration_.cameras.size(); ++c) {
    const std::string cam_dir = directory_ + "/" + calibration_.cameras[c].name;
    CameraFiles files;
    for (const auto& l : readIndex(cam_dir + "/depth.txt", true))
      files.depth.push_back({l.t, cam_dir + "/" + l.path});
    const auto rgb = readIndex(cam_dir + "/rgb.txt", false);
    for (const auto& d : files.depth) {
      const auto it = std::lower_bound(rgb.begin(), rgb.end(), d.t,
                                       [](const IndexLine& l, double t) { return l.t < t; });
      std::optional<std::string> best;
      double best_dt = association_tolerance_s;
      for (auto cand : {it, it == rgb.begin() ? it : it - 1}) {
        if (cand == rgb.end()) continue;
        const double dt = std::abs(cand->t - d.t);
        if (dt <= best_dt) {
          best_dt = dt;
          best = cam_dir + "/" + cand->path;
        }
      }
      files.rgb.push_back(best);
    }
    size_ = std::min(size_, files.depth.size());
    cameras_.push_back(std::move(files));
  }
  if (size_ == 0 || size_ == SIZE_MAX) throw InputError(directory_ + ": dataset has no frames");
}

RigFrame TumDatasetReader::read(std::size_t index) const {
  RigFrame rig;
  rig.index = static_cast<int>(index);
  for (std::size_t c = 0; c < cameras_.size(); ++c) {
    const auto& intr = calibration_.cameras[c].intrinsics;
    const auto& entry = cameras_[c].depth.at(index);
    Frame frame;
    frame.t = entry.t;
    frame.camera = static_cast<int>(c);
    const bool exr = entry.path.size() > 4 && entry.path.compare(entry.path.size() - 4, 4, ".exr") == 0;
    if (exr) {
      frame.depth_m = readDepthExr(entry.path);
    } else {
      const cv::Mat raw = cv::imread(entry.path, cv::IMREAD_UNCHANGED);
      if (raw.empty()) throw InputError(entry.path + ": missing or unreadable depth image");
      if (raw.type() != CV_16UC1)
        throw InputError(entry.path + ": depth image must be 16-bit single channel");
      raw.convertTo(frame.depth_m, CV_32F, 1.0 / calibration_.depth_scale);
    }
    if (frame.depth_m.cols != intr.width || frame.depth_m.rows != intr.height)
      throw InputError(entry.path + ": depth image is " + std::to_string(frame.depth_m.cols) + "x" +
                       std::to_string(frame.depth_m.rows) + ", calibration says " +
                       std::to_string(intr.width) + "x" + std::to_string(intr.height));
    if (const auto& rgb_path = cameras_[c].rgb[index]) {
      const cv::Mat color = cv::imread(*rgb_path, cv::IMREAD_COLOR);
      if (color.empty()) throw InputError(*rgb_path + ": missing or unreadable color image");
      if (const auto& cc = calibration_.cameras[c].color) {
        if (color.cols != cc->intrinsics.width || color.rows != cc->intrinsics.height)
          throw InputError(*rgb_path + ": color image is " + std::to_string(color.cols) + "x" +
                           std::to_string(color.rows) + ", calibration says " +
                           std::to_string(cc->intrinsics.width) + "x" + std::to_string(cc->intrinsics.height));
        frame.bgr = registerColorToDepth(frame.depth_m, intr, color, *cc);
      } else {
        if (color.size() != frame.depth_m.size())
          throw InputError(*rgb_path + ": color image size differs from depth image (and the "
                           "calibration has no color camera to register it with)");
        frame.bgr = color;
      }
    } else {
      frame.bgr = cv::Mat(frame.depth_m.size(), CV_8UC3, cv::Scalar(128, 128, 128));
    }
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

WheelOdometry WheelOdometry::read(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open");
  WheelOdometry o;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream row(line);
    double t, left, right, d;
    if (!(row >> t >> left >> right >> d) || !std::isfinite(t) || !std::isfinite(d))
      throw InputError(path + ":" + std::to_string(number) +
                       ": expected 'timestamp left_counts right_counts distance_m'");
    if (!o.t.empty() && t <= o.t.back())
      throw InputError(path + ":" + std::to_string(number) + ": time stamp does not increase");
    o.t.push_back(t);
    o.distance_m.push_back(d);
  }
  return o;
}

Trajectory TumDatasetReader::groundTruth(int camera) const {
  const std::string path =
      directory_ + "/" + calibration_.cameras.at(camera).name + "/groundtruth.txt";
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
  struct Encoded {
    std::vector<uchar> depth_png, rgb;
    std::vector<char> exr;
  };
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
        cv::imencode(".jpg", f.color, e.rgb, {cv::IMWRITE_JPEG_QUALITY, options_.jpeg_quality});
      else if (!f.color.empty() || !f.bgr.empty())
        cv::imencode(".png", f.color.empty() ? f.bgr : f.color, e.rgb, png_params);
    } else {
      e.exr = encodeDepthExr(f);
    }
  });
  for (std::size_t k = 0; k < rig.frames.size(); ++k) {
    const Frame& f = rig.frames[k];
    auto& s = *streams_.at(f.camera);
    const std::string dir = directory_ + "/" + calibration_.cameras[f.camera].name;
    const std::string stamp = formatTimestamp(f.t);
    const std::string depth_rel = "depth/" + stamp + ".png";
    const bool raw_color = !f.color.empty();
    const std::string rgb_rel = "rgb/" + formatTimestamp(raw_color ? f.t_color : f.t) + "." +
                                (raw_color ? options_.color_format : std::string("png"));
    const std::string exr_rel = "exr/" + stamp + ".exr";
    const auto put = [&](const std::string& rel, const char* data, std::size_t size) {
      std::ofstream out(dir + "/" + rel, std::ios::binary | std::ios::trunc);
      out.write(data, std::streamsize(size));
      if (!out) throw std::runtime_error(dir + "/" + rel + ": cannot write frame");
      bytes_ += size;
    };
    put(depth_rel, reinterpret_cast<const char*>(encoded[k].depth_png.data()), encoded[k].depth_png.size());
    s.depth_txt.stream() << stamp << " " << depth_rel << "\n";
    if (!encoded[k].rgb.empty()) {
      put(rgb_rel, reinterpret_cast<const char*>(encoded[k].rgb.data()), encoded[k].rgb.size());
      s.rgb_txt.stream() << formatTimestamp(raw_color ? f.t_color : f.t) << " " << rgb_rel << "\n";
    }
    if (options_.exr) put(exr_rel, encoded[k].exr.data(), encoded[k].exr.size());
    if (T_world_cam) s.truth.push_back({f.t, T_world_cam->at(f.camera)});
  }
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
