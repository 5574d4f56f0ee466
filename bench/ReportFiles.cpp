#include "bench/ReportFiles.hpp"

#include <cstdlib>
#include <fstream>
#include <sstream>

#include "core/Error.hpp"

namespace scanbench {

std::pair<std::vector<std::string>, std::vector<std::vector<double>>> readNumericCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": not found");
  std::string line;
  if (!std::getline(in, line)) throw InputError(path + ": empty (expected a header row)");
  std::vector<std::string> header;
  {
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) header.push_back(c);
  }
  std::vector<std::vector<double>> rows;
  for (int number = 2; std::getline(in, line); ++number) {
    if (line.empty()) continue;
    std::vector<double> row;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) {
      char* end = nullptr;
      row.push_back(std::strtod(c.c_str(), &end));
      if (end == c.c_str() || *end != '\0') throw InputError(path + ":" + std::to_string(number) + ": '" + c + "' is not a number");
    }
    if (row.size() != header.size())
      throw InputError(path + ":" + std::to_string(number) + ": " + std::to_string(row.size()) + " columns, expected " +
                       std::to_string(header.size()));
    rows.push_back(std::move(row));
  }
  return {header, rows};
}

Eigen::Isometry3d worldFromMap(const nlohmann::json& report) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const auto& rows = report.at("trajectory").at("T_world_map");
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = rows[r][c].get<double>();
  return T;
}

}  // namespace scanbench
