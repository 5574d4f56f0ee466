#pragma once
/// JSON files of the commands' outputs: written atomically, read with errors naming the file.
#include <cmath>
#include <fstream>
#include <initializer_list>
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

/// The number at a path of keys, NaN where the path or the number is missing.
inline double jsonNumber(const nlohmann::json& j, std::initializer_list<const char*> path) {
  const nlohmann::json* p = &j;
  for (const char* k : path) {
    if (!p->is_object() || !p->contains(k)) return NAN;
    p = &(*p)[k];
  }
  return p->is_number() ? p->get<double>() : NAN;
}

}  // namespace scanbench
