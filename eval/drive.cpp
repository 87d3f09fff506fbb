#include "eval/drive.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <unordered_map>
#include <unordered_set>

#include "core/error.h"
#include "core/progress.h"
#include "eval/planner.h"
#include "sim/network.h"
#include "sim/sensor.h"
#include "sim/sumo_inputs.h"
#include "sim/window_builder.h"
#include "sim/window_export.h"

namespace iaknn::eval {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

constexpr double kHardBrakeMps2 = -3.0;
constexpr double kTtcThresholdS = 1.5;
constexpr double kTtcCapS = 10.0;
// An ego that has not entered this long after its departure time cannot be
// inserted: its route's entry stays full.
constexpr double kInsertWaitS = 30.0;

struct LaneChange {
  bool active = false;
  int from = -1, to = -1;
  double target_y_m = 0.0, start_s = 0.0;
};

struct EgoRun {
  EgoMetrics m;
  double depart_due_s = 0.0;
  bool finished = false;
  std::vector<PredictedAgent> agents;  // the latest predictions
  std::int64_t plan_step = -1;         // step they were made at
  LaneChange lc;
  std::vector<sim::Point2> planned;  // centres over the plan (video)
  double cooldown_until_s = -1e300;
  int last_lane = 0;
  double last_accel = NAN;
  double command_accel = 0.0;  // the planner's last acceleration
  bool colliding = false, braking = false;
};

struct PendingError {
  std::int64_t id;
  double x_m, y_m;
  std::size_t horizon;
};

const VehicleState* findById(const WorldSnapshot& w, std::int64_t id) {
  const auto it = std::lower_bound(w.vehicles.begin(), w.vehicles.end(), id,
                                   [](const VehicleState& v, std::int64_t i) { return v.id < i; });
  return it != w.vehicles.end() && it->id == id ? &*it : nullptr;
}

// The lanes of each edge that a passenger car may use, by SUMO index.
std::unordered_map<std::string, std::vector<bool>> carLanes(const sim::LaneGeometry& g) {
  std::unordered_map<std::string, std::vector<bool>> out;
  for (const sim::LaneShape& l : g.lanes) {
    auto& v = out[l.edge_id];
    if (static_cast<int>(v.size()) <= l.index) v.resize(l.index + 1, false);
    v[l.index] = l.allowed.empty() ||
                 std::find(l.allowed.begin(), l.allowed.end(), "passenger") != l.allowed.end();
  }
  return out;
}

class Episode {
 public:
  Episode(const sim::Scenario& s, predictor::Predictor* model, const std::string& name,
          const DriveOptions& o)
      : s_(s),
        o_(o),
        model_(model),
        planner_(o.planner.empty() ? s.ego.planner : o.planner),
        sensor_(sim::makeRunSensor(s, sim::SensorSpec{o.sensor_profile, o.noise_scale,
                                                      o.sensor_overrides})),
        builder_(sim::windowSpecOf(s)),
        replan_steps_(std::max<std::int64_t>(1, std::llround(s.ego.replan_s / s.step_length_s))) {
    ep_.model = name;
    ep_.planner = planner_;
    // An ego must see its own leader, however dense the next lane's queue.
    builder_.setNeighbours(sim::WindowBuilder::Neighbours::kPlanning);
    if (model_ == nullptr && planner_ != "sumo") {
      throw InputError("planner '" + planner_ + "' needs a predictor (--model)");
    }
    for (int k = 0; k < s.ego.count; ++k) {
      EgoRun e;
      e.m.sumo_id = sim::egoId(k);
      e.depart_due_s = s.warmup_s + s.ego.first_depart_s + k * s.ego.interval_s;
      by_sumo_[e.m.sumo_id] = egos_.size();
      egos_.push_back(std::move(e));
    }
    ep_.neighbours.sum_sq.assign(ep_.neighbours.horizons_s.size(), 0.0);
    ep_.neighbours.n.assign(ep_.neighbours.horizons_s.size(), 0.0);
  }

