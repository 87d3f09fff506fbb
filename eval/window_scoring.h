#pragma once
#include <vector>

#include "core/scene_window.h"
#include "eval/metrics.h"
#include "predictor/predictor.h"

namespace iaknn::eval {

// Scores predictions of a batch against the windows' ground-truth targets:
// every unmasked agent, every future frame with ground truth.
void scoreWindows(const predictor::Predictions& p, const std::vector<const SceneWindow*>& batch,
                  MetricsAccumulator* metrics);

}  // namespace iaknn::eval
