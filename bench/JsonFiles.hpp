#pragma once
/// JSON files of the commands' outputs: written atomically, read with errors naming the file.
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "core/AtomicFile.hpp"
#include "core/Error.hpp"

namespace scanbench {

inline void writeJson(const std::string& path, const nlohmann::json& j) {
  AtomicOfstream f(path);
  f.stream() << j.dump(2) << "\n";
  f.commit();
}

inline nlohmann::json readJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": not found");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path + ": malformed JSON (" + std::string(e.what()) + ")");
  }
}

}  // namespace scanbench
