#pragma once
// A scene window of the given shape with every buffer allocated, zero
// features and every agent and frame observed (tests fill in the motion).
#include "core/scene_window.h"

namespace iaknn::test {

inline SceneWindow blankWindow(int H, int L, int N) {
  SceneWindow w;
  w.history = H;
  w.horizon = L;
  w.agents = N;
  w.features = featureCount(N);
  w.agent_ids.resize(N);
  w.agent_mask.assign(N, 1);
  w.inputs.assign(static_cast<std::size_t>(H) * N * w.features, 0.0f);
  w.input_mask.assign(static_cast<std::size_t>(H) * N, 1);
  w.history_truth.assign(static_cast<std::size_t>(H) * N * 2, 0.0f);
  w.targets.assign(static_cast<std::size_t>(L) * N * 2, 0.0f);
  w.target_mask.assign(static_cast<std::size_t>(L) * N, 1);
  return w;
}

}  // namespace iaknn::test
