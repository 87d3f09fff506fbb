#pragma once
// Runs the `iaknn` binary as a subprocess (end-to-end tests).
#include <sys/wait.h>

#include <cstdlib>
#include <string>

#include "tests/common/temp_dir.h"

namespace iaknn::test {

struct Result {
  int code = -1;
  std::string out;
  std::string err;
};

inline std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Runs `iaknn ARGS` in dir, capturing stdout and stderr.
inline Result iaknn(const TempDir& dir, const std::string& args, const std::string& env = "") {
  const auto out = dir / "cli.stdout";
  const auto err = dir / "cli.stderr";
  // env's own options (-u NAME) must come before its assignments.
  const std::string cmd = "cd " + quote(dir.path().string()) + " && env " + env + " SUMO_HOME=/usr/share/sumo " +
                          quote(IAKNN_BINARY) + " " + args + " >" + quote(out.string()) + " 2>" +
                          quote(err.string());
  const int rc = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  r.out = readFile(out);
  r.err = readFile(err);
  return r;
}

}  // namespace iaknn::test
