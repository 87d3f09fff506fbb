#include "eval/metrics.h"

#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

namespace iaknn::eval {

MetricsAccumulator::MetricsAccumulator(int horizon_frames, double dt_s) : horizon_(horizon_frames), dt_(dt_s) {
  for (Group* g : {&host_, &all_}) {
    g->sq.assign(horizon_, 0);
    g->n.assign(horizon_, 0);
    g->nll.assign(horizon_, 0);
    g->nll_n.assign(horizon_, 0);
    g->in1.assign(horizon_, 0);
    g->in2.assign(horizon_, 0);
  }
}

void MetricsAccumulator::addPoint(int k, bool host, double dx, double dy, const float* cov) {
  if (k < 0 || k >= horizon_) return;
  for (Group* g : {&all_, host ? &host_ : nullptr}) {
    if (!g) continue;
    g->sq[k] += dx * dx + dy * dy;
    ++g->n[k];
    if (cov) {
      const double a = cov[0], b = cov[1], c = cov[2];
      const double det = a * c - b * b;
      if (det > 0 && a > 0) {
        const double m2 = (c * dx * dx - 2 * b * dx * dy + a * dy * dy) / det;  // dᵀΣ⁻¹d
        g->nll[k] += 0.5 * std::log(4 * M_PI * M_PI * det) + 0.5 * m2;
        ++g->nll_n[k];
        g->in1[k] += m2 <= 1.0;
        g->in2[k] += m2 <= 4.0;
      }
    }
  }
}

void MetricsAccumulator::addTrajectory(bool host, double mean_d, bool complete, double final_d) {
  for (Group* g : {&all_, host ? &host_ : nullptr}) {
    if (!g) continue;
    ++g->trajectories;
    g->ade_sum += mean_d;
    if (complete) {
      ++g->complete;
      g->fde_sum += final_d;
      g->misses += final_d > kMissThresholdM;
    }
  }
}

double MetricsAccumulator::rmse(bool host, int horizon_s) const {
  const Group& g = host ? host_ : all_;
  const int k = static_cast<int>(std::lround(horizon_s / dt_)) - 1;
  if (k < 0 || k >= horizon_ || g.n[k] == 0) return std::numeric_limits<double>::quiet_NaN();
  return std::sqrt(g.sq[k] / g.n[k]);
}

nlohmann::json MetricsAccumulator::groupJson(const Group& g) const {
  nlohmann::json j;
  nlohmann::json rmse = nlohmann::json::object(), nll = nlohmann::json::object(), c1 = nlohmann::json::object(),
                 c2 = nlohmann::json::object(), points = nlohmann::json::object();
  const int seconds = static_cast<int>(std::lround(horizon_ * dt_));
  bool any_cov = false;
  for (int s = 1; s <= seconds; ++s) {
    const int k = static_cast<int>(std::lround(s / dt_)) - 1;
    const std::string key = std::to_string(s);
    rmse[key] = g.n[k] ? nlohmann::json(std::sqrt(g.sq[k] / g.n[k])) : nlohmann::json(nullptr);
    points[key] = g.n[k];
    if (g.nll_n[k]) {
      any_cov = true;
      nll[key] = g.nll[k] / g.nll_n[k];
      c1[key] = static_cast<double>(g.in1[k]) / g.nll_n[k];
      c2[key] = static_cast<double>(g.in2[k]) / g.nll_n[k];
    }
  }
  j["rmse_m"] = rmse;
  j["points"] = points;
  j["predictions"] = g.trajectories;
  j["complete_predictions"] = g.complete;
  j["ade_m"] = g.trajectories ? nlohmann::json(g.ade_sum / g.trajectories) : nlohmann::json(nullptr);
  j["fde_m"] = g.complete ? nlohmann::json(g.fde_sum / g.complete) : nlohmann::json(nullptr);
  j["miss_rate"] = g.complete ? nlohmann::json(static_cast<double>(g.misses) / g.complete) : nlohmann::json(nullptr);
  if (any_cov) {
    j["nll"] = nll;
    j["coverage_1sigma"] = c1;
    j["coverage_2sigma"] = c2;
  }
  return j;
}

nlohmann::json MetricsAccumulator::toJson() const {
  return {{"windows", windows_}, {"dropped", dropped_}, {"host", groupJson(host_)}, {"all", groupJson(all_)}};
}

std::string metricsMarkdown(const nlohmann::ordered_json& per_model, const std::string& group) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(2);
  o << "| model | windows | RMSE 1 s | 2 s | 3 s | 4 s | 5 s | ADE | FDE | miss | NLL 5 s | in 1σ / 2σ at 5 s |\n";
  o << "|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  auto num = [&o](const nlohmann::ordered_json& v) {
    if (v.is_number()) o << v.get<double>();
    else o << "–";
  };
  for (const auto& [name, m] : per_model.items()) {
    const auto& g = m.at(group);
    o << "| " << name << " | " << m.at("windows").get<std::int64_t>() << " |";
    for (int s = 1; s <= 5; ++s) {
      o << " ";
      num(g.at("rmse_m").value(std::to_string(s), nlohmann::ordered_json(nullptr)));
      o << " |";
    }
    o << " ";
    num(g.at("ade_m"));
    o << " | ";
    num(g.at("fde_m"));
    o << " | ";
    if (g.at("miss_rate").is_number()) o << std::setprecision(1) << 100.0 * g.at("miss_rate").get<double>() << " %" << std::setprecision(2);
    else o << "–";
    o << " | ";
    if (g.contains("nll")) num(g.at("nll").value("5", nlohmann::ordered_json(nullptr)));
    else o << "–";
    o << " | ";
    if (g.contains("coverage_1sigma") && g.at("coverage_1sigma").contains("5")) {
      o << std::setprecision(0) << 100.0 * g.at("coverage_1sigma").at("5").get<double>() << " % / "
        << 100.0 * g.at("coverage_2sigma").at("5").get<double>() << " %" << std::setprecision(2);
    } else {
      o << "–";
    }
    o << " |\n";
  }
  return o.str();
}

}  // namespace iaknn::eval
