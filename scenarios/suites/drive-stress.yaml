# Closed-loop stress test (docs/closed-loop.md): 20 egos per episode drive
# through US-101 moderate and congested traffic on the predictions of each
# model, at sensor noise x0 to x4; `sumo` is the reference episode in which
# SUMO's own model drives the same egos. One episode per model and cell, all
# on the cell's seed, so every predictor meets the same traffic.
#   iaknn suite --suite scenarios/suites/drive-stress.yaml --out runs/drive-stress --jobs 2
# Headline plots: drive_collisions_noise.png and drive_ttc_noise.png.
name: drive-stress
description: Closed loop, predictive-acc on IaKNN / CS-LSTM / CV vs SUMO, us101 moderate + congested, noise x0-x4
scenarios: [us101-moderate, us101-congested]
seeds: [41, 42, 43, 44, 45]
sensor_profiles: [ngsim-like]
noise_scales: [0, 1, 2, 4]
models: [iaknn, cs-lstm, cv, sumo]
duration_s: 400
drive: {egos: 20, planner: predictive-acc, interval_s: 5, first_depart_s: 0}
