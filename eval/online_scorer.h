#pragma once
#include <cstdint>
#include <deque>
#include <functional>
#include <string>
#include <unordered_map>
#include <vector>

#include "core/scene_window.h"
#include "core/vehicle_state.h"
#include "eval/metrics.h"
#include "predictor/predictor.h"

namespace iaknn::eval {

// One prediction time of one host, with every model's output and, as SUMO
// produces it, the ground truth it is scored against (scene frame, metres;
// each centre rounded to float32 first, as predictions.h5 records it, so
// that the recorded frames give back this truth to the bit).
struct ScoredWindow {
  std::int64_t frame = 0;  // step of the last observed frame
  double time_s = 0.0;
  std::int64_t host_id = -1;
  double origin_x_m = 0.0, origin_y_m = 0.0;  // network frame
  std::vector<std::int64_t> agent_ids;        // [N], -1 = padding
  std::vector<std::vector<float>> mean;       // per model [L][N][2]
  std::vector<std::vector<float>> cov;        // per model [L][N][3]; empty = none
  std::vector<float> truth;                   // [L][N][2]
  std::vector<std::uint8_t> truth_mask;       // [L][N]
  // The step whose observe() completed the window: the order in which the
  // scorer added the windows' trajectory sums (rescore() repeats it).
  std::int64_t complete_step = -1;
};

// The pending queue of the online loop (`eval::Scorer` in ARCHITECTURE.md).
// submit() queues the predictions made at a window's last observed step s;
// observe() with the ground truth of step s + 1 + k scores every queued
// prediction at future frame k, for each agent still in the simulation. An
// agent missing from a frame has left (arrived or teleported): it is scored
// for the frames it reached, never again, and counted as left early. A
// window is complete after frame L - 1 or once all its agents have left;
// complete windows are handed to on_complete in submission order.
class OnlineScorer {
 public:
  OnlineScorer(std::vector<std::string> models, int horizon_frames, int agents, double dt_s);

  // One model's predictions for the windows of one prediction time. Model 0
  // queues the windows; models 1.. must then submit the same batch.
  void submit(int model, const std::vector<const SceneWindow*>& batch,
              const predictor::Predictions& p);
  // Call once per step, in step order, before submitting that step's
  // predictions.
  void observe(const WorldSnapshot& truth);

  // Counts of agents (host or not) whose prediction ended because the agent
  // left before the last horizon frame.
  struct Counts {
    std::int64_t windows = 0;  // prediction times × hosts
    std::int64_t host_left_early = 0;
    std::int64_t agents_predicted = 0;   // unmasked agents over all windows
    std::int64_t agents_left_early = 0;  // host included
    std::int64_t host_never_scored = 0;  // host gone before its first future frame
  };
  const Counts& counts() const { return counts_; }
  const MetricsAccumulator& metrics(int model) const { return metrics_[model]; }
  std::size_t pending() const { return queue_.size(); }
  const std::vector<std::string>& models() const { return models_; }
  // The queued windows of the newest batch (every model's mean and cov, no
  // truth yet), valid until the next observe().
  std::vector<const ScoredWindow*> lastBatch() const;

  std::function<void(const ScoredWindow&)> on_complete;

 private:
  struct AgentState {
    bool alive = false;
    int reached = 0;
    std::vector<double> sum_d, last_d;  // per model
  };
  struct Pending {
    ScoredWindow w;
    std::vector<AgentState> agents;
    int submitted = 0;  // models that have submitted
    bool complete = false;
  };
  void finish(Pending& p, std::int64_t step);

  // The truth of the current step by stable id, rebuilt once per observe().
  struct TruthIndex {
    static constexpr std::int64_t kDenseIds = std::int64_t{1} << 24;
    std::vector<const VehicleState*> dense;  // by id; ids are assigned 1, 2, ...
    std::vector<std::int64_t> filled;        // the entries of dense set this step
    std::unordered_map<std::int64_t, const VehicleState*> sparse;  // ids outside dense
    void reset(const WorldSnapshot& truth);
    const VehicleState* find(std::int64_t id) const;
  };

  std::vector<std::string> models_;
  int horizon_, agents_;
  std::vector<MetricsAccumulator> metrics_;
  std::deque<Pending> queue_;
  std::size_t last_batch_ = 0;
  TruthIndex index_;
  Counts counts_;
};

}  // namespace iaknn::eval
