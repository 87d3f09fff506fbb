# What `iaknn calibrate` searches for us101-0750 against the shared US-101
# subset (README, "Calibration"): the drivers, and the bottleneck that sets
# how slow the period's traffic is.
parameters:
  drivers.headway_s: {min: 0.5, max: 2.0}
  drivers.min_gap_m: {min: 1.0, max: 4.0}
  drivers.accel_mps2: {min: 0.5, max: 2.5}
  drivers.decel_mps2: {min: 1.0, max: 4.5}
  drivers.speed_factor.std: {min: 0.02, max: 0.25}
  drivers.action_step_s: {min: 0.0, max: 1.0}
  drivers.krauss_sigma: {min: 0.0, max: 1.0}
  drivers.lc_assertive: {min: 0.3, max: 5.0}
  bottleneck_speed_mps: {min: 8.0, max: 16.0}
car_follow_models: [IDM, Krauss]
