#include "core/scene_window.h"

namespace iaknn {

std::vector<std::string> featureNames(int agents) {
  std::vector<std::string> n = {"px", "py", "vx", "vy", "ax", "ay", "w", "l"};
  for (int j = 1; j < agents; ++j) n.push_back("d" + std::to_string(j));
  for (int j = 1; j < agents; ++j) n.push_back("e" + std::to_string(j));
  return n;
}

void mirrorLateral(SceneWindow& w) {
  for (std::size_t i = 0; i < w.inputs.size(); i += static_cast<std::size_t>(w.features)) {
    for (int f : {kPx, kVx, kAx}) w.inputs[i + f] = -w.inputs[i + f];
  }
  for (auto* xy : {&w.history_truth, &w.targets, &w.targets_observed}) {
    for (std::size_t i = 0; i < xy->size(); i += 2) (*xy)[i] = -(*xy)[i];
  }
}

}  // namespace iaknn
