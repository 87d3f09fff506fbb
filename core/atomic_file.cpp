#include "core/atomic_file.h"

#include <unistd.h>

#include "core/error.h"

namespace iaknn {

AtomicFile::AtomicFile(std::filesystem::path path)
    : path_(std::move(path)),
      tmp_(path_.string() + ".tmp-" + std::to_string(::getpid())) {
  out_.open(tmp_, std::ios::binary | std::ios::trunc);
  if (!out_) {
    throw InputError("cannot write '" + path_.string() + "': the directory '" +
                     path_.parent_path().string() + "' is missing or not writable");
  }
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    out_.close();
    std::error_code ec;
    std::filesystem::remove(tmp_, ec);
  }
}

void AtomicFile::commit() {
  out_.flush();
  if (!out_) throw RuntimeFailure("write error on '" + tmp_.string() + "' (disk full?)");
  out_.close();
  std::filesystem::rename(tmp_, path_);
  committed_ = true;
}

void writeFileAtomically(const std::filesystem::path& path, const std::string& content) {
  AtomicFile f(path);
  f.stream() << content;
  f.commit();
}

}  // namespace iaknn
