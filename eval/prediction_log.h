#pragma once
#include <cstdint>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/vehicle_state.h"
#include "eval/metrics.h"
#include "eval/online_scorer.h"
#include "sim/simulation.h"

namespace iaknn {
class H5TableWriter;
}

namespace iaknn::eval {

// predictions.h5 of a run: every prediction, and the truth and observed
// states near the study area at every step, enough to re-score or re-render
// without simulating again. W windows, L future frames, N agents stored per
// window (the window's agents, or only its host: attribute record = full or
// host), R state rows.
//   windows/frame int64 [W], windows/time_s float64 [W], windows/host_id int64 [W]
//   windows/agent_ids int64 [W,N], windows/origin float64 [W,2] (network frame)
//   windows/truth_mask uint8 [W,N,L]: the future frames each agent reached
//   models/<i>/mean float32 [W,N,2,L], models/<i>/cov float32 [W,N,3,L] (when the
//     model has one); attributes name, spec
//   (each agent's coordinate over the horizon together: smooth series, which
//   compress better; ScoredWindow and format_version 1 files are [L,N,C])
//   frames/truth/{step int64, id int64, state float32 [R,5] = centre x, y,
//     heading, length, width, class uint8 (NGSIM v_Class, +16 for HOV)}:
//     every vehicle in the view, and every stored agent at each future frame
//     it reached wherever it was. A window's truth is not stored (format
//     version 3; versions 1 and 2 stored windows/truth float32 [W,N,2,L]):
//     it is these rows in the window's scene frame, which is what the online
//     scorer scored against (it rounds the centre to float32 as stored).
//   frames/observed/{step int64, id int64, xy float32 [R,2]} (noisy centres)
//   lanes/{first_point int64 [nl], points float64 [P,2], width float64 [nl],
//     index int64 [nl], ngsim int64 [nl]}; attributes ids, edges, allowed
//     (one lane per line, vClasses space-separated), left_edge_y_m
// Everything is stored losslessly (shuffle + deflate), so a re-render or
// re-score reproduces the run exactly.
// File attributes: format = "iaknn-predictions", format_version, dt_s,
// history_frames, horizon_frames, agents, models (one name per line),
// scenario, seed, sensor_profile, noise_scale, [sensor_overrides], cadence_s, software_version,
// configuration (resolved scenario YAML), view_start_m, view_end_m.
inline constexpr int kPredictionLogVersion = 3;  // reads 1 and 2 too

struct PredictionLogHeader {
  double dt_s = 0.1;
  int history_frames = 20, horizon_frames = 50, agents = 6;
  std::vector<std::string> models, model_specs;
  std::string scenario, sensor_profile, software_version, configuration, network;
  std::uint64_t seed = 0;
  double noise_scale = 1.0, cadence_s = 1.0;
  // sim::SensorSpec::overrides; attribute sensor_overrides ("FIELD=VALUE"
  // per line), present only when there are any.
  std::vector<std::pair<std::string, double>> sensor_overrides;
  double view_start_m = 0.0, view_end_m = 0.0;  // x range of the recorded frames
  // Only each window's host is stored (attribute record = host): its
  // prediction, truth and metrics, a sixth of the file. Read back, such
  // windows have one agent.
  bool host_only = false;
};

// Streams a run into predictions.h5 (temporary name until close()).
class PredictionLogWriter {
 public:
  PredictionLogWriter(const std::filesystem::path& path, PredictionLogHeader header);
  ~PredictionLogWriter();
  // The lane geometry the run drew with (so `render` needs no SUMO).
  void setLanes(const sim::LaneGeometry& lanes);
  // A completed window (the scorer's on_complete, after it observed the
  // step that completed it, before that step's addFrame).
  void addWindow(const ScoredWindow& w);
  // Truth and observation of one step, in step order. Vehicles whose centre
  // lies in [view_start_m, view_end_m] are kept, and so is any vehicle
  // elsewhere that a window stored here scored against: the rows wait
  // horizon_frames steps, until every window that can use them is complete.
  void addFrame(const WorldSnapshot& truth, const WorldSnapshot& observed);
  void close();
  std::int64_t windows() const { return windows_; }

 private:
  struct PendingStep {
    std::int64_t step;
    std::vector<VehicleState> truth;
  };
  void emitTruth(const PendingStep& p);  // the step's rows to keep
  void flush();
  void createModelArrays();  // once the first window shows which models have a covariance
  std::unique_ptr<H5TableWriter> out_;
  PredictionLogHeader header_;
  std::vector<bool> has_cov_;
  std::vector<ScoredWindow> buffer_;
  std::vector<std::int64_t> t_step_, t_id_, o_step_, o_id_;
  std::vector<float> t_state_, o_xy_;
  std::vector<std::uint8_t> t_class_;
  std::deque<PendingStep> pending_;
  std::map<std::int64_t, std::vector<std::int64_t>> needed_;  // step -> ids scored against
  std::int64_t windows_ = 0;
};

// A finished run's predictions.h5, read whole.
struct TruthRow {
  std::int64_t id;
  float cx_m, cy_m, heading_rad, length_m, width_m;
  std::uint8_t vclass;  // NGSIM v_Class, +16 for HOV
};
struct ObservedRow {
  std::int64_t id;
  float cx_m, cy_m;
};
struct PredictionLog {
  PredictionLogHeader header;
  sim::LaneGeometry lanes;
  std::vector<ScoredWindow> windows;                          // in completion order
  std::map<std::int64_t, std::vector<TruthRow>> truth;        // step -> rows
  std::map<std::int64_t, std::vector<ObservedRow>> observed;  // step -> rows
};
// InputError naming the file and array for a missing, foreign, truncated or
// inconsistent file.
PredictionLog readPredictionLog(const std::filesystem::path& path);

// Re-scores a log's windows: the same sums, added in the order the online
// scorer added them, so the metrics are the run's to the bit (for a
// host-only log, its host metrics).
std::vector<MetricsAccumulator> rescore(const PredictionLog& log);

}  // namespace iaknn::eval
