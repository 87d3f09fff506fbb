# Held-out evaluation: seeds not used by default.yaml, every window in the
# test split, through each sensor profile (none, gps, ngsim-like) so that
# one run shows how models degrade with the sensor.
name: eval
description: Six presets x 2 unseen seeds x 3 sensor profiles, all test
scenarios: [us101-mild, us101-moderate, us101-congested, i80-mild, i80-moderate, i80-congested]
seeds: [21, 22]
sensor_profiles: [none, gps, ngsim-like]
noise_scales: [1.0]
duration_s: 90
cadence_s: 2.0
splits: {train: 0.0, val: 0.0, test: 1.0}