  DriveEpisode run() {
    const auto t0 = Clock::now();
    auto sim = sim::makeSimulation(o_.sim);
    sim->start(s_);
    lanes_ = carLanes(sim->laneGeometry());
    Progress progress("drive " + ep_.model, s_.warmup_s + s_.duration_s, "sim s");
    auto t_step = Clock::now();
    while (sim->step()) {
      const WorldSnapshot& truth = sim->snapshot();
      const WorldSnapshot observed = sensor_.observe(truth);
      builder_.push(truth, observed);
      if (o_.on_step) o_.on_step(*sim, truth);
      track(truth);
      scoreNeighbours(truth);
      if (truth.step % replan_steps_ == 0) predict(*sim, truth);
      for (EgoRun& e : egos_) {
        if (!e.m.driven || e.finished) continue;
        const VehicleState* v = findById(truth, e.m.id);
        measure(e, *v, truth);
        if (planner_ != "sumo") act(*sim, e, *v, truth);
      }
      if (!o_.video_path.empty()) drawFrame(*sim, truth);
      int driven = 0;
      for (const EgoRun& e : egos_) driven += e.m.driven && !e.finished ? 1 : 0;
      release(*sim, truth);
      ++ep_.steps;
      const auto now = Clock::now();
      if (driven > 0) {
        ep_.driving_sim_s += s_.step_length_s;
        ep_.driving_wall_s += std::chrono::duration<double>(now - t_step).count();
        ep_.max_driven_at_once = std::max(ep_.max_driven_at_once, driven);
      }
      t_step = now;
      if (o_.progress) progress.update(truth.time_s);
    }
    progress.finish();
    if (video_) {
      video_->close();
      ep_.video_path = video_->path().string();
      ep_.video_frames = video_->frames();
    }
    sim->close();
    ep_.simulated_s = s_.warmup_s + s_.duration_s;
    for (EgoRun& e : egos_) ep_.egos.push_back(e.m);
    ep_.wall_s = since(t0);
    return std::move(ep_);
  }

 private:
  // Departures, arrivals, egos that cannot be inserted, and the ego ids.
  void track(const WorldSnapshot& truth) {
    for (const std::string& id : truth.departed) {
      const auto it = by_sumo_.find(id);
      if (it == by_sumo_.end()) continue;
      EgoRun& e = egos_[it->second];
      e.m.inserted = true;
      e.m.depart_s = truth.time_s;
      for (const VehicleState& v : truth.vehicles) {
        if (v.sumo_id == id) e.m.id = v.id;
      }
    }
    for (EgoRun& e : egos_) {
      if (!e.m.inserted && truth.time_s > e.depart_due_s + kInsertWaitS) {
        throw InputError(s_.source.string() + ": field 'ego': " + e.m.sumo_id + " (due at " +
                         std::to_string(e.depart_due_s) + " s) could not be inserted within " +
                         std::to_string(static_cast<int>(kInsertWaitS)) +
                         " s: the route's entry stays full. Allowed: fewer egos (ego.count), a "
                         "longer ego.interval_s or less demand");
      }
      if (e.m.inserted && !e.finished && e.m.id >= 0 && findById(truth, e.m.id) == nullptr) {
        finish(e, truth.time_s);  // arrived or teleported
      }
    }
  }

