#include "eval/online_scorer.h"

#include <cmath>

#include "core/error.h"
#include "sim/window_builder.h"

namespace iaknn::eval {

OnlineScorer::OnlineScorer(std::vector<std::string> models, int horizon_frames, int agents,
                           double dt_s)
    : models_(std::move(models)), horizon_(horizon_frames), agents_(agents) {
  for (std::size_t i = 0; i < models_.size(); ++i) metrics_.emplace_back(horizon_frames, dt_s);
}

void OnlineScorer::submit(int model, const std::vector<const SceneWindow*>& batch,
                          const predictor::Predictions& p) {
  const int M = static_cast<int>(models_.size());
  if (model < 0 || model >= M) throw std::logic_error("OnlineScorer: model index out of range");
  if (batch.empty()) return;
  if (p.batch != static_cast<int>(batch.size()) || p.horizon != horizon_ || p.agents != agents_) {
    throw InputError("model '" + models_[model] + "' predicted " + std::to_string(p.horizon) +
                     " frames × " + std::to_string(p.agents) + " agents; the run needs " +
                     std::to_string(horizon_) + " × " + std::to_string(agents_) +
                     " (checkpoint trained for another window shape?)");
  }
  const std::size_t L = horizon_, N = agents_;
  if (model == 0) {
    for (const SceneWindow* w : batch) {
      Pending e;
      e.w.frame = w->frame;
      e.w.time_s = w->time_s;
      e.w.host_id = w->host_id;
      e.w.origin_x_m = w->origin_x_m;
      e.w.origin_y_m = w->origin_y_m;
      e.w.agent_ids = w->agent_ids;
      e.w.mean.resize(M);
      e.w.cov.resize(M);
      e.w.truth.assign(L * N * 2, 0.0f);
      e.w.truth_mask.assign(L * N, 0);
      e.agents.resize(N);
      for (std::size_t n = 0; n < N; ++n) {
        e.agents[n].alive = w->agent_mask[n] != 0;
        e.agents[n].sum_d.assign(M, 0.0);
        e.agents[n].last_d.assign(M, 0.0);
        counts_.agents_predicted += e.agents[n].alive;
      }
      ++counts_.windows;
      queue_.push_back(std::move(e));
    }
  }
  if (queue_.size() < batch.size())
    throw std::logic_error("OnlineScorer: model 0 must submit first");
  last_batch_ = batch.size();
  const std::size_t first = queue_.size() - batch.size();
  for (std::size_t b = 0; b < batch.size(); ++b) {
    Pending& e = queue_[first + b];
    if (e.w.frame != batch[b]->frame || e.w.host_id != batch[b]->host_id || e.submitted != model) {
      throw std::logic_error("OnlineScorer: models must submit the same batch in model order");
    }
    const std::size_t mean_n = L * N * 2, cov_n = L * N * 3;
    e.w.mean[model].assign(p.mean.begin() + b * mean_n, p.mean.begin() + (b + 1) * mean_n);
    if (p.has_cov())
      e.w.cov[model].assign(p.cov.begin() + b * cov_n, p.cov.begin() + (b + 1) * cov_n);
    ++e.submitted;
  }
}

std::vector<const ScoredWindow*> OnlineScorer::lastBatch() const {
  std::vector<const ScoredWindow*> out;
  for (std::size_t i = queue_.size() - std::min(last_batch_, queue_.size()); i < queue_.size();
       ++i) {
    out.push_back(&queue_[i].w);
  }
  return out;
}

const VehicleState* OnlineScorer::TruthIndex::find(std::int64_t id) const {
  if (id >= 0 && static_cast<std::size_t>(id) < dense.size()) return dense[id];
  const auto it = sparse.find(id);
  return it == sparse.end() ? nullptr : it->second;
}

void OnlineScorer::TruthIndex::reset(const WorldSnapshot& truth) {
  for (std::int64_t id : filled) dense[id] = nullptr;
  filled.clear();
  sparse.clear();
  for (const VehicleState& v : truth.vehicles) {
    // Stable ids are small and dense (assigned in order of appearance), so
    // a flat table indexed by id beats a hash; anything else goes to the map.
    if (v.id >= 0 && v.id < kDenseIds) {
      if (static_cast<std::size_t>(v.id) >= dense.size())
        dense.resize(std::max<std::size_t>(v.id + 1, dense.size() * 2), nullptr);
      dense[v.id] = &v;
      filled.push_back(v.id);
    } else {
      sparse.emplace(v.id, &v);
    }
  }
}

void OnlineScorer::observe(const WorldSnapshot& truth) {
  last_batch_ = 0;
  if (queue_.empty()) return;
  index_.reset(truth);
  const int M = static_cast<int>(models_.size());
  const int N = agents_;
  for (Pending& e : queue_) {
    if (e.complete) continue;
    const std::int64_t k = truth.step - e.w.frame - 1;
    if (k < 0) continue;  // submitted at this step: its future starts next step
    if (k >= horizon_) {  // a step was skipped: nothing more can be scored
      finish(e, truth.step);
      continue;
    }
    bool any_alive = false;
    for (int n = 0; n < N; ++n) {
      AgentState& a = e.agents[n];
      if (!a.alive) continue;
      const VehicleState* v = index_.find(e.w.agent_ids[n]);
      if (!v) {
        a.alive = false;  // left the simulation: scored up to here
        continue;
      }
      any_alive = true;
      const auto [cx, cy] = sim::recordedCentreOf(*v);
      float tx = 0, ty = 0;
      sim::toScene(cx, cy, e.w.origin_x_m, e.w.origin_y_m, &tx, &ty);
      const std::size_t pi = (static_cast<std::size_t>(k) * N + n);
      e.w.truth[pi * 2] = tx;
      e.w.truth[pi * 2 + 1] = ty;
      e.w.truth_mask[pi] = 1;
      for (int m = 0; m < M; ++m) {
        const double dx = e.w.mean[m][pi * 2] - tx;
        const double dy = e.w.mean[m][pi * 2 + 1] - ty;
        metrics_[m].addPoint(static_cast<int>(k), n == 0, dx, dy,
                             e.w.cov[m].empty() ? nullptr : &e.w.cov[m][pi * 3]);
        a.last_d[m] = std::hypot(dx, dy);
        a.sum_d[m] += a.last_d[m];
      }
      ++a.reached;
    }
    if (!any_alive || k == horizon_ - 1) finish(e, truth.step);
  }
  while (!queue_.empty() && queue_.front().complete) {
    if (on_complete) on_complete(queue_.front().w);
    queue_.pop_front();
  }
}

void OnlineScorer::finish(Pending& e, std::int64_t step) {
  e.w.complete_step = step;
  const int M = static_cast<int>(models_.size());
  for (int n = 0; n < agents_; ++n) {
    if (e.w.agent_ids[n] < 0) continue;
    const AgentState& a = e.agents[n];
    const bool complete = e.w.truth_mask[static_cast<std::size_t>(horizon_ - 1) * agents_ + n] != 0;
    if (!complete) {
      ++counts_.agents_left_early;
      if (n == 0) ++counts_.host_left_early;
      if (n == 0 && a.reached == 0) ++counts_.host_never_scored;
    }
    if (a.reached == 0) continue;
    for (int m = 0; m < M; ++m) {
      metrics_[m].addTrajectory(n == 0, a.sum_d[m] / a.reached, complete, a.last_d[m]);
    }
  }
  for (int m = 0; m < M; ++m) {
    metrics_[m].addWindow();
    if (e.agents[0].reached == 0) metrics_[m].addDropped();
  }
  e.complete = true;
}

}  // namespace iaknn::eval
