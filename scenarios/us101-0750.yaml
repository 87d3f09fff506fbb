name: us101-0750
description: US-101 southbound like NGSIM 7:50-8:05 am (a queue over the first half of the study area, speeding up after it); drivers calibrated on the shared subset
network: us101-weave   # the bottleneck inside the study area (x 300-360 m): the real vehicles queue, then speed up
seed: 104
duration_s: 300
warmup_s: 600   # the queue behind the bottleneck fills the study area's first half
step_length_s: 0.1
# Demand: the subset's own headways give about 1,800 veh/h a lane
# (3,600 / mean Time_Headway 2.04 s; mean speed / mean Space_Headway gives
# 1,900) over the 5 lanes and the auxiliary lane; what SUMO inserts is less
# (insertion caps near 1,350 veh/h a lane), so the bottleneck sets the state.
# The on-ramp's 1,400 veh/h is set by hand, not counted: with 950 the queue
# in front of the bottleneck came and went (README, Calibration).
demand:
  mainline_vph: 9500
  onramp_vph: 1400
  offramp_share: 0.10
bottleneck_speed_mps: 13.0   # at x 300-360 m; 14 before, with IDM's exponent 4 (README, Calibration: seeds 1-16)
vehicle_mix:   # NGSIM-like sizes; v_Class 2 / 3 / 1
  car:        {share: 0.95, length_m: {mean: 4.7, std: 0.4, min: 3.8, max: 6.0}, width_m: {mean: 1.85, std: 0.1, min: 1.6, max: 2.1}}
  truck:      {share: 0.04, length_m: {mean: 13.5, std: 2.5, min: 9.0, max: 18.0}, width_m: {mean: 2.5, std: 0.05, min: 2.4, max: 2.6}, max_speed_mps: 25}
  motorcycle: {share: 0.01, length_m: {mean: 2.2, std: 0.15, min: 1.9, max: 2.5}, width_m: {mean: 0.8, std: 0.08, min: 0.6, max: 1.0}}
drivers:   # IDM + LC2013 calibrated on the shared subset (README, Calibration; 3 decimals)
  # the lane-change side (lc_assertive, lc_speed_gain, the duration spread) set by hand on seeds 1-8,
  # then acceleration and headway by hand with the bottleneck moved into the study area (seeds 1-4),
  # then lcSpeedGain (seeds 1-8) and IDM's exponent with the bottleneck (seeds 1-16)
  types_per_class: 8
  speed_factor: {mean: 1.0, std: 0.1, min: 0.7, max: 1.3}
  accel_mps2: {mean: 1.0, std: 0.2, min: 0.6, max: 1.5}   # 1.541 searched with the bottleneck downstream: the discharge sped up within 100 m
  decel_mps2: {mean: 2.894, std: 0.4, min: 2.194, max: 3.594}
  headway_s: {mean: 0.85, std: 0.555, min: 0.3, max: 1.75}   # 1.044 before: the discharge's headways above 15 m/s were 20-40 % too long
  min_gap_m: {mean: 3.053, std: 0.2, min: 2.553, max: 3.553}
  lc_keep_right: 0.0
  lc_assertive: 5.0   # 3 before: 0.54 lane changes per vehicle-km against the real 1.31 (seeds 1-8)
  lc_cooperative: 1.0
  lc_speed_gain: 20.0   # 10 before: 1.02 lane changes per vehicle-km against the real 1.31, waves at -4.0 m/s against -5.7 (seeds 1-8)
  lc_overtake_right: 1.0
  # 4 before: the vehicles leaving the queue followed 22-24 % too far at p10 above 15 m/s, 16-21 %
  # with 8; the 13 m/s bottleneck keeps the queue that 8 alone thins (seeds 1-16)
  idm_delta: 8
  # NGSIM lane changes take 1-6 s; one duration for all (3 s before) is a spike at 3.2 s (KS 0.59);
  # from 1.5 s, not shorter: quicker changes lift the sensor's d2 Local_X std 26 % above real
  lane_change_duration_s: {mean: 2.4, std: 1.0, min: 1.5, max: 6.0}
sensor: {profile: ngsim-like, noise_scale: 1.0}
hosts: {history_s: 2.0, horizon_s: 5.0}
prediction: {cadence_s: 1.0}
