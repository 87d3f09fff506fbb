#pragma once
#include <chrono>
#include <cstdint>
#include <string>

namespace iaknn {

// One-line progress with rate and ETA, redrawn in place on a terminal and
// silent when stderr is not a TTY (CI logs, pipes).
class Progress {
 public:
  Progress(std::string label, double total, std::string unit);
  ~Progress();
  void update(double done);
  void finish();
  static bool enabledOnStderr();

 private:
  std::string label_;
  double total_;
  std::string unit_;
  bool enabled_;
  bool finished_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace iaknn