  // At the replanning cadence: every ego with a full window predicts; the
  // first window in the study area starts its driven span.
  void predict(sim::Simulation& sim, const WorldSnapshot& truth) {
    std::vector<std::int64_t> eligible = builder_.eligibleHosts(truth.step);
    std::unordered_set<std::int64_t> ok(eligible.begin(), eligible.end());
    std::vector<SceneWindow> windows;
    std::vector<EgoRun*> owners;
    for (EgoRun& e : egos_) {
      if (e.finished || e.m.id < 0 || !ok.count(e.m.id)) continue;
      if (!e.m.driven) {
        e.m.driven = true;
        e.m.start_s = truth.time_s;
        if (const VehicleState* v = findById(truth, e.m.id)) {
          e.last_lane = v->ngsim_lane;
          e.command_accel = v->accel_mps2;
        }
        if (planner_ != "sumo") sim.takeControl(e.m.sumo_id);
      }
      if (model_ == nullptr) continue;
      auto w = builder_.build(e.m.id, truth.step);
      if (!w) continue;
      windows.push_back(std::move(*w));
      owners.push_back(&e);
    }
    if (windows.empty()) return;
    std::vector<const SceneWindow*> batch;
    for (const auto& w : windows) batch.push_back(&w);
    const auto t0 = Clock::now();
    const predictor::Predictions p = model_->predict(batch);
    ep_.model_s += since(t0);
    ep_.predictions += static_cast<std::int64_t>(batch.size());
    for (std::size_t b = 0; b < batch.size(); ++b) {
      owners[b]->agents = toAgents(p, static_cast<int>(b), *batch[b], truth.step);
      owners[b]->plan_step = truth.step;
    }
  }

  // A window's predicted neighbours in the network frame; queues their
  // open-loop errors.
  std::vector<PredictedAgent> toAgents(const predictor::Predictions& p, int b, const SceneWindow& w,
                                       std::int64_t step) {
    std::vector<PredictedAgent> out;
    const int last = w.history - 1;
    for (int n = 1; n < w.agents; ++n) {
      if (!w.agent_mask[n]) continue;
      PredictedAgent a;
      a.id = w.agent_ids[n];
      if (w.input_mask[last * w.agents + n]) a.length_m = w.input(last, n, kLength);
      for (int k = 0; k < p.horizon; ++k) {
        const float sx = p.meanAt(b, k, n, 0), sy = p.meanAt(b, k, n, 1);
        if (!std::isfinite(sx) || !std::isfinite(sy)) {
          throw RuntimeFailure("model '" + ep_.model + "' predicted a non-finite position at t = " +
                               std::to_string(w.time_s) + " s");
        }
        const auto [x, y] = sim::toNetwork(sx, sy, w.origin_x_m, w.origin_y_m);
        a.x_m.push_back(x);
        a.y_m.push_back(y);
        // Scene y is along the road, scene x across it.
        a.sigma_x_m.push_back(p.has_cov() ? std::sqrt(std::max(0.0f, p.covAt(b, k, n, 2))) : 0.0);
        a.sigma_y_m.push_back(p.has_cov() ? std::sqrt(std::max(0.0f, p.covAt(b, k, n, 0))) : 0.0);
      }
      const auto& hs = ep_.neighbours.horizons_s;
      for (std::size_t h = 0; h < hs.size(); ++h) {
        const int k = static_cast<int>(std::lround(hs[h] / s_.step_length_s));
        if (k > p.horizon) continue;
        pending_.emplace(step + k, PendingError{a.id, a.x_m[k - 1], a.y_m[k - 1], h});
      }
      out.push_back(std::move(a));
    }
    return out;
  }

  void scoreNeighbours(const WorldSnapshot& truth) {
    while (!pending_.empty() && pending_.begin()->first <= truth.step) {
      const auto node = pending_.extract(pending_.begin());
      const PendingError& pe = node.mapped();
      if (node.key() != truth.step) continue;
      const VehicleState* v = findById(truth, pe.id);
      if (v == nullptr) continue;  // left the road
      const auto [cx, cy] = sim::centreOf(*v);
      ep_.neighbours.sum_sq[pe.horizon] += (cx - pe.x_m) * (cx - pe.x_m) + (cy - pe.y_m) * (cy - pe.y_m);
      ep_.neighbours.n[pe.horizon] += 1.0;
    }
  }

