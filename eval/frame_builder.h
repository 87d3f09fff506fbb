#pragma once
#include <cstdint>
#include <deque>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

#include "eval/online_scorer.h"
#include "eval/renderer.h"

namespace iaknn::eval {

struct ObservedPoint {
  std::int64_t id = -1;
  double cx_m = 0.0, cy_m = 0.0;  // noisy centre, network frame
};

struct FrameBuilderOptions {
  std::vector<std::string> models;
  std::string scenario, sensor;
  int history_frames = 20;
  int horizon_frames = 50;
  std::int64_t follow_id = -1;  // -1: pick a host automatically
  // The fixed view's x range: an automatic focus is a host inside it (the
  // vehicles fed reach past it, and a host out there would show its trail
  // at the edge but not itself). The follow view: unbounded.
  double view_start_m = -1e300, view_end_m = 1e300;
};

// Composes what a video frame shows from the step-by-step state of a run,
// using only what is known at that step: the online loop feeds it live and
// `iaknn render` feeds it from predictions.h5 in the same order, so both give
// the same frames. The focus host is the followed vehicle, or else (when the
// current one has gone or left the view) the most upstream host of the
// newest predictions that is in view, which stays in view longest.
class FrameBuilder {
 public:
  explicit FrameBuilder(FrameBuilderOptions options);

  // Starts a step: the vehicles to draw (truth) and this step's observations.
  void beginStep(std::int64_t step, double time_s, std::vector<RenderVehicle> vehicles,
                 const std::vector<ObservedPoint>& observed);
  // A prediction made at this step (w.frame == the current step); truth
  // fields are ignored.
  void addPrediction(const ScoredWindow& w);
  void setRmse(std::vector<ModelRmse> rmse) { rmse_ = std::move(rmse); }

  RenderFrame frame() const;
  std::int64_t focusId() const { return focus_id_; }

 private:
  bool present(std::int64_t id) const;
  bool inView(std::int64_t id) const;  // present, and inside the view when chosen automatically
  void adopt(const ScoredWindow& w);

  FrameBuilderOptions o_;
  std::int64_t step_ = -1;
  double time_s_ = 0.0;
  std::vector<RenderVehicle> vehicles_;
  std::unordered_map<std::int64_t, std::deque<sim::Point2>> observed_;  // id -> last H observed centres
  std::vector<ObservedPoint> observed_now_;
  std::vector<ModelRmse> rmse_;

  std::int64_t focus_id_ = -1;
  bool have_prediction_ = false;
  ScoredWindow focus_window_;             // newest prediction of the focus host
  std::vector<sim::Point2> truth_future_;  // focus host truth since that prediction
  // True during a step that started without a focus: the step's most
  // upstream prediction becomes the focus.
  bool choosing_ = false;
  // The newest prediction step's windows: a focus that leaves the view
  // between prediction steps is replaced from them at once.
  std::vector<ScoredWindow> last_batch_;
  std::int64_t last_batch_step_ = -1;
  bool provisional_ = false;  // the focus came from last_batch_ at this step
};

}  // namespace iaknn::eval
