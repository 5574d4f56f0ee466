#include "core/AtomicFile.hpp"

#include <cstdio>
#include <filesystem>
#include <stdexcept>

namespace scanbench {

AtomicOfstream::AtomicOfstream(const std::string& path, bool binary)
    : path_(path), tmp_path_(path + ".partial") {
  out_.open(tmp_path_, binary ? std::ios::out | std::ios::binary | std::ios::trunc
                              : std::ios::out | std::ios::trunc);
  if (!out_) throw std::runtime_error(path_ + ": cannot open for writing");
}

AtomicOfstream::~AtomicOfstream() {
  if (!committed_) {
    out_.close();
    std::error_code ec;
    std::filesystem::remove(tmp_path_, ec);
  }
}

void AtomicOfstream::commit() {
  out_.flush();
  if (!out_) throw std::runtime_error(path_ + ": write failed");
  out_.close();
  std::filesystem::rename(tmp_path_, path_);
  committed_ = true;
}

}  // namespace scanbench
