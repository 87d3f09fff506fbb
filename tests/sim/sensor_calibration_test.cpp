// The ngsim-like sensor against real NGSIM: the observed NGSIM CSV of a short
// SUMO run must match each statistic of the noise signature within 25 % of
// the real file's, both computed by eval::noiseSignature. The real values
// come from a one-minute slice of the shared US-101 subset (tests/fixtures;
// within 6 % of the whole file's on every statistic).
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "core/ngsim.h"
#include "eval/realism.h"
#include "sim/scenario.h"
#include "sim/window_export.h"
#include "tests/common/temp_dir.h"

namespace iaknn::sim {
namespace {

const std::filesystem::path kRealSlice =
    std::filesystem::path(IAKNN_TEST_DATA_DIR) / "ngsim" / "us101-0750am-frames1200-1799.csv";

struct Stat {
  const char* name;
  double eval::NoiseSignature::*field;
};
constexpr Stat kStats[] = {
    {"share of |v_Acc| at the clip", &eval::NoiseSignature::accel_clip_share},
    {"std of v_Acc", &eval::NoiseSignature::accel_std_mps2},
    {"std of the 2nd difference of Local_Y", &eval::NoiseSignature::d2_local_y_std_m},
    {"std of the 2nd difference of Local_X", &eval::NoiseSignature::d2_local_x_std_m},
    {"std of dLocal_Y/0.1 s - v_Vel", &eval::NoiseSignature::speed_residual_std_mps},
};

struct Signatures {
  eval::NoiseSignature real, observed, truth;
};

Signatures measure(const std::string& profile, double duration_s) {
  test::TempDir dir;
  Scenario s = loadScenario(resolveScenarioPath("us101-moderate"));
  s.seed = 1;
  s.duration_s = duration_s;
  ExportOptions o;
  o.sensor_profile = profile;
  o.spec.dt_s = s.step_length_s;
  o.ngsim_truth_csv = dir / "truth.csv";
  o.ngsim_observed_csv = dir / "observed.csv";
  SimulationOptions so;
  so.work_dir = dir / "work";
  collectWindows(s, so, o);
  return {eval::noiseSignature(ngsim::read(kRealSlice)), eval::noiseSignature(ngsim::read(o.ngsim_observed_csv)),
          eval::noiseSignature(ngsim::read(o.ngsim_truth_csv))};
}

TEST(SensorCalibration, NgsimLikeMatchesRealNgsimWithinTwentyFivePercentAndRoughVideoDoesNot) {
  const Signatures ngsim = measure("ngsim-like", 120);
  ASSERT_GT(ngsim.real.triples, 8000);
  ASSERT_GT(ngsim.observed.triples, 20000);
  for (const Stat& st : kStats) {
    SCOPED_TRACE(st.name);
    const double real = ngsim.real.*st.field, obs = ngsim.observed.*st.field, truth = ngsim.truth.*st.field;
    EXPECT_GT(real, 0.0);
    EXPECT_NEAR(obs / real, 1.0, 0.25) << "real " << real << ", ngsim-like observed " << obs;
    // SUMO's truth is far smoother than NGSIM: the match is the sensor's doing.
    EXPECT_LT(truth / real, 0.5) << "truth " << truth;
  }
  // The pre-calibration profile is many times rougher than NGSIM from frame
  // to frame (kept as a stress case).
  const Signatures rough = measure("rough-video", 30);
  EXPECT_GT(rough.observed.d2_local_y_std_m / rough.real.d2_local_y_std_m, 10.0);
  EXPECT_GT(rough.observed.speed_residual_std_mps / rough.real.speed_residual_std_mps, 10.0);
}

}  // namespace
}  // namespace iaknn::sim
