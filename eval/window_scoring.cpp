#include "eval/window_scoring.h"

#include <cmath>

namespace iaknn::eval {

void scoreWindows(const predictor::Predictions& p, const std::vector<const SceneWindow*>& batch,
                  MetricsAccumulator* m) {
  for (int b = 0; b < static_cast<int>(batch.size()); ++b) {
    const SceneWindow& w = *batch[b];
    m->addWindow();
    for (int n = 0; n < w.agents; ++n) {
      if (!w.agent_mask[n]) continue;
      double sum_d = 0, last_d = 0;
      int reached = 0;
      for (int k = 0; k < w.horizon; ++k) {
        if (!w.target_mask[k * w.agents + n]) continue;
        const double dx = p.meanAt(b, k, n, 0) - w.target(k, n, 0);
        const double dy = p.meanAt(b, k, n, 1) - w.target(k, n, 1);
        const float* cov = p.has_cov()
                               ? &p.cov[((static_cast<std::size_t>(b) * p.horizon + k) * p.agents + n) * 3]
                               : nullptr;
        m->addPoint(k, n == 0, dx, dy, cov);
        last_d = std::hypot(dx, dy);
        sum_d += last_d;
        ++reached;
      }
      if (reached == 0) continue;
      m->addTrajectory(n == 0, sum_d / reached, w.target_mask[(w.horizon - 1) * w.agents + n] != 0, last_d);
    }
  }
}

}  // namespace iaknn::eval
