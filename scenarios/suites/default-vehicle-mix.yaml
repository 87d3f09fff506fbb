# Training data for noise-adaptive models in one pass of the default suite's
# simulations: the same six presets, seeds 11-15, 90 s at a 2 s cadence and
# splits by simulation run, seen through the ngsim-like sensor with every
# vehicle's error multiplied by its own factor, uniform in [0, 4] (the
# range of the stress suite's noise scales). A window's six agents carry
# different noise levels, which the filter's per-agent R has to tell apart.
# Same cost as default.yaml; default-noise-mix.yaml is the per-scale
# alternative at five times the data.
#   iaknn generate --suite scenarios/suites/default-vehicle-mix.yaml --out runs/data-vmix --jobs 2
name: default-vehicle-mix
description: Six presets x 5 seeds at ngsim-like x1, per-vehicle noise factor uniform in [0, 4]
scenarios: [us101-mild, us101-moderate, us101-congested, i80-mild, i80-moderate, i80-congested]
seeds: [11, 12, 13, 14, 15]
sensor_profiles: [ngsim-like]
noise_scales: [1.0]
sensor_overrides: {vehicle_scale_max: 4}
duration_s: 90
cadence_s: 2.0
splits: {train: 0.6, val: 0.2, test: 0.2}