  // Who the ego touched: the nearest other vehicle in SUMO's collision list.
  static CollisionEvent collisionEvent(const VehicleState& v, const WorldSnapshot& truth) {
    CollisionEvent c;
    c.time_s = truth.time_s;
    c.ego_speed_mps = v.speed_mps;
    double best = 1e300;
    for (const VehicleState& o : truth.vehicles) {
      if (o.id == v.id || std::find(truth.collided.begin(), truth.collided.end(), o.sumo_id) ==
                              truth.collided.end()) {
        continue;
      }
      const double d = std::hypot(o.x_m - v.x_m, o.y_m - v.y_m);
      if (d >= best) continue;
      best = d;
      c.other = o.sumo_id;
      c.dx_m = o.x_m - v.x_m;
      c.dy_m = o.y_m - v.y_m;
      c.other_speed_mps = o.speed_mps;
    }
    return c;
  }

  // The closed-loop metrics of one driven step, from the truth.
  void measure(EgoRun& e, const VehicleState& v, const WorldSnapshot& truth) {
    const double dt = s_.step_length_s;
    EgoMetrics& m = e.m;
    m.driven_s += dt;
    m.distance_m += v.speed_mps * dt;
    const bool colliding =
        std::find(truth.collided.begin(), truth.collided.end(), m.sumo_id) != truth.collided.end();
    if (colliding && !e.colliding) {
      ++m.collisions;
      m.collision_events.push_back(collisionEvent(v, truth));
    }
    e.colliding = colliding;
    const bool braking = v.accel_mps2 < kHardBrakeMps2;
    if (braking && !e.braking) ++m.hard_brakes;
    if (braking) m.hard_brake_s += dt;
    e.braking = braking;
    if (std::isfinite(e.last_accel)) {
      const double jerk = (v.accel_mps2 - e.last_accel) / dt;
      m.sum_jerk2 += jerk * jerk;
      ++m.jerk_n;
    }
    e.last_accel = v.accel_mps2;
    if (v.ngsim_lane != 0 && e.last_lane != 0 && v.ngsim_lane != e.last_lane) ++m.lane_changes;
    if (v.ngsim_lane != 0) e.last_lane = v.ngsim_lane;
    // The true leader and follower: nearest ahead / behind in the ego's lane.
    const VehicleState* leader = nullptr;
    const VehicleState* follower = nullptr;
    for (const VehicleState& o : truth.vehicles) {
      if (o.id == v.id || std::abs(o.y_m - v.y_m) >= 1.85) continue;
      if (o.x_m > v.x_m) {
        if (leader == nullptr || o.x_m < leader->x_m) leader = &o;
      } else if (follower == nullptr || o.x_m > follower->x_m) {
        follower = &o;
      }
    }
    if (leader != nullptr) {
      const double gap = leader->x_m - leader->length_m - v.x_m;
      m.min_gap_m = std::min(m.min_gap_m, gap);
      const double closing = v.speed_mps - leader->speed_mps;
      if (closing > 0.0) {
        const double ttc = std::max(0.0, gap) / closing;
        m.min_ttc_s = std::min(m.min_ttc_s, ttc);
        if (ttc < kTtcThresholdS) m.ttc_below_1_5_s += dt;
        ep_.ttc_samples_s.push_back(std::min(ttc, kTtcCapS));
      }
    }
    if (follower != nullptr && v.x_m - v.length_m - follower->x_m < 100.0) {
      m.follower_min_accel_mps2 = std::min(m.follower_min_accel_mps2, follower->accel_mps2);
      if (follower->accel_mps2 < kHardBrakeMps2) m.follower_hard_brake_s += dt;
    }
  }

