# What `iaknn calibrate` searches for us101-0750 against the shared US-101
# subset (README, "Calibration"). The traffic state (bottleneck 13.5 m/s,
# 600 s warm-up) was set first, by hand: the search moves one parameter
# subspace at a time, and with the bottleneck among its parameters it spent
# its evaluations on the drivers' fine detail while half the study area ran
# free (the first search, README).
parameters:
  drivers.headway_s: {min: 0.5, max: 2.0}
  drivers.min_gap_m: {min: 1.0, max: 4.0}
  drivers.accel_mps2: {min: 0.5, max: 2.5}
  drivers.decel_mps2: {min: 1.0, max: 4.5}
  drivers.speed_factor.std: {min: 0.02, max: 0.25}
  drivers.action_step_s: {min: 0.0, max: 1.0}
  drivers.lc_assertive: {min: 0.5, max: 5.0}
  drivers.lc_speed_gain: {min: 0.5, max: 8.0}
car_follow_models: [IDM]
