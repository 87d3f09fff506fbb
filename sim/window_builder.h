#pragma once
#include <cstdint>
#include <deque>
#include <optional>
#include <unordered_map>
#include <vector>

#include "core/scene_window.h"
#include "core/vehicle_state.h"

namespace iaknn::sim {

// The ONE feature path: dataset export (generate) and online inference (run)
// both push every step's truth and observation here and cut windows with the
// same code, so training and serving cannot drift.
class WindowBuilder {
 public:
  explicit WindowBuilder(WindowSpec spec);

  // Appends one frame; keeps the last history + horizon + 1 frames.
  void push(const WorldSnapshot& truth, const WorldSnapshot& observed);

  std::size_t frames() const { return frames_.size(); }
  // Step of the newest frame, or -1.
  std::int64_t latestStep() const { return frames_.empty() ? -1 : frames_.back().truth.step; }

  // Hosts eligible with their last observed frame at `step`: observed in
  // every one of the history frames, inside the study area throughout.
  std::vector<std::int64_t> eligibleHosts(std::int64_t step) const;

  // Builds the window for `host` ending at `step` (the host must be
  // eligible). Targets are filled from the frames after `step` that are
  // already buffered (all of them for export, none yet online).
  std::optional<SceneWindow> build(std::int64_t host, std::int64_t step) const;

  // Ground-truth centre of a vehicle in a window's scene frame at a buffered
  // step; nullopt when the vehicle is not in that frame.
  std::optional<std::pair<double, double>> truthInScene(const SceneWindow& w, std::int64_t id,
                                                        std::int64_t step) const;

  const WindowSpec& spec() const { return spec_; }

  // How the N-1 neighbours are chosen among the candidates (lateral window,
  // range): kNearest, the paper's and every dataset's, takes the closest
  // along the road; kPlanning, the closed loop's egos, first takes the
  // leader in the host's own lane and the leader and follower in each
  // adjacent lane, then the closest of the rest. In dense traffic the five
  // closest can all be in a queue beside the host, leaving out the vehicle
  // it is about to run into.
  enum class Neighbours { kNearest, kPlanning };
  void setNeighbours(Neighbours rule) { rule_ = rule; }

 private:
  struct Frame {
    WorldSnapshot truth;
    WorldSnapshot observed;
    std::unordered_map<std::int64_t, int> truth_index;
    std::unordered_map<std::int64_t, int> observed_index;
  };
  const Frame* frameAt(std::int64_t step) const;
  std::vector<std::int64_t> selectNeighbours(const Frame& f, const VehicleState& host) const;
  // The future of every agent of w after `step`: truth, mask and what the
  // sensor reported.
  void fillTargets(SceneWindow& w, std::int64_t step) const;

  WindowSpec spec_;
  Neighbours rule_ = Neighbours::kNearest;
  std::deque<Frame> frames_;
};

// Vehicle centre from its front-bumper position, heading and length.
std::pair<double, double> centreOf(const VehicleState& v);
// The centre rounded to float32, as predictions.h5 records it: what the
// online scorer scores against, so that the recorded frames give back the
// scored truth to the bit. (Out of line: inlined, GCC may fold the
// double -> float -> double round trip away.)
std::pair<float, float> recordedCentreOf(const VehicleState& v);

// Network frame (x along the road, y left) <-> a window's scene frame (x
// right, y forward) with origin (ox, oy). The scene coordinates are float,
// as stored in windows, so every user rounds the same way.
void toScene(double x_m, double y_m, double ox_m, double oy_m, float* sx_m, float* sy_m);
inline std::pair<double, double> toNetwork(double sx_m, double sy_m, double ox_m, double oy_m) {
  return {ox_m + sy_m, oy_m - sx_m};
}

}  // namespace iaknn::sim
