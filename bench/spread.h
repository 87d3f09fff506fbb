#pragma once
// Median and range of repeated measurements, for the timed benchmarks:
// these machines are noisy (the same binary once gave 0.78 and 3.23 for
// libsumo against TraCI), so every figure is the median of --repeats runs.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

namespace iaknn::bench {

struct Spread {
  std::vector<double> v;
  double median() const {
    std::vector<double> w = v;
    std::sort(w.begin(), w.end());
    const std::size_t n = w.size();
    if (n == 0) return 0.0;
    return n % 2 ? w[n / 2] : 0.5 * (w[n / 2 - 1] + w[n / 2]);
  }
  std::string text() const {
    if (v.empty()) return "       -";
    const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
    char b[96];
    std::snprintf(b, sizeof b, "%8.2f  (%.2f .. %.2f over %zu)", median(), *lo, *hi, v.size());
    return b;
  }
};

inline Spread ratios(const std::vector<double>& a, const std::vector<double>& b) {
  Spread r;
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i) r.v.push_back(a[i] / b[i]);
  return r;
}

}  // namespace iaknn::bench
