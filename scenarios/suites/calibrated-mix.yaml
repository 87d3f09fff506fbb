# Training data on the calibrated traffic: the three US-101 period presets
# (7:50, 8:05, 8:20; drivers calibrated against the shared NGSIM subset),
# the default suite's three US-101 levels (mild, moderate, congested: trained
# without them, IaKNN was 9 % worse at 5 s on the eval suite, which uses
# them) and the three I-80 presets, seeds 11-15, 90 s after each preset's
# warm-up at a 3 s cadence (about as many windows as the
# six-preset default-vehicle-mix.yaml at 2 s), split by run. Seen through ngsim-like with the two mixes:
# every vehicle's error times its own factor in [0, 4] (as
# default-vehicle-mix.yaml), and every host's coverage drawn uniformly in
# [0.1, 1] (sensor stage 7), so that windows hold from one neighbour in ten
# to all of them, as real NGSIM subsets do (4.1 of 6 agents on the shared
# one).
#   iaknn generate --suite scenarios/suites/calibrated-mix.yaml --out runs/data-cmix --jobs 2
name: calibrated-mix
description: US-101 period presets + the default suite's six presets x 5 seeds at ngsim-like x1, per-vehicle noise factor in [0, 4], per-host coverage in [0.1, 1]
scenarios: [us101-0750, us101-0805, us101-0820, us101-mild, us101-moderate, us101-congested, i80-mild, i80-moderate, i80-congested]
seeds: [11, 12, 13, 14, 15]
sensor_profiles: [ngsim-like]
noise_scales: [1.0]
sensor_overrides: {vehicle_scale_max: 4, coverage: 1, coverage_min: 0.1}
duration_s: 90
cadence_s: 3.0
splits: {train: 0.6, val: 0.2, test: 0.2}
