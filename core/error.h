#pragma once
#include <stdexcept>
#include <string>

namespace iaknn {

// Bad user input (a file, a field, a flag). The message names the file, the
// field, the value and what is allowed; apps print it and exit with
// kExitInputError.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A failure of an external process or library at run time (SUMO died, a
// socket closed); apps exit with kExitRuntimeError.
class RuntimeFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

inline constexpr int kExitOk = 0;
inline constexpr int kExitInputError = 2;
inline constexpr int kExitRuntimeError = 3;

}  // namespace iaknn