  // The planner's decision at this step, applied from the next one.
  void act(sim::Simulation& sim, EgoRun& e, const VehicleState& v, const WorldSnapshot& truth) {
    const sim::PlannerParams& p = s_.ego.params;
    const auto [cx, cy] = sim::centreOf(v);
    PlanInput in;
    in.ego = {cx, cy, v.speed_mps, v.length_m};
    in.agents = &e.agents;
    in.offset = static_cast<int>(truth.step - e.plan_step);
    in.dt_s = s_.step_length_s;
    in.desired_speed_mps = sim.allowedSpeed(e.m.sumo_id);
    const double lane_y = cy - v.lateral_offset_m;
    double a = safeAcceleration(in, lane_y, p);
    if (e.lc.active) {
      a = std::min(a, safeAcceleration(in, e.lc.target_y_m, p));
      followLaneChange(sim, e, v, in, a, truth.time_s);
    } else if (planner_ == "predictive-lc" && truth.time_s >= e.cooldown_until_s &&
               truth.step == e.plan_step) {
      startLaneChange(sim, e, v, in, lane_y, truth.time_s);
    }
    // Comfort: acceleration rises at a bounded jerk; braking is immediate.
    a = std::min(a, e.command_accel + p.jerk_max_mps3 * s_.step_length_s);
    e.command_accel = a;
    sim.commandSpeed(e.m.sumo_id, v.speed_mps + a * s_.step_length_s);
    if (!o_.video_path.empty()) {
      e.planned.clear();
      const double y = e.lc.active ? e.lc.target_y_m : lane_y;
      const int steps = static_cast<int>(std::lround(p.plan_horizon_s / s_.step_length_s));
      for (int j = 0; j <= steps; ++j) {
        e.planned.push_back({cx + travelled(v.speed_mps, a, j * s_.step_length_s, nullptr), y});
      }
    }
  }

  void startLaneChange(sim::Simulation& sim, EgoRun& e, const VehicleState& v, const PlanInput& in,
                       double lane_y, double time_s) {
    std::string edge;
    int index = 0;
    if (v.lane_id.empty() || v.lane_id[0] == ':' || !sim::splitLaneId(v.lane_id, &edge, &index)) return;
    const auto it = lanes_.find(edge);
    if (it == lanes_.end()) return;
    const auto& ok = it->second;
    const bool left = index + 1 < static_cast<int>(ok.size()) && ok[index + 1];
    const bool right = index >= 1 && ok[index - 1];
    const double width = builder_.spec().lane_width_m;
    const LaneChoice c = chooseLane(in, lane_y, width, left, right, s_.ego.params);
    if (c.direction == 0) return;
    e.lc = {true, index, index + c.direction, lane_y + c.direction * width, time_s};
    sim.commandLaneChange(e.m.sumo_id, e.lc.to, s_.ego.params.lc_duration_s + 2.0);
  }

  // A manoeuvre under way completes, or is aborted while the ego is still
  // in its lane when the target lane stops being safe.
  void followLaneChange(sim::Simulation& sim, EgoRun& e, const VehicleState& v, const PlanInput& in,
                        double a, double time_s) {
    const sim::PlannerParams& p = s_.ego.params;
    const bool arrived = v.lane_index == e.lc.to && std::abs(v.lateral_offset_m) < 0.3;
    const bool overdue = time_s - e.lc.start_s > p.lc_duration_s + 2.0;
    if (arrived || overdue) {
      if (!arrived) ++e.m.lane_changes_aborted;
      e.lc.active = false;
      e.cooldown_until_s = time_s + p.lc_cooldown_s;
      return;
    }
    if (v.lane_index == e.lc.from && !laneChangeSafe(in, e.lc.target_y_m, a, p)) {
      sim.commandLaneChange(e.m.sumo_id, e.lc.from, p.lc_cooldown_s);
      ++e.m.lane_changes_aborted;
      e.lc.active = false;
      e.cooldown_until_s = time_s + p.lc_cooldown_s;
    }
  }

