#include "eval/frame_builder.h"

#include <algorithm>
#include <unordered_set>

#include "sim/window_builder.h"

namespace iaknn::eval {

FrameBuilder::FrameBuilder(FrameBuilderOptions options) : o_(std::move(options)) {
  if (o_.follow_id >= 0) focus_id_ = o_.follow_id;
}

bool FrameBuilder::present(std::int64_t id) const {
  return std::any_of(vehicles_.begin(), vehicles_.end(), [id](const RenderVehicle& v) { return v.id == id; });
}

bool FrameBuilder::inView(std::int64_t id) const {
  if (o_.follow_id >= 0) return present(id);
  return std::any_of(vehicles_.begin(), vehicles_.end(), [&](const RenderVehicle& v) {
    return v.id == id && v.cx_m >= o_.view_start_m && v.cx_m <= o_.view_end_m;
  });
}

void FrameBuilder::beginStep(std::int64_t step, double time_s, std::vector<RenderVehicle> vehicles,
                             const std::vector<ObservedPoint>& observed) {
  step_ = step;
  time_s_ = time_s;
  vehicles_ = std::move(vehicles);
  observed_now_ = observed;
  for (const ObservedPoint& p : observed) {
    auto& d = observed_[p.id];
    d.push_back({p.cx_m, p.cy_m});
    while (static_cast<int>(d.size()) > o_.history_frames) d.pop_front();
  }
  // A vehicle not observed this step breaks its history (dropout or gone).
  std::unordered_set<std::int64_t> seen;
  for (const ObservedPoint& p : observed) seen.insert(p.id);
  for (auto it = observed_.begin(); it != observed_.end();) {
    it = seen.count(it->first) ? std::next(it) : observed_.erase(it);
  }
  if (focus_id_ >= 0 && !inView(focus_id_)) {
    have_prediction_ = false;
    truth_future_.clear();
    if (o_.follow_id < 0) focus_id_ = -1;
  }
  // Gone between prediction steps: the most upstream host of the newest
  // predictions that is in view, with the truth it has met since.
  if (focus_id_ < 0 && o_.follow_id < 0) {
    const ScoredWindow* best = nullptr;
    for (const ScoredWindow& w : last_batch_) {
      if (inView(w.host_id) && (!best || w.origin_x_m < best->origin_x_m)) best = &w;
    }
    if (best) adopt(*best);
    provisional_ = best != nullptr;
  }
  choosing_ = focus_id_ < 0 || provisional_;
  if (have_prediction_) {
    const std::int64_t k = step - focus_window_.frame;
    if (k >= 1 && k <= o_.horizon_frames) {
      for (const RenderVehicle& v : vehicles_) {
        if (v.id == focus_id_) truth_future_.push_back({v.cx_m, v.cy_m});
      }
    }
  }
}

void FrameBuilder::adopt(const ScoredWindow& w) {
  focus_id_ = w.host_id;
  focus_window_ = w;
  have_prediction_ = true;
  truth_future_.clear();
}

void FrameBuilder::addPrediction(const ScoredWindow& w) {
  if (o_.follow_id < 0) {
    if (w.frame != last_batch_step_) last_batch_.clear();
    last_batch_step_ = w.frame;
    last_batch_.push_back(w);
  }
  if (o_.follow_id >= 0) {
    if (w.host_id == o_.follow_id) adopt(w);
    return;
  }
  // A focus taken from the previous predictions gives way to this step's, as
  // a focus lost at a prediction step would.
  if (choosing_ && provisional_) {
    have_prediction_ = false;
    provisional_ = false;
  }
  if (w.host_id == focus_id_ ||
      (choosing_ && inView(w.host_id) &&
       (!have_prediction_ || w.origin_x_m < focus_window_.origin_x_m))) {
    adopt(w);
  }
}

RenderFrame FrameBuilder::frame() const {
  RenderFrame f;
  f.time_s = time_s_;
  f.scenario = o_.scenario;
  f.sensor = o_.sensor;
  f.vehicles = vehicles_;
  f.models = o_.models;
  f.rmse = rmse_;
  f.has_focus = focus_id_ >= 0 && inView(focus_id_);
  if (!f.has_focus) return f;
  RenderFocus& fo = f.focus;
  fo.host_id = focus_id_;
  const auto it = observed_.find(focus_id_);
  if (it != observed_.end()) fo.observed_history.assign(it->second.begin(), it->second.end());
  if (!have_prediction_) return f;
  const ScoredWindow& w = focus_window_;
  const int N = static_cast<int>(w.agent_ids.size());
  for (int n = 1; n < N; ++n) {
    if (w.agent_ids[n] < 0) continue;
    fo.neighbour_ids.push_back(w.agent_ids[n]);
    for (const ObservedPoint& p : observed_now_) {
      if (p.id == w.agent_ids[n]) fo.neighbour_observed.push_back({p.cx_m, p.cy_m});
    }
  }
  fo.predicted_at_s = w.time_s;
  for (std::size_t m = 0; m < w.mean.size(); ++m) {
    RenderPrediction rp;
    rp.model = m < o_.models.size() ? o_.models[m] : "model " + std::to_string(m);
    const int L = static_cast<int>(w.mean[m].size() / (static_cast<std::size_t>(N) * 2));
    for (int k = 0; k < L; ++k) {
      const std::size_t pi = static_cast<std::size_t>(k) * N;  // host = agent 0
      const auto [x, y] = sim::toNetwork(w.mean[m][pi * 2], w.mean[m][pi * 2 + 1], w.origin_x_m, w.origin_y_m);
      rp.mean.push_back({x, y});
      if (!w.cov[m].empty()) {
        // Scene (x right, y forward) -> network (x forward, y left).
        const float* c = &w.cov[m][pi * 3];
        rp.cov.push_back({c[2], -c[1], c[0]});
      }
    }
    fo.predictions.push_back(std::move(rp));
  }
  fo.truth_future = truth_future_;
  return f;
}

}  // namespace iaknn::eval
