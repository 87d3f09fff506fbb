#include "core/progress.h"

#include <unistd.h>

#include <cstdio>

namespace iaknn {

bool Progress::enabledOnStderr() { return ::isatty(STDERR_FILENO) == 1; }

Progress::Progress(std::string label, double total, std::string unit)
    : label_(std::move(label)),
      total_(total),
      unit_(std::move(unit)),
      enabled_(enabledOnStderr()),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_) {}

Progress::~Progress() { finish(); }

void Progress::update(double done) {
  if (!enabled_ || finished_) return;
  const auto now = std::chrono::steady_clock::now();
  if (now - last_draw_ < std::chrono::milliseconds(200) && done < total_) return;
  last_draw_ = now;
  const double elapsed_s = std::chrono::duration<double>(now - start_).count();
  const double rate = elapsed_s > 0 ? done / elapsed_s : 0.0;
  const double eta_s = rate > 0 ? (total_ - done) / rate : 0.0;
  const double pct = total_ > 0 ? 100.0 * done / total_ : 100.0;
  std::fprintf(stderr, "\r%s %5.1f%% %.0f/%.0f %s  %.1f %s/s  ETA %4.0fs   ", label_.c_str(), pct,
               done, total_, unit_.c_str(), rate, unit_.c_str(), eta_s);
  std::fflush(stderr);
}

void Progress::finish() {
  if (!enabled_ || finished_) return;
  finished_ = true;
  std::fprintf(stderr, "\n");
}

}  // namespace iaknn
