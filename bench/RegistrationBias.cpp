#include "bench/RegistrationBias.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <utility>

#include "bench/JsonFiles.hpp"
#include "core/Error.hpp"
#include "core/PeerRegistration.hpp"

namespace scanbench {

ErrorStatistics errorStatistics(const std::vector<Eigen::Matrix<double, 6, 1>>& errors) {
  ErrorStatistics s;
  s.count = int(errors.size());
  if (errors.empty()) return s;
  for (const auto& e : errors) s.mean += e;
  s.mean /= s.count;
  for (const auto& e : errors) {
    const Eigen::Matrix<double, 6, 1> r = e - s.mean;
    s.covariance += r * r.transpose() / std::max(1, s.count - 1);
  }
  return s;
}

nlohmann::json registrationBiasConditions(const PipelineOptions& o) {
  return {{"method", registrationMethodName(o.method)},
          {"plane_points", o.normals.plane_points},
          {"undistorted_grid", o.normals.undistorted_grid},
          {"subpixel_target", o.odometry.subpixel_target},
          {"max_plane_residual_mm", o.normals.max_plane_residual_m * 1e3},
          {"finest_gate_mm", o.odometry.max_correspondence_m.back() * 1e3},
          {"photometric_weight_mm", o.odometry.photometric.weight_m * 1e3},
          {"photometric_always", !o.odometry.photometric.only_when_degenerate},
          {"lamp_shading_frames", o.lamp_shading_frames},
          {"photometric_highpass_px", o.odometry.photometric.highpass_radius_px},
          {"skip_edge_blur_exponent", o.skip_edge_blur_exponent}};
}

void readRegistrationBias(const std::vector<std::string>& paths, const std::vector<std::string>& axes,
                          PipelineOptions& o) {
  const std::vector<std::string>& names = kRegistrationBiasAxes;
  Eigen::Matrix<double, 6, 1> keep = Eigen::Matrix<double, 6, 1>::Zero();
  for (const std::string& a : axes) {
    const auto it = std::find(names.begin(), names.end(), a);
    if (it == names.end()) throw InputError("registration bias: unknown axis '" + a + "' (roll pitch yaw x y z)");
    keep[it - names.begin()] = 1.0;
  }
  const nlohmann::json want = registrationBiasConditions(o);
  std::map<int, std::pair<Eigen::Matrix<double, 6, 1>, double>> sums;  // gap -> (sum of n b, n)
  for (const std::string& path : paths) {
    const nlohmann::json j = readJson(path);
    if (!j.is_object() || !j.contains("registration") || !j["registration"].is_object() || !j.contains("gaps") ||
        !j["gaps"].is_array())
      throw InputError(path + ": not a registration bias file (expected 'registration' and 'gaps')");
    for (const auto& [key, value] : want.items()) {
      const nlohmann::json& got = j["registration"].value(key, nlohmann::json());
      const bool same = value.is_number() ? got.is_number() && std::abs(got.get<double>() - value.get<double>()) < 1e-9
                                          : got == value;
      if (!same)
        throw InputError(path + ": measured with registration " + key + " = " + (got.is_null() ? "?" : got.dump()) +
                         ", this run has " + value.dump());
    }
    std::set<int> seen;
    for (const nlohmann::json& row : j["gaps"]) {
      if (!row.is_object() || !row.contains("gap") || !row["gap"].is_number_integer() || !row.contains("edges") ||
          !row["edges"].is_number_integer() || row["edges"].get<int>() < 1)
        throw InputError(path + ": each gap needs an integer 'gap' and its 'edges' (>= 1)");
      const auto vec3 = [&](const char* key) {
        if (!row.contains(key) || !row[key].is_array() || row[key].size() != 3)
          throw InputError(path + ": each gap needs '" + std::string(key) + "' as three numbers");
        Eigen::Vector3d v;
        for (int a = 0; a < 3; ++a) {
          if (!row[key][a].is_number()) throw InputError(path + ": '" + std::string(key) + "' must hold numbers");
          v[a] = row[key][a].get<double>();
        }
        return v;
      };
      const int gap = row["gap"].get<int>();
      if (!seen.insert(gap).second) throw InputError(path + ": gap " + std::to_string(gap) + " given twice");
      Eigen::Matrix<double, 6, 1> b;
      b << vec3("rotation_rad"), vec3("translation_m");
      const double n = row["edges"].get<int>();
      auto& [sum, count] = sums.try_emplace(gap, Eigen::Matrix<double, 6, 1>::Zero(), 0.0).first->second;
      sum += n * b;
      count += n;
    }
  }
  o.registration_bias.clear();
  for (const auto& [gap, s] : sums) o.registration_bias[gap] = (s.first / s.second).cwiseProduct(keep);
  std::string error;
  if (!o.IsValid(&error)) throw InputError(paths.front() + (paths.size() > 1 ? " (and the rest)" : "") + ": " + error);
}

}  // namespace scanbench
