# Training data for noise-adaptive models: the default suite (six presets,
# seeds 11-15, 90 s at a 2 s cadence, splits by simulation run) seen through
# the ngsim-like sensor at five noise scales, so that every run's traffic
# appears at every scale in the same split. Five times default.yaml's data.
#   iaknn generate --suite scenarios/suites/default-noise-mix.yaml --out runs/data-mix --jobs 2
name: default-noise-mix
description: Six presets x 5 seeds at ngsim-like x {0, 0.5, 1, 2, 4} (noise-mix training data)
scenarios: [us101-mild, us101-moderate, us101-congested, i80-mild, i80-moderate, i80-congested]
seeds: [11, 12, 13, 14, 15]
sensor_profiles: [ngsim-like]
noise_scales: [0, 0.5, 1, 2, 4]
duration_s: 90
cadence_s: 2.0
splits: {train: 0.6, val: 0.2, test: 0.2}
