#include "bench/Experiments.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include <Eigen/QR>

#include "bench/OutputDir.hpp"
#include "core/AtomicFile.hpp"
#include "core/Error.hpp"
#include "core/TumDataset.hpp"
#include "scenes/MeshShapes.hpp"
#include "sim/KinectV2Model.hpp"

namespace scanbench {

namespace {

struct PrecisionRow {
  double distance_m, std_mm, mean_error_mm;
  int frames;
};

/// The thesis's unit at 0.6 m: 1.23 +- 0.3 mm.
constexpr double kThesisDistance = 0.6, kThesisStdMm = 1.23, kThesisBandMm = 0.3;

/// A plot drawn with OpenCV: std against distance, Fankhauser's curve, the thesis's point.
cv::Mat plotPrecision(const std::vector<PrecisionRow>& rows, const KinectV2Options& sensor) {
  const int W = 720, H = 480, left = 80, right = 30, top = 40, bottom = 60;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  const double x0 = 0.55, x1 = 1.05, y0 = 0.0, y1 = 2.5;
  auto px = [&](double x, double y) {
    return cv::Point(int(left + (x - x0) / (x1 - x0) * (W - left - right)),
                     int(H - bottom - (y - y0) / (y1 - y0) * (H - top - bottom)));
  };
  const cv::Scalar black(0, 0, 0), grey(200, 200, 200), blue(180, 90, 20), red(40, 40, 200), green(60, 150, 60);
  for (double y = 0; y <= y1 + 1e-9; y += 0.5) {
    cv::line(img, px(x0, y), px(x1, y), grey, 1);
    char t[16];
    std::snprintf(t, sizeof t, "%.1f", y);
    cv::putText(img, t, px(x0, y) + cv::Point(-45, 5), cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  }
  for (double x = 0.6; x <= 1.0 + 1e-9; x += 0.1) {
    cv::line(img, px(x, y0), px(x, y1), grey, 1);
    char t[16];
    std::snprintf(t, sizeof t, "%.1f", x);
    cv::putText(img, t, px(x, y0) + cv::Point(-12, 22), cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  }
  cv::rectangle(img, px(x0, y1), px(x1, y0), black, 1);
  cv::putText(img, "distance (m)", cv::Point(W / 2 - 50, H - 15), cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1, cv::LINE_AA);
  cv::putText(img, "std of the centre pixel (mm)", cv::Point(10, 25), cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1, cv::LINE_AA);
  // Fankhauser 2015 at normal incidence.
  for (double x = 0.55; x < 1.045; x += 0.005)
    cv::line(img, px(x, 1e3 * kinectAxialSigma(sensor, x, 0)), px(x + 0.005, 1e3 * kinectAxialSigma(sensor, x + 0.005, 0)),
             blue, 2, cv::LINE_AA);
  // The thesis's unit.
  cv::line(img, px(kThesisDistance, kThesisStdMm - kThesisBandMm), px(kThesisDistance, kThesisStdMm + kThesisBandMm), green, 2);
  cv::circle(img, px(kThesisDistance, kThesisStdMm), 6, green, 2, cv::LINE_AA);
  for (const auto& r : rows) cv::circle(img, px(r.distance_m, r.std_mm), 5, red, cv::FILLED, cv::LINE_AA);
  cv::putText(img, "simulated (red), Fankhauser 2015 (blue), thesis unit 1.23 +- 0.3 mm (green)",
              cv::Point(left + 5, H - bottom - 10), cv::FONT_HERSHEY_SIMPLEX, 0.42, black, 1, cv::LINE_AA);
  return img;
}

}  // namespace

int commandDepthPrecision(const DepthPrecisionArgs& args) {
  if (args.frames < 2 || args.frames > 100000) throw InputError("--frames: expected 2..100000");
  if (args.distances_m.empty()) throw InputError("--distances: expected at least one distance");
  for (double d : args.distances_m)
    if (!(d >= 0.5 && d <= 4.5)) throw InputError("--distances: " + std::to_string(d) + " outside 0.5..4.5 m");
  KinectV2Options sensor;
  sensor.model = args.model;
  std::string error;
  if (!sensor.IsValid(&error)) throw InputError("--model: " + error);
  const KinectV2Model model(sensor);
  const auto& K = sensor.intrinsics;
  const int u = static_cast<int>(std::lround(K.cx)), v = static_cast<int>(std::lround(K.cy));
  StagedDirectory out(args.out, "depth_precision.csv");
  std::vector<PrecisionRow> rows;
  for (std::size_t di = 0; di < args.distances_m.size(); ++di) {
    const double d = args.distances_m[di];
    // The plate's front face at z = d, square to the optical axis, centred on the centre pixel.
    World world;
    world.type = "plate";
    world.materials = {Material{"plate", {0.5f, 0.5f, 0.5f}, float(sensor.reference_nir), 0.0f}};
    const Eigen::Vector3d centre = K.unproject(u, v, d);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translate(Eigen::Vector3d(centre.x(), centre.y(), d + 0.0025));
    addBox(world.mesh, T, {0.05, 0.05, 0.0025}, 0);
    const RayCaster caster(world.mesh);
    std::unique_ptr<TumDatasetWriter> writer;
    char name[32];
    std::snprintf(name, sizeof name, "d%.2f", d);
    if (args.keep_frames) {
      RigCalibration calibration;
      CameraCalibration camera;
      camera.name = "cam0";
      camera.intrinsics = K;
      calibration.cameras = {camera};
      writer = std::make_unique<TumDatasetWriter>(out.path() + "/" + name, calibration);
    }
    double sum = 0, sum2 = 0;
    int valid = 0;
    for (int k = 0; k < args.frames; ++k) {
      const double t = k / 30.0;  // the device's 30 Hz
      RigFrame rig;
      rig.index = k;
      rig.frames.push_back(model.render(caster, world, Eigen::Isometry3d::Identity(), t, 0, di + 1, std::uint64_t(k)));
      const double z = rig.frames[0].depth_m.at<float>(v, u);
      if (z > 0) sum += z, sum2 += z * z, ++valid;
      if (writer) {
        const std::vector<Eigen::Isometry3d> truth = {Eigen::Isometry3d::Identity()};
        writer->write(rig, &truth);
      }
    }
    if (writer) writer->finish();
    const double mean = valid ? sum / valid : 0.0;
    const double var = valid > 1 ? (sum2 - valid * mean * mean) / (valid - 1) : 0.0;
    rows.push_back({d, 1e3 * std::sqrt(std::max(0.0, var)), 1e3 * (mean - d), valid});
    std::fprintf(stderr, "depth-precision: %.2f m: std %.3f mm over %d frames\n", d, rows.back().std_mm, valid);
  }
  {
    AtomicOfstream csv(out.path() + "/depth_precision.csv");
    csv.stream() << "distance_m,std_mm,mean_error_mm,frames\n";
    char line[96];
    for (const auto& r : rows) {
      std::snprintf(line, sizeof line, "%.3f,%.4f,%.4f,%d\n", r.distance_m, r.std_mm, r.mean_error_mm, r.frames);
      csv.stream() << line;
    }
    csv.commit();
  }
  if (!cv::imwrite(out.path() + "/depth_precision.png", plotPrecision(rows, sensor)))
    throw std::runtime_error(args.out + "/depth_precision.png: cannot write");
  out.commit();
  std::printf("distance_m  std_mm  mean_error_mm  frames   (Fankhauser std_mm)\n");
  for (const auto& r : rows)
    std::printf("%10.2f  %6.3f  %13.4f  %6d   (%.3f)\n", r.distance_m, r.std_mm, r.mean_error_mm, r.frames,
                1e3 * kinectAxialSigma(sensor, r.distance_m, 0));
  std::printf("thesis unit at 0.6 m: %.2f +- %.2f mm; written to %s/depth_precision.{csv,png}\n", kThesisStdMm,
              kThesisBandMm, args.out.c_str());
  return 0;
}


int commandDepthSpeed(const DepthSpeedArgs& args) {
  if (args.speeds_mps.empty()) throw InputError("--speeds: expected at least one speed");
  for (double v : args.speeds_mps)
    if (!(v >= 0 && v <= 20)) throw InputError("--speeds: " + std::to_string(v) + " outside 0..20 m/s");
  if (!(args.angle_deg >= 0 && args.angle_deg <= 70)) throw InputError("--angle: expected 0..70 deg");
  KinectV2Options sensor;
  sensor.noise = false;
  const KinectV2Model model(sensor);
  World world;
  world.type = "plate";
  world.materials = {Material{"plate", {0.5f, 0.5f, 0.5f}, float(sensor.reference_nir), 0.0f}};
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translate(Eigen::Vector3d(0, 0, 1.0));
  T.rotate(Eigen::AngleAxisd(args.angle_deg * M_PI / 180, Eigen::Vector3d::UnitY()));
  addBox(world.mesh, T, {2.0, 2.0, 0.001}, 0);
  const RayCaster caster(world.mesh);
  const Frame still = model.render(caster, world, Eigen::Isometry3d::Identity(), 0, 0, 1, 1);
  StagedDirectory out(args.out, "depth_speed.csv");
  AtomicOfstream csv(out.path() + "/depth_speed.csv");
  csv.stream() << "speed_mps,mean_abs_error_mm,rms_error_mm,valid_fraction\n";
  std::printf("speed_mps  mean_abs_error_mm  rms_error_mm  valid_fraction   (captures %.0f ms apart)\n",
              sensor.subframe_interval_ms);
  for (double speed : args.speeds_mps) {
    const Frame moving = model.render(caster, world,
                                      model.capturePoses(Eigen::Isometry3d::Identity(), {speed, 0.0, 0.0}), 0, 0, 1, 1);
    double sum = 0, sum2 = 0;
    int n = 0, total = 0;
    for (int v = 0; v < moving.depth_m.rows; ++v)
      for (int u = 0; u < moving.depth_m.cols; ++u) {
        const float b = still.depth_m.at<float>(v, u), a = moving.depth_m.at<float>(v, u);
        if (b <= 0) continue;
        ++total;
        if (a <= 0) continue;
        sum += std::abs(a - b), sum2 += double(a - b) * (a - b), ++n;
      }
    char line[128];
    std::snprintf(line, sizeof line, "%.3f,%.4f,%.4f,%.4f\n", speed, n ? 1e3 * sum / n : 0.0,
                  n ? 1e3 * std::sqrt(sum2 / n) : 0.0, total ? double(n) / total : 0.0);
    csv.stream() << line;
    std::printf("%9.2f  %17.3f  %12.3f  %14.4f\n", speed, n ? 1e3 * sum / n : 0.0, n ? 1e3 * std::sqrt(sum2 / n) : 0.0,
                total ? double(n) / total : 0.0);
  }
  csv.commit();
  out.commit();
  return 0;
}

int commandCalibrateNoise(const CalibrateNoiseArgs& args) {
  std::ifstream in(args.measured_csv);
  if (!in) throw InputError(args.measured_csv + ": not found");
  std::string line;
  if (!std::getline(in, line)) throw InputError(args.measured_csv + ": empty (expected a header distance_m,std_mm[,angle_deg])");
  std::vector<std::string> columns;
  {
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) {
      while (!c.empty() && (c.back() == '\r' || c.back() == ' ')) c.pop_back();
      columns.push_back(c);
    }
  }
  auto column = [&](const std::string& name) {
    for (std::size_t i = 0; i < columns.size(); ++i)
      if (columns[i] == name) return static_cast<int>(i);
    return -1;
  };
  const int c_distance = column("distance_m"), c_std = column("std_mm"), c_angle = column("angle_deg");
  if (c_distance < 0 || c_std < 0)
    throw InputError(args.measured_csv + ":1: header must name distance_m and std_mm (got '" + line + "')");
  struct Sample {
    double z, theta, sigma_mm;
  };
  std::vector<Sample> samples;
  for (int number = 2; std::getline(in, line); ++number) {
    if (line.empty() || line == "\r") continue;
    std::vector<double> v;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) {
      try {
        std::size_t used = 0;
        v.push_back(std::stod(c, &used));
      } catch (const std::exception&) {
        throw InputError(args.measured_csv + ":" + std::to_string(number) + ": '" + c + "' is not a number");
      }
    }
    if (v.size() != columns.size())
      throw InputError(args.measured_csv + ":" + std::to_string(number) + ": expected " + std::to_string(columns.size()) +
                       " values, got " + std::to_string(v.size()));
    const Sample s{v[c_distance], c_angle >= 0 ? v[c_angle] * M_PI / 180 : 0.0, v[c_std]};
    if (!(s.z >= 0.3 && s.z <= 6.0) || !(s.theta >= 0 && s.theta < 1.5) || !(s.sigma_mm > 0 && s.sigma_mm < 100))
      throw InputError(args.measured_csv + ":" + std::to_string(number) +
                       ": expected 0.3 <= distance_m <= 6, 0 <= angle_deg < 86, 0 < std_mm < 100");
    samples.push_back(s);
  }
  bool angles = false;
  for (const auto& s : samples) angles |= s.theta > 0;
  const int unknowns = angles ? 4 : 3;
  if (static_cast<int>(samples.size()) < unknowns)
    throw InputError(args.measured_csv + ": " + std::to_string(samples.size()) + " rows; the fit needs at least " +
                     std::to_string(unknowns));
  // Fankhauser 2015: sigma = a0 + a1 z + a2 z^2 + a3 z^1.5 theta^2 / (pi/2 - theta)^2, linear in a.
  const KinectV2Options defaults;
  Eigen::MatrixXd A(samples.size(), unknowns);
  Eigen::VectorXd b(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const Sample& s = samples[i];
    const double g = s.z * std::sqrt(s.z) * s.theta * s.theta / ((M_PI / 2 - s.theta) * (M_PI / 2 - s.theta));
    A(i, 0) = 1, A(i, 1) = s.z, A(i, 2) = s.z * s.z;
    if (angles) A(i, 3) = g;
    b(i) = s.sigma_mm - (angles ? 0.0 : defaults.noise_a3_mm * g);
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(A);
  if (qr.rank() < unknowns)
    throw InputError(args.measured_csv + ": the rows do not determine the fit (need " + std::to_string(unknowns) +
                     " distinct distances" + (angles ? " and angles" : "") + ")");
  const Eigen::VectorXd a = qr.solve(b);
  const double a3 = angles ? a(3) : defaults.noise_a3_mm;
  const double rms = std::sqrt((A * a - b).squaredNorm() / double(samples.size()));
  char yaml[512];
  std::snprintf(yaml, sizeof yaml,
                "# fitted by scanbench calibrate-noise to %s (%zu rows, rms residual %.3f mm)\n"
                "sensor:\n  noise_a0_mm: %.6f\n  noise_a1_mm: %.6f\n  noise_a2_mm: %.6f\n  noise_a3_mm: %.6f\n",
                args.measured_csv.c_str(), samples.size(), rms, a(0), a(1), a(2), a3);
  std::printf("%s", yaml);
  if (!angles) std::printf("# noise_a3_mm (the angle term) kept at its default: no angle in the table\n");
  if (!args.out.empty()) {
    AtomicOfstream f(args.out);
    f.stream() << yaml;
    f.commit();
  }
  return 0;
}

}  // namespace scanbench
