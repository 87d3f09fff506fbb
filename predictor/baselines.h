#pragma once
#include <memory>
#include <string>

#include "predictor/predictor.h"

namespace iaknn::predictor {

// Constant velocity from the last observed state of each agent.
class ConstantVelocity : public Predictor {
 public:
  std::string name() const override { return "cv"; }
  Predictions predict(const std::vector<const SceneWindow*>& batch) override;
  std::unique_ptr<Predictor> clone() const override {
    return std::make_unique<ConstantVelocity>(*this);
  }
};

// Constant velocity from a least-squares line through the last k observed
// positions (per axis), which averages out white position noise.
class LeastSquaresCv : public Predictor {
 public:
  explicit LeastSquaresCv(int k = 10) : k_(k) {}
  std::string name() const override { return "cv-ls"; }
  Predictions predict(const std::vector<const SceneWindow*>& batch) override;
  std::unique_ptr<Predictor> clone() const override {
    return std::make_unique<LeastSquaresCv>(*this);
  }

 private:
  int k_;
};

// Classic constant-velocity Kalman filter per agent and axis on the observed
// positions: white-acceleration process noise of spectral density q
// [m²/s³], position measurement variance r [m²]. fit() chooses (q, r) on
// training windows by maximising the likelihood of the 1-5 s futures.
struct CvKfParams {
  double q_m2ps3 = 1.0;
  double r_m2 = 0.5;
  // Variance of the velocity reading, also fused every frame; 0 = positions
  // only (checkpoints from before it existed).
  double rv_m2ps2 = 0.0;
};

class CvKalman : public Predictor {
 public:
  explicit CvKalman(CvKfParams p = {}) : p_(p) {}
  std::string name() const override { return "cv-kf"; }
  Predictions predict(const std::vector<const SceneWindow*>& batch) override;
  std::unique_ptr<Predictor> clone() const override { return std::make_unique<CvKalman>(*this); }
  const CvKfParams& params() const { return p_; }
  static CvKfParams fit(const std::vector<const SceneWindow*>& train);

 private:
  CvKfParams p_;
};

// Reads / writes the fitted CV-KF parameters (a small JSON checkpoint).
// The file carries "sha256" over its other fields, verified here.
CvKfParams loadCvKf(const std::string& path, bool allow_missing_checksum = false);
// As verifyCheckpoint, for a CV-KF parameter file.
std::string verifyCvKf(const std::string& path, bool upgrade, bool* upgraded);
void saveCvKf(const std::string& path, const CvKfParams& p, const std::string& data_card);

}  // namespace iaknn::predictor
