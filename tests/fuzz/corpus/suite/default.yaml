# Training data of the shipped models: all six presets, five seeds each
# (three train, one val, one test: splits never share a simulation run),
# seen through the ngsim-like sensor. One window per eligible host every
# 2 s of a 90 s recording after each preset's warm-up.
name: default
description: Six presets x 5 seeds at the ngsim-like profile (training data of models/)
scenarios: [us101-mild, us101-moderate, us101-congested, i80-mild, i80-moderate, i80-congested]
seeds: [11, 12, 13, 14, 15]
sensor_profiles: [ngsim-like]
noise_scales: [1.0]
duration_s: 90
cadence_s: 2.0
splits: {train: 0.6, val: 0.2, test: 0.2}
