#include "predictor/baselines.h"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/atomic_file.h"
#include "core/build_config.h"
#include "core/checksum.h"
#include "core/error.h"

namespace iaknn::predictor {
namespace {

Predictions allocate(const std::vector<const SceneWindow*>& batch, bool cov) {
  Predictions p;
  p.batch = static_cast<int>(batch.size());
  p.horizon = batch.empty() ? 0 : batch[0]->horizon;
  p.agents = batch.empty() ? 0 : batch[0]->agents;
  p.mean.assign(static_cast<std::size_t>(p.batch) * p.horizon * p.agents * 2, 0.0f);
  if (cov) p.cov.assign(static_cast<std::size_t>(p.batch) * p.horizon * p.agents * 3, 0.0f);
  return p;
}

float& meanRef(Predictions& p, int b, int k, int n, int axis) {
  return p.mean[((static_cast<std::size_t>(b) * p.horizon + k) * p.agents + n) * 2 + axis];
}

// Latest history frame at which agent n was observed, or -1.
int lastObserved(const SceneWindow& w, int n) {
  for (int h = w.history - 1; h >= 0; --h) {
    if (w.input_mask[h * w.agents + n]) return h;
  }
  return -1;
}

const double kDt = 0.1;

}  // namespace

Predictions ConstantVelocity::predict(const std::vector<const SceneWindow*>& batch) {
  Predictions p = allocate(batch, false);
  for (int b = 0; b < p.batch; ++b) {
    const SceneWindow& w = *batch[b];
    const double dt = kDt;
    for (int n = 0; n < w.agents; ++n) {
      const int h = lastObserved(w, n);
      if (h < 0) continue;
      const double px = w.input(h, n, kPx), py = w.input(h, n, kPy);
      const double vx = w.input(h, n, kVx), vy = w.input(h, n, kVy);
      for (int k = 0; k < w.horizon; ++k) {
        const double t = (w.history - 1 - h + k + 1) * dt;
        meanRef(p, b, k, n, 0) = static_cast<float>(px + vx * t);
        meanRef(p, b, k, n, 1) = static_cast<float>(py + vy * t);
      }
    }
  }
  return p;
}

Predictions LeastSquaresCv::predict(const std::vector<const SceneWindow*>& batch) {
  Predictions p = allocate(batch, false);
  for (int b = 0; b < p.batch; ++b) {
    const SceneWindow& w = *batch[b];
    for (int n = 0; n < w.agents; ++n) {
      // Fit x(t), y(t) = a + b t over the last k observed frames; t = 0 at
      // the last history frame.
      double s1 = 0, st = 0, stt = 0, sx = 0, sy = 0, stx = 0, sty = 0;
      int used = 0, last = -1;
      for (int h = w.history - 1; h >= 0 && h >= w.history - k_; --h) {
        if (!w.input_mask[h * w.agents + n]) continue;
        if (last < 0) last = h;
        const double t = (h - (w.history - 1)) * kDt;
        const double x = w.input(h, n, kPx), y = w.input(h, n, kPy);
        s1 += 1;
        st += t;
        stt += t * t;
        sx += x;
        sy += y;
        stx += t * x;
        sty += t * y;
        ++used;
      }
      if (used == 0) continue;
      double ax, bx, ay, by;
      const double det = s1 * stt - st * st;
      if (used >= 2 && std::abs(det) > 1e-12) {
        bx = (s1 * stx - st * sx) / det;
        ax = (sx - bx * st) / s1;
        by = (s1 * sty - st * sy) / det;
        ay = (sy - by * st) / s1;
      } else {  // one point: constant velocity from its reading
        bx = w.input(last, n, kVx);
        by = w.input(last, n, kVy);
        const double t = (last - (w.history - 1)) * kDt;
        ax = w.input(last, n, kPx) - bx * t;
        ay = w.input(last, n, kPy) - by * t;
      }
      for (int k = 0; k < w.horizon; ++k) {
        const double t = (k + 1) * kDt;
        meanRef(p, b, k, n, 0) = static_cast<float>(ax + bx * t);
        meanRef(p, b, k, n, 1) = static_cast<float>(ay + by * t);
      }
    }
  }
  return p;
}

namespace {

// One axis of a constant-velocity Kalman filter, state (p, v).
struct Kf1 {
  double p = 0, v = 0, Ppp = 0, Ppv = 0, Pvv = 0;
  void predict(double dt, double q) {
    // F = [1 dt; 0 1], Q = q [dt³/3 dt²/2; dt²/2 dt] (white acceleration).
    p += v * dt;
    const double pp = Ppp + 2 * dt * Ppv + dt * dt * Pvv + q * dt * dt * dt / 3.0;
    const double pv = Ppv + dt * Pvv + q * dt * dt / 2.0;
    const double vv = Pvv + q * dt;
    Ppp = pp;
    Ppv = pv;
    Pvv = vv;
  }
  void update(double z, double r) {
    const double s = Ppp + r;
    const double kp = Ppp / s, kv = Ppv / s;
    const double y = z - p;
    p += kp * y;
    v += kv * y;
    // Joseph form for H = [1 0]: P = (I-KH)P(I-KH)' + K r K'.
    const double pp = (1 - kp) * (1 - kp) * Ppp + kp * kp * r;
    const double pv = (1 - kp) * (Ppv - kv * Ppp) + kp * kv * r;
    const double vv = Pvv - 2 * kv * Ppv + kv * kv * Ppp + kv * kv * r;
    Ppp = pp;
    Ppv = pv;
    Pvv = vv;
  }
  // A velocity reading, H = [0 1], Joseph form.
  void updateVelocity(double z, double rv) {
    const double s = Pvv + rv;
    const double kp = Ppv / s, kv = Pvv / s;
    const double y = z - v;
    p += kp * y;
    v += kv * y;
    const double pp = Ppp - 2 * kp * Ppv + kp * kp * Pvv + kp * kp * rv;
    const double pv = (1 - kv) * (Ppv - kp * Pvv) + kp * kv * rv;
    const double vv = (1 - kv) * (1 - kv) * Pvv + kv * kv * rv;
    Ppp = pp;
    Ppv = pv;
    Pvv = vv;
  }
};

void runCvKf(const SceneWindow& w, int n, const CvKfParams& prm, std::vector<double>* mx,
             std::vector<double>* my, std::vector<double>* vx, std::vector<double>* vy) {
  Kf1 ax, ay;
  bool init = false;
  int gap = 0;
  for (int h = 0; h < w.history; ++h) {
    const bool obs = w.input_mask[h * w.agents + n] != 0;
    if (!init) {
      if (!obs) continue;
      ax = {w.input(h, n, kPx), w.input(h, n, kVx), prm.r_m2, 0, 4.0};
      ay = {w.input(h, n, kPy), w.input(h, n, kVy), prm.r_m2, 0, 4.0};
      init = true;
      continue;
    }
    ++gap;
    ax.predict(kDt, prm.q_m2ps3);
    ay.predict(kDt, prm.q_m2ps3);
    if (obs) {
      ax.update(w.input(h, n, kPx), prm.r_m2);
      ay.update(w.input(h, n, kPy), prm.r_m2);
      if (prm.rv_m2ps2 > 0) {  // independent readings: sequential updates are exact
        ax.updateVelocity(w.input(h, n, kVx), prm.rv_m2ps2);
        ay.updateVelocity(w.input(h, n, kVy), prm.rv_m2ps2);
      }
    }
  }
  mx->assign(w.horizon, 0);
  my->assign(w.horizon, 0);
  vx->assign(w.horizon, 0);
  vy->assign(w.horizon, 0);
  if (!init) return;
  for (int k = 0; k < w.horizon; ++k) {
    ax.predict(kDt, prm.q_m2ps3);
    ay.predict(kDt, prm.q_m2ps3);
    (*mx)[k] = ax.p;
    (*my)[k] = ay.p;
    (*vx)[k] = ax.Ppp;
    (*vy)[k] = ay.Ppp;
  }
}

}  // namespace

Predictions CvKalman::predict(const std::vector<const SceneWindow*>& batch) {
  Predictions p = allocate(batch, true);
  std::vector<double> mx, my, vx, vy;
  for (int b = 0; b < p.batch; ++b) {
    const SceneWindow& w = *batch[b];
    for (int n = 0; n < w.agents; ++n) {
      runCvKf(w, n, p_, &mx, &my, &vx, &vy);
      for (int k = 0; k < w.horizon; ++k) {
        meanRef(p, b, k, n, 0) = static_cast<float>(mx[k]);
        meanRef(p, b, k, n, 1) = static_cast<float>(my[k]);
        float* c = &p.cov[((static_cast<std::size_t>(b) * p.horizon + k) * p.agents + n) * 3];
        c[0] = static_cast<float>(std::max(vx[k], 1e-6));
        c[1] = 0.0f;
        c[2] = static_cast<float>(std::max(vy[k], 1e-6));
      }
    }
  }
  return p;
}

CvKfParams CvKalman::fit(const std::vector<const SceneWindow*>& train) {
  // Grid search on log scales (rv = 0: positions only); score = mean squared displacement of the
  // host's predicted mean at 1..5 s, the error every model is compared on.
  // (Maximising the Gaussian likelihood instead picked r = 1 m² on the
  // calibrated ngsim-like sensor, whose positions are good to centimetres:
  // a filter that smoothed them into a mean worse than plain CV.)
  CvKfParams best;
  double best_mse = 1e300;
  std::vector<double> mx, my, vx, vy;
  for (double q : {0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0}) {
    for (double r : {0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0, 3.0}) {
      for (double rv : {0.0, 0.01, 0.1, 1.0, 10.0}) {
        const CvKfParams prm{q, r, rv};
        double sse = 0;
        std::int64_t count = 0;
        for (const SceneWindow* w : train) {
          runCvKf(*w, 0, prm, &mx, &my, &vx, &vy);
          for (int k = 9; k < w->horizon; k += 10) {
            if (!w->target_mask[k * w->agents]) continue;
            const double dx = w->target(k, 0, 0) - mx[k], dy = w->target(k, 0, 1) - my[k];
            sse += dx * dx + dy * dy;
            ++count;
          }
        }
        if (count > 0 && sse / count < best_mse) {
          best_mse = sse / count;
          best = prm;
        }
      }
    }
  }
  return best;
}

namespace {

// SHA-256 of the compact dump of every other field (nlohmann keeps keys
// sorted, so the dump is canonical and survives re-indenting).
std::string cvKfChecksum(nlohmann::json j) {
  j.erase("sha256");
  const std::string text = j.dump();
  return "sha256:" + sha256Hex(text.data(), text.size());
}

}  // namespace

CvKfParams loadCvKf(const std::string& path, bool allow_missing_checksum) {
  std::ifstream in(path);
  if (!in) throw InputError("cannot open CV-KF checkpoint '" + path + "'");
  nlohmann::json j;
  CvKfParams p;
  try {
    in >> j;
    if (j.at("model").get<std::string>() != "cv-kf") throw InputError("");
    p = {j.at("q_m2ps3").get<double>(), j.at("r_m2").get<double>(), j.value("rv_m2ps2", 0.0)};
  } catch (const std::exception&) {
    throw InputError("'" + path +
                     "' is not a CV-KF checkpoint (needs JSON with model: cv-kf, q_m2ps3, r_m2)");
  }
  if (!j.contains("sha256") || !j["sha256"].is_string()) {
    if (allow_missing_checksum) return p;
    throw InputError("CV-KF checkpoint '" + path + "' carries no 'sha256' (written by an earlier build); " +
                     "if you trust it, add one with 'iaknn verify --upgrade " + path + "'");
  }
  if (cvKfChecksum(j) != j["sha256"].get<std::string>()) {
    throw InputError("CV-KF checkpoint '" + path + "': checksum mismatch: its fields hash to " +
                     cvKfChecksum(j).substr(0, 23) + "..., the file records " +
                     j["sha256"].get<std::string>().substr(0, 23) + "... (edited or corrupt; refused)");
  }
  return p;
}

std::string verifyCvKf(const std::string& path, bool upgrade, bool* upgraded) {
  loadCvKf(path, upgrade);
  std::ifstream in(path);
  nlohmann::json j;
  in >> j;
  if (upgraded) *upgraded = !j.contains("sha256");
  if (j.contains("sha256")) return j["sha256"].get<std::string>();
  j["sha256"] = cvKfChecksum(j);
  writeFileAtomically(path, j.dump(2) + "\n");
  return j["sha256"].get<std::string>();
}

void saveCvKf(const std::string& path, const CvKfParams& p, const std::string& data_card) {
  nlohmann::json j = {
      {"model", "cv-kf"},       {"q_m2ps3", p.q_m2ps3},         {"r_m2", p.r_m2},
      {"rv_m2ps2", p.rv_m2ps2}, {"software_version", kVersion}, {"data_card", data_card}};
  j["sha256"] = cvKfChecksum(j);
  writeFileAtomically(path, j.dump(2) + "\n");
}

}  // namespace iaknn::predictor
