#include "core/scene_window.h"

#include <algorithm>
#include <cmath>

namespace iaknn {

std::vector<std::string> featureNames(int agents) {
  std::vector<std::string> n = {"px", "py", "vx", "vy", "ax", "ay", "w", "l"};
  for (int j = 1; j < agents; ++j) n.push_back("d" + std::to_string(j));
  for (int j = 1; j < agents; ++j) n.push_back("e" + std::to_string(j));
  return n;
}

namespace {

// Where each agent goes once mirrored: the host stays first, the present
// neighbours' lane groups swap sides (the builder's order within a lane is
// along the road, which a reflection keeps), padding stays last.
std::vector<int> mirroredOrder(const SceneWindow& w, double lane_width_m) {
  const int N = w.agents, last = w.history - 1;
  std::vector<int> offset(N, 0), from = {0};
  int running = -1;
  for (int n = 1; n < N; ++n) {
    if (!w.agent_mask[n]) continue;
    int o = 0;
    for (int h = last; h >= 0; --h) {  // the last frame that observed it
      if (!w.input_mask[h * N + n]) continue;
      o = static_cast<int>(std::lround(w.input(h, n, kPx) / lane_width_m));
      break;
    }
    // The builder's groups are in order; a rounding at a boundary keeps it.
    running = std::max(running, std::clamp(o, -1, 1));
    offset[n] = running;
  }
  for (int group = 1; group >= -1; --group) {
    for (int n = 1; n < N; ++n) {
      if (w.agent_mask[n] && offset[n] == group) from.push_back(n);
    }
  }
  for (int n = 1; n < N; ++n) {
    if (!w.agent_mask[n]) from.push_back(n);
  }
  return from;  // new slot k holds old agent from[k]
}

// Per-agent blocks of `width` values in frames of N agents, re-ordered.
template <typename T>
void permuteAgents(std::vector<T>& v, int N, int width, const std::vector<int>& from) {
  if (v.empty()) return;
  const std::vector<T> old = v;
  const std::size_t frames = v.size() / (static_cast<std::size_t>(N) * width);
  for (std::size_t f = 0; f < frames; ++f) {
    for (int k = 0; k < N; ++k) {
      std::copy_n(old.begin() + (f * N + from[k]) * width, width, v.begin() + (f * N + k) * width);
    }
  }
}

}  // namespace

void mirrorLateral(SceneWindow& w, double lane_width_m) {
  const int N = w.agents, F = w.features;
  const std::vector<int> from = mirroredOrder(w, lane_width_m);
  std::vector<int> to(N);
  for (int k = 0; k < N; ++k) to[from[k]] = k;
  // Agent i's distance slot of agent j counts the agents other than i
  // before j; in the new order that is to[j] less one if to[i] < to[j].
  const std::vector<float> old = w.inputs;
  for (int h = 0; h < w.history; ++h) {
    for (int i = 0; i < N; ++i) {
      const float* src = &old[(static_cast<std::size_t>(h) * N + i) * F];
      float* dst = &w.inputs[(static_cast<std::size_t>(h) * N + to[i]) * F];
      std::copy_n(src, kFirstDistance, dst);
      for (int f : {kPx, kVx, kAx}) dst[f] = -dst[f];
      int slot = 0;
      for (int j = 0; j < N; ++j) {
        if (j == i) continue;
        const int s = to[j] - (to[i] < to[j] ? 1 : 0);
        dst[kFirstDistance + s] = src[kFirstDistance + slot];
        dst[kFirstDistance + (N - 1) + s] = src[kFirstDistance + (N - 1) + slot];
        ++slot;
      }
    }
  }
  permuteAgents(w.agent_ids, N, 1, from);
  permuteAgents(w.agent_mask, N, 1, from);
  permuteAgents(w.input_mask, N, 1, from);
  permuteAgents(w.target_mask, N, 1, from);
  for (auto* xy : {&w.history_truth, &w.targets, &w.targets_observed}) {
    permuteAgents(*xy, N, 2, from);
    for (std::size_t i = 0; i < xy->size(); i += 2) (*xy)[i] = -(*xy)[i];
  }
}

}  // namespace iaknn
