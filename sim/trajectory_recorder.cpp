#include "sim/trajectory_recorder.h"

#include <algorithm>
#include <cmath>

#include "core/units.h"

namespace iaknn::sim {

TrajectoryRecorder::TrajectoryRecorder(const Network& net, const LaneGeometry& geometry,
                                       double study_start_m)
    : net_(net),
      frame_(geometry.frame ? geometry.frame : net.frame),
      left_edge_y_m_(geometry.left_edge_y_m),
      study_start_m_(study_start_m) {}

void TrajectoryRecorder::record(const WorldSnapshot& snap) {
  using units::metresToFeet;
  std::map<int, std::vector<const VehicleState*>> by_lane;
  for (const auto& v : snap.vehicles) {
    if (v.in_study_area) by_lane[v.ngsim_lane].push_back(&v);
  }
  const std::int64_t global_time =
      net_.global_time_epoch_ms + static_cast<std::int64_t>(std::llround(snap.time_s * 1000.0));
  const std::size_t first = rows_.size();
  for (auto& [lane, vs] : by_lane) {
    std::sort(vs.begin(), vs.end(),
              [](const VehicleState* a, const VehicleState* b) { return a->x_m < b->x_m; });
    for (std::size_t i = 0; i < vs.size(); ++i) {
      const VehicleState& v = *vs[i];
      ngsim::Row r;
      r.vehicle_id = v.id;
      r.frame_id = snap.step;
      r.global_time_ms = global_time;
      r.local_x_ft = metresToFeet(left_edge_y_m_ - v.y_m);
      r.local_y_ft = metresToFeet(v.x_m - study_start_m_);
      // Global_X/Y in SUMO's network frame: the road frame mapped back (the
      // identity on the straight shipped networks).
      const Point2 g = frame_->toNetwork(v.x_m, v.y_m);
      r.global_x_ft = metresToFeet(g.x_m);
      r.global_y_ft = metresToFeet(g.y_m);
      r.length_ft = metresToFeet(v.length_m);
      r.width_ft = metresToFeet(v.width_m);
      r.vclass = static_cast<int>(v.vclass);
      r.vel_ftps = metresToFeet(v.speed_mps);
      r.acc_ftps2 = metresToFeet(v.accel_mps2);
      r.lane_id = lane;
      if (i + 1 < vs.size()) {
        const VehicleState& lead = *vs[i + 1];
        r.preceding = lead.id;
        r.space_headway_ft = metresToFeet(lead.x_m - v.x_m);
        r.time_headway_s = v.speed_mps > 0.01 ? (lead.x_m - v.x_m) / v.speed_mps : 9999.99;
      } else {
        r.time_headway_s = 9999.99;
      }
      if (i > 0) r.following = vs[i - 1]->id;
      rows_.push_back(r);
    }
  }
  std::sort(rows_.begin() + static_cast<std::ptrdiff_t>(first), rows_.end(),
            [](const ngsim::Row& a, const ngsim::Row& b) { return a.vehicle_id < b.vehicle_id; });
}

std::vector<ngsim::Row> TrajectoryRecorder::rows() const {
  std::map<std::int64_t, std::int64_t> frames;
  for (const auto& r : rows_) ++frames[r.vehicle_id];
  std::vector<ngsim::Row> out = rows_;
  for (auto& r : out) r.total_frames = frames[r.vehicle_id];
  if (ngsim_kinematics_) ngsim::deriveKinematics(out, true, true);
  return out;
}

void TrajectoryRecorder::writeCsv(const std::filesystem::path& path) const {
  ngsim::writeCsv(path, rows());
}

}  // namespace iaknn::sim
