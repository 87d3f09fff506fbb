#include "eval/metrics.h"

#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

#include "core/error.h"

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

double MetricsAccumulator::rmseOverall(bool host) const {
  const Group& g = host ? host_ : all_;
  double sq = 0;
  std::int64_t n = 0;
  for (int k = 0; k < horizon_; ++k) {
    sq += g.sq[k];
    n += g.n[k];
  }
  return n ? std::sqrt(sq / n) : std::numeric_limits<double>::quiet_NaN();
}

nlohmann::json MetricsAccumulator::raw() const {
  auto group = [](const Group& g) {
    return nlohmann::json{{"sq", g.sq},         {"n", g.n},           {"nll", g.nll},
                          {"nll_n", g.nll_n},   {"in1", g.in1},       {"in2", g.in2},
                          {"ade_sum", g.ade_sum}, {"fde_sum", g.fde_sum}, {"trajectories", g.trajectories},
                          {"complete", g.complete}, {"misses", g.misses}};
  };
  return {{"horizon_frames", horizon_}, {"dt_s", dt_},         {"windows", windows_},
          {"dropped", dropped_},        {"host", group(host_)}, {"all", group(all_)}};
}

MetricsAccumulator MetricsAccumulator::fromRaw(const nlohmann::json& j) {
  try {
    MetricsAccumulator m(j.at("horizon_frames").get<int>(), j.at("dt_s").get<double>());
    m.windows_ = j.at("windows").get<std::int64_t>();
    m.dropped_ = j.at("dropped").get<std::int64_t>();
    for (auto [g, key] : {std::pair<Group*, const char*>{&m.host_, "host"}, {&m.all_, "all"}}) {
      const auto& r = j.at(key);
      g->sq = r.at("sq").get<std::vector<double>>();
      g->n = r.at("n").get<std::vector<std::int64_t>>();
      g->nll = r.at("nll").get<std::vector<double>>();
      g->nll_n = r.at("nll_n").get<std::vector<std::int64_t>>();
      g->in1 = r.at("in1").get<std::vector<std::int64_t>>();
      g->in2 = r.at("in2").get<std::vector<std::int64_t>>();
      g->ade_sum = r.at("ade_sum").get<double>();
      g->fde_sum = r.at("fde_sum").get<double>();
      g->trajectories = r.at("trajectories").get<std::int64_t>();
      g->complete = r.at("complete").get<std::int64_t>();
      g->misses = r.at("misses").get<std::int64_t>();
      for (std::size_t size : {g->sq.size(), g->n.size(), g->nll.size(), g->nll_n.size(), g->in1.size(),
                               g->in2.size()}) {
        if (size != static_cast<std::size_t>(m.horizon_)) throw InputError("array length differs from horizon_frames");
      }
    }
    return m;
  } catch (const nlohmann::json::exception& e) {
    throw InputError(std::string("malformed metrics accumulator: ") + e.what());
  }
}

void MetricsAccumulator::merge(const MetricsAccumulator& o) {
  if (o.horizon_ != horizon_ || std::abs(o.dt_ - dt_) > 1e-9) {
    throw InputError("cannot merge metrics of different horizons (" + std::to_string(horizon_) + " vs " +
                     std::to_string(o.horizon_) + " frames)");
  }
  windows_ += o.windows_;
  dropped_ += o.dropped_;
  for (auto [g, h] : {std::pair<Group*, const Group*>{&host_, &o.host_}, {&all_, &o.all_}}) {
    for (int k = 0; k < horizon_; ++k) {
      g->sq[k] += h->sq[k];
      g->n[k] += h->n[k];
      g->nll[k] += h->nll[k];
      g->nll_n[k] += h->nll_n[k];
      g->in1[k] += h->in1[k];
      g->in2[k] += h->in2[k];
    }
    g->ade_sum += h->ade_sum;
    g->fde_sum += h->fde_sum;
    g->trajectories += h->trajectories;
    g->complete += h->complete;
    g->misses += h->misses;
  }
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
