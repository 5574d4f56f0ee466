#pragma once
/// Writing files so that a reader never sees a half-written one: write a temp name, rename.
#include <fstream>
#include <string>

namespace scanbench {

/// An output file stream that lands at `path` only when `commit()` is called; destroyed
/// without commit, it removes its temporary file.
class AtomicOfstream {
 public:
  explicit AtomicOfstream(const std::string& path, bool binary = false);
  ~AtomicOfstream();
  AtomicOfstream(const AtomicOfstream&) = delete;
  AtomicOfstream& operator=(const AtomicOfstream&) = delete;

  std::ofstream& stream() { return out_; }
  /// Flushes, closes and renames into place; throws std::runtime_error on I/O failure.
  void commit();

 private:
  std::string path_;
  std::string tmp_path_;
  std::ofstream out_;
  bool committed_ = false;
};

}  // namespace scanbench
