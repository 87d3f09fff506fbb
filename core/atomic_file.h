#pragma once
#include <filesystem>
#include <fstream>
#include <string>

namespace iaknn {

// Writes to "<path>.tmp-<pid>" and renames onto <path> on commit(), so a
// reader never sees a half-written file. Destroying an uncommitted writer
// removes the temporary file.
class AtomicFile {
 public:
  explicit AtomicFile(std::filesystem::path path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::ofstream& stream() { return out_; }
  const std::filesystem::path& tempPath() const { return tmp_; }
  void commit();

 private:
  std::filesystem::path path_;
  std::filesystem::path tmp_;
  std::ofstream out_;
  bool committed_ = false;
};

// Convenience: write a whole string atomically.
void writeFileAtomically(const std::filesystem::path& path, const std::string& content);

}  // namespace iaknn
