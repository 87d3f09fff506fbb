name: us101-moderate
description: US-101 southbound, dense but moving traffic (like NGSIM 8:05-8:20 am)
network: us101
seed: 102
duration_s: 600
warmup_s: 240
step_length_s: 0.1
demand:
  mainline_vph: 7000
  onramp_vph: 700
  offramp_share: 0.08
bottleneck_speed_mps: 15
vehicle_mix:
  car:        {share: 0.95, length_m: {mean: 4.6, std: 0.5, min: 3.6, max: 6.2}, width_m: {mean: 1.85, std: 0.12, min: 1.5, max: 2.2}}
  truck:      {share: 0.04, length_m: {mean: 13.0, std: 3.0, min: 7.0, max: 22.0}, width_m: {mean: 2.5, std: 0.1, min: 2.3, max: 2.6}, max_speed_mps: 29}
  motorcycle: {share: 0.01, length_m: {mean: 2.2, std: 0.2, min: 1.8, max: 2.7}, width_m: {mean: 0.8, std: 0.1, min: 0.6, max: 1.0}}
drivers:
  types_per_class: 8
  speed_factor: {mean: 1.0, std: 0.1, min: 0.7, max: 1.3}
  accel_mps2: {mean: 1.3, std: 0.2, min: 0.8, max: 2.0}
  decel_mps2: {mean: 2.5, std: 0.3, min: 1.5, max: 3.5}
  headway_s: {mean: 1.3, std: 0.25, min: 0.8, max: 2.2}
  min_gap_m: {mean: 2.0, std: 0.3, min: 1.0, max: 3.0}
  lc_keep_right: 0.0
  lc_assertive: 1.5
  lc_cooperative: 1.0
  lc_speed_gain: 1.0
  lane_change_duration_s: 3.0
sensor: {profile: ngsim-like, noise_scale: 1.0}
hosts: {history_s: 2.0, horizon_s: 5.0}
prediction: {cadence_s: 1.0}