  // One video frame while the followed ego is driven.
  void drawFrame(const sim::Simulation& sim, const WorldSnapshot& truth) {
    if (o_.video_ego < 0 || o_.video_ego >= static_cast<int>(egos_.size())) return;
    const EgoRun& e = egos_[o_.video_ego];
    if (!e.m.driven || e.finished) return;
    if (!renderer_) {
      RenderOptions r = o_.render;
      r.view = RenderView::kFollow;
      r.closed_loop = true;
      renderer_ = std::make_unique<Renderer>(sim.laneGeometry(), r);
      video_ = std::make_unique<VideoWriter>(o_.video_path, r.fps, r.width_px, r.height_px);
    }
    RenderFrame f;
    f.time_s = truth.time_s;
    f.scenario = s_.name;
    f.sensor = o_.sensor_profile;
    f.models = {ep_.model};
    for (const VehicleState& v : truth.vehicles) {
      const auto [cx, cy] = sim::centreOf(v);
      f.vehicles.push_back({v.id, cx, cy, v.heading_rad, v.length_m, v.width_m, v.vclass, v.hov});
    }
    f.has_focus = true;
    RenderFocus& focus = f.focus;
    focus.host_id = e.m.id;
    focus.ego = true;
    focus.planned_path = e.planned;
    focus.predicted_at_s = e.plan_step >= 0 ? e.plan_step * s_.step_length_s : -1.0;
    const int offset = static_cast<int>(truth.step - e.plan_step);
    for (const PredictedAgent& a : e.agents) {
      focus.neighbour_ids.push_back(a.id);
      RenderPrediction rp;
      rp.model = ep_.model;
      for (int k = std::max(0, offset - 1); k < a.steps(); ++k) {
        rp.mean.push_back({a.x_m[k], a.y_m[k]});
        rp.cov.push_back({a.sigma_x_m[k] * a.sigma_x_m[k], 0.0, a.sigma_y_m[k] * a.sigma_y_m[k]});
      }
      focus.predictions.push_back(std::move(rp));
    }
    video_->write(renderer_->render(f));
  }

  // Egos that leave the study area go back to SUMO.
  void release(sim::Simulation& sim, const WorldSnapshot& truth) {
    for (EgoRun& e : egos_) {
      if (!e.m.driven || e.finished) continue;
      const VehicleState* v = findById(truth, e.m.id);
      if (v->x_m <= s_.study_area.end_m) continue;
      finish(e, truth.time_s);
      if (planner_ != "sumo") sim.release(e.m.sumo_id);
    }
  }

  void finish(EgoRun& e, double time_s) {
    e.finished = true;
    if (e.m.driven) e.m.end_s = time_s;
  }

  const sim::Scenario& s_;
  const DriveOptions& o_;
  predictor::Predictor* model_;
  std::string planner_;
  sim::Sensor sensor_;
  sim::WindowBuilder builder_;
  std::int64_t replan_steps_;
  std::vector<EgoRun> egos_;
  std::unordered_map<std::string, std::size_t> by_sumo_;
  std::unordered_map<std::string, std::vector<bool>> lanes_;
  std::multimap<std::int64_t, PendingError> pending_;
  std::unique_ptr<Renderer> renderer_;
  std::unique_ptr<VideoWriter> video_;
  DriveEpisode ep_;
};

}  // namespace

int DriveEpisode::collisions() const {
  int n = 0;
  for (const auto& e : egos) n += e.collisions;
  return n;
}

double DriveEpisode::drivenS() const {
  double t = 0.0;
  for (const auto& e : egos) t += e.driven_s;
  return t;
}

DriveEpisode runDriveEpisode(const sim::Scenario& scenario, predictor::Predictor* model,
                             const std::string& model_name, const DriveOptions& options) {
  if (scenario.ego.count <= 0) {
    throw InputError(scenario.source.string() +
                     ": has no 'ego' section; drive needs one (docs/closed-loop.md)");
  }
  const std::string planner = options.planner.empty() ? scenario.ego.planner : options.planner;
  if (std::find(sim::plannerNames().begin(), sim::plannerNames().end(), planner) ==
      sim::plannerNames().end()) {
    std::string names;
    for (const auto& n : sim::plannerNames()) names += (names.empty() ? "" : ", ") + n;
    throw InputError("planner '" + planner + "' does not exist; allowed: " + names);
  }
  Episode ep(scenario, model, model_name, options);
  return ep.run();
}

}  // namespace iaknn::eval
