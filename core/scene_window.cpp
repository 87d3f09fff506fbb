#include "core/scene_window.h"

namespace iaknn {

std::vector<std::string> featureNames(int agents) {
  std::vector<std::string> n = {"px", "py", "vx", "vy", "ax", "ay", "w", "l"};
  for (int j = 1; j < agents; ++j) n.push_back("d" + std::to_string(j));
  for (int j = 1; j < agents; ++j) n.push_back("e" + std::to_string(j));
  return n;
}

}  // namespace iaknn
