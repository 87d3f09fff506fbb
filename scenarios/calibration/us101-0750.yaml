# What `iaknn calibrate` searches for us101-0750 against the shared US-101
# subset (README, "Calibration"). The traffic state (the bottleneck speed,
# the on-ramp demand, 600 s warm-up) is set by hand around the search: with the bottleneck
# among its parameters the search spent its evaluations on the drivers'
# fine detail while half the study area ran free. The headway spread is
# searched: SUMO's short headways were too long at every speed with the
# narrow spread (std 0.2 s) the presets had first. The lane-change bounds
# (lc_assertive up to 10, lc_speed_gain up to 40, the duration's mean and
# spread) hold the values the preset's lane-change side was then set to by
# hand (README).
parameters:
  drivers.headway_s: {min: 0.6, max: 1.6}
  drivers.headway_s.std: {min: 0.1, max: 0.7}
  drivers.min_gap_m: {min: 1.5, max: 4.0}
  drivers.accel_mps2: {min: 0.8, max: 2.5}
  drivers.decel_mps2: {min: 1.5, max: 4.5}
  drivers.speed_factor.std: {min: 0.02, max: 0.25}
  drivers.lc_assertive: {min: 0.5, max: 10.0}
  drivers.lc_speed_gain: {min: 0.5, max: 40.0}
  drivers.lane_change_duration_s: {min: 1.5, max: 3.5}
  drivers.lane_change_duration_s.std: {min: 0.2, max: 2.0}
car_follow_models: [IDM]
