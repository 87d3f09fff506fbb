# Seconds to run: for tests and a first look at the data format.
name: smoke
description: Three short US-101 runs (one per split) at the ngsim-like profile
scenarios: [us101-moderate]
seeds: [1, 2, 3]
sensor_profiles: [ngsim-like]
noise_scales: [1.0]
warmup_s: 120
duration_s: 30
cadence_s: 1.0
splits: {train: 0.34, val: 0.33, test: 0.33}
