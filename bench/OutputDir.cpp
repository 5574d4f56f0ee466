#include "bench/OutputDir.hpp"

#include <filesystem>

#include "core/Error.hpp"

namespace fs = std::filesystem;

namespace scanbench {

StagedDirectory::StagedDirectory(std::string final_path, std::string marker_file)
    : final_(std::move(final_path)), marker_(std::move(marker_file)) {
  while (final_.size() > 1 && final_.back() == '/') final_.pop_back();
  if (fs::exists(final_) && !(fs::is_directory(final_) && (fs::is_empty(final_) || fs::exists(final_ + "/" + marker_))))
    throw InputError(final_ + ": exists and is not an earlier scanbench output (no " + marker_ +
                     "); choose another --out");
  staging_ = final_ + ".partial";
  fs::remove_all(staging_);
  fs::create_directories(staging_);
}

StagedDirectory::~StagedDirectory() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(staging_, ec);
  }
}

void StagedDirectory::commit() {
  fs::remove_all(final_);
  fs::rename(staging_, final_);
  committed_ = true;
}

}  // namespace scanbench
