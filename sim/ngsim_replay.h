#pragma once
#include <vector>

#include "core/ngsim.h"
#include "core/scene_window.h"
#include "core/vehicle_state.h"
#include "sim/sensor.h"

namespace iaknn::sim {

// Real NGSIM rows as a sequence of snapshots, one per Frame_ID (10 Hz), in
// the network frame the simulator uses: x = Local_Y (along the road), y =
// -Local_X (left positive), metres. Headings come from successive positions
// (NGSIM has none). Every vehicle is in the study area.
std::vector<WorldSnapshot> snapshotsFromNgsim(const std::vector<ngsim::Row>& rows);

// Windows from real NGSIM data through the same WindowBuilder as generate
// and run. NGSIM is already noisy, so the recorded positions are both the
// truth (targets) and the observed positions. The observed speed, heading
// and acceleration are derived from those positions as the ngsim-like
// sensor derives them online (backward differences over 4 and 2 frames,
// ngsimObservationParams), not NGSIM's v_Vel/v_Acc: those are centred
// differences that look 0.2 s into the future, which no online predictor
// has, and which the models never saw in training. With full_horizon, only windows whose host has every frame of its
// history and horizon (h + L consecutive frames) are kept, as for scoring;
// otherwise the file's last windows keep the future they have (masked).
// Absent neighbours are masked either way.
// The kinematic stage of ngsim-like alone: no added noise.
SensorParams ngsimObservationParams();

// With hosts, only those Vehicle_IDs (sorted) are hosts, and a neighbour
// outside them keeps its history but has its future masked, so that no
// other vehicle's future is trained on or scored.
std::vector<SceneWindow> windowsFromNgsim(const std::vector<ngsim::Row>& rows, const WindowSpec& spec,
                                          int cadence_frames, const std::string& name,
                                          bool full_horizon = false,
                                          const std::vector<std::int64_t>* hosts = nullptr);

}  // namespace iaknn::sim
