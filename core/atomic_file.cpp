#include "core/atomic_file.h"

#include <unistd.h>

#include <cerrno>

#include "core/error.h"
#include "core/write_failure.h"

namespace iaknn {

AtomicFile::AtomicFile(std::filesystem::path path)
    : path_(std::move(path)),
      tmp_(path_.string() + ".tmp-" + std::to_string(::getpid())) {
  errno = 0;
  out_.open(tmp_, std::ios::binary | std::ios::trunc);
  if (!out_) {
    const int err = errno;
    if (err == ENOSPC || err == EDQUOT) throwWriteFailure(path_, "file", err);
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
  // A write that failed earlier left the stream bad; errno is only known
  // for the last one, so writeFailureMessage also asks the filesystem.
  errno = 0;
  out_.flush();
  int err = out_ ? 0 : errno;
  if (out_) {
    out_.close();
    if (out_.fail()) err = errno;
  }
  if (!out_) {
    const std::string message = writeFailureMessage(path_, "file", err, "", tmp_);
    out_.close();
    std::error_code ec;
    std::filesystem::remove(tmp_, ec);
    committed_ = true;  // nothing left to remove
    throw RuntimeFailure(message);
  }
  std::filesystem::rename(tmp_, path_);
  committed_ = true;
}

void writeFileAtomically(const std::filesystem::path& path, const std::string& content) {
  AtomicFile f(path);
  f.stream() << content;
  f.commit();
}

}  // namespace iaknn
