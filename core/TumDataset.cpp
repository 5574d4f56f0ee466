#include "core/TumDataset.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <tbb/parallel_for.h>

#include "core/AtomicFile.hpp"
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
    const cv::Mat raw = cv::imread(entry.path, cv::IMREAD_UNCHANGED);
    if (raw.empty()) throw InputError(entry.path + ": missing or unreadable depth image");
    if (raw.type() != CV_16UC1)
      throw InputError(entry.path + ": depth image must be 16-bit single channel");
    if (raw.cols != intr.width || raw.rows != intr.height)
      throw InputError(entry.path + ": depth image is " + std::to_string(raw.cols) + "x" +
                       std::to_string(raw.rows) + ", calibration says " +
                       std::to_string(intr.width) + "x" + std::to_string(intr.height));
    raw.convertTo(frame.depth_m, CV_32F, 1.0 / calibration_.depth_scale);
    if (const auto& rgb_path = cameras_[c].rgb[index]) {
      frame.bgr = cv::imread(*rgb_path, cv::IMREAD_COLOR);
      if (frame.bgr.empty()) throw InputError(*rgb_path + ": missing or unreadable color image");
      if (frame.bgr.size() != raw.size())
        throw InputError(*rgb_path + ": color image size differs from depth image");
    } else {
      frame.bgr = cv::Mat(raw.size(), CV_8UC3, cv::Scalar(128, 128, 128));
    }
    rig.frames.push_back(std::move(frame));
  }
  return rig;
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

TumDatasetWriter::TumDatasetWriter(std::string directory, RigCalibration calibration)
    : directory_(std::move(directory)), calibration_(std::move(calibration)) {
  fs::create_directories(directory_);
  for (const auto& cam : calibration_.cameras) {
    const std::string dir = directory_ + "/" + cam.name;
    fs::create_directories(dir + "/depth");
    fs::create_directories(dir + "/rgb");
    auto s = std::make_unique<CameraStreams>(dir);
    s->depth_txt.stream() << "# depth maps: 16-bit PNG, metres x " << calibration_.depth_scale
                          << ", 0 = invalid\n# timestamp filename\n";
    s->rgb_txt.stream() << "# color images registered to depth\n# timestamp filename\n";
    streams_.push_back(std::move(s));
  }
}

TumDatasetWriter::~TumDatasetWriter() = default;

void TumDatasetWriter::write(const RigFrame& rig, const std::vector<Eigen::Isometry3d>* T_world_cam) {
  // Encode every image of the rig frame in parallel (PNG encoding dominates writing), then
  // write them in camera order.
  struct Encoded {
    std::string dir, stamp;
    std::vector<uchar> depth_png, rgb_png;
  };
  std::vector<Encoded> encoded(rig.frames.size());
  tbb::parallel_for(std::size_t{0}, rig.frames.size() * 2, [&](std::size_t job) {
    const Frame& f = rig.frames[job / 2];
    const std::vector<int> png_params = {cv::IMWRITE_PNG_COMPRESSION, 1};
    Encoded& e = encoded[job / 2];
    if (job % 2 == 0) {
      cv::Mat depth16;
      f.depth_m.convertTo(depth16, CV_16U, calibration_.depth_scale);  // saturates, rounds
      // Depth beyond the 16-bit range would wrap; those pixels are marked invalid instead.
      depth16.setTo(0, f.depth_m > 65535.0 / calibration_.depth_scale);
      cv::imencode(".png", depth16, e.depth_png, png_params);
    } else {
      cv::imencode(".png", f.bgr, e.rgb_png, png_params);
    }
  });
  for (std::size_t k = 0; k < rig.frames.size(); ++k) {
    const Frame& f = rig.frames[k];
    auto& s = *streams_.at(f.camera);
    const std::string dir = directory_ + "/" + calibration_.cameras[f.camera].name;
    const std::string stamp = formatTimestamp(f.t);
    const std::string depth_rel = "depth/" + stamp + ".png";
    const std::string rgb_rel = "rgb/" + stamp + ".png";
    for (const auto& [rel, bytes] : {std::pair{depth_rel, &encoded[k].depth_png},
                                     std::pair{rgb_rel, &encoded[k].rgb_png}}) {
      std::ofstream out(dir + "/" + rel, std::ios::binary | std::ios::trunc);
      out.write(reinterpret_cast<const char*>(bytes->data()), std::streamsize(bytes->size()));
      if (!out) throw std::runtime_error(dir + "/" + rel + ": cannot write frame");
      bytes_ += bytes->size();
    }
    s.depth_txt.stream() << stamp << " " << depth_rel << "\n";
    s.rgb_txt.stream() << stamp << " " << rgb_rel << "\n";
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
