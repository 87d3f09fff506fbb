# Test scenario: one lane of identical cars at exactly 25 m/s (Krauss with
# sigma 0 on a free road, speed factor 1, inserted at the free speed), sparse
# enough that nobody follows anybody. Constant velocity is exact here.
name: lane1-constant
description: One lane, constant-speed traffic (tests)
network: lane1
seed: 7
duration_s: 60
warmup_s: 50
step_length_s: 0.1
demand:
  mainline_vph: 900
  onramp_vph: 0
  offramp_share: 0
vehicle_mix:
  car: {share: 1.0, length_m: {mean: 4.5, std: 0, min: 4.5, max: 4.5}, width_m: {mean: 1.8, std: 0, min: 1.8, max: 1.8}}
drivers:
  types_per_class: 1
  car_follow_model: Krauss
  krauss_sigma: 0
  speed_factor: {mean: 1.0, std: 0, min: 1.0, max: 1.0}
  accel_mps2: {mean: 2.0, std: 0, min: 2.0, max: 2.0}
  decel_mps2: {mean: 4.5, std: 0, min: 4.5, max: 4.5}
  headway_s: {mean: 1.0, std: 0, min: 1.0, max: 1.0}
  min_gap_m: {mean: 2.5, std: 0, min: 2.5, max: 2.5}
sensor: {profile: none, noise_scale: 1.0}
hosts: {history_s: 2.0, horizon_s: 5.0}
prediction: {cadence_s: 1.0}
