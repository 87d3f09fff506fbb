# Stress test: how each model degrades as the sensor gets worse. The six
# presets through the ngsim-like sensor with every sigma scaled by 0 (perfect
# observation), 0.5, 1 (NGSIM-like), 2 and 4; one seed not used for training.
# iaknn suite --suite scenarios/suites/stress.yaml --out runs/stress --jobs 2
name: stress
description: Six presets at ngsim-like x {0, 0.5, 1, 2, 4}, IaKNN vs CS-LSTM vs CV, online
scenarios: [us101-mild, us101-moderate, us101-congested, i80-mild, i80-moderate, i80-congested]
seeds: [31]
sensor_profiles: [ngsim-like]
noise_scales: [0, 0.5, 1, 2, 4]
models: [iaknn, iaknn-nofl, cs-lstm, cv]
duration_s: 60
cadence_s: 1.0
