#pragma once
/// Reading the files a run leaves: numeric CSVs (road profiles) and a report's alignment.
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

namespace scanbench {

/// A numeric CSV with a header row: the header's names and the rows. InputError naming the file
/// and line on a malformed row.
std::pair<std::vector<std::string>, std::vector<std::vector<double>>> readNumericCsv(const std::string& path);

/// The map frame in the world, as a report's trajectory alignment gives it.
Eigen::Isometry3d worldFromMap(const nlohmann::json& report);

}  // namespace scanbench
