#pragma once
/// An output directory built under a temporary name and renamed into place on success, so that
/// an interrupted or failed command never leaves a directory that looks complete.
#include <string>

namespace scanbench {

class StagedDirectory {
 public:
  /// Refuses to replace an existing `final_path` unless it holds `marker_file` (an earlier
  /// output of the same kind); throws InputError otherwise.
  StagedDirectory(std::string final_path, std::string marker_file);
  ~StagedDirectory();  ///< removes the staging directory unless committed
  StagedDirectory(const StagedDirectory&) = delete;
  StagedDirectory& operator=(const StagedDirectory&) = delete;

  const std::string& path() const { return staging_; }
  void commit();

 private:
  std::string final_;
  std::string staging_;
  std::string marker_;
  bool committed_ = false;
};

}  // namespace scanbench
