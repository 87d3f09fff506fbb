# Stage-by-stage stress test: which kind of noise hurts which model. Every
# axis steps one stage of the ngsim-like sensor (sim/sensor.h) from nothing
# to well past NGSIM's level while the other stages stay at ngsim-like's own
# values. Levels are multiples of ngsim-like's value of the stage (1 = the
# calibrated NGSIM level; for kinematics, 0 = exact speeds, 1 = NGSIM's
# differences over 4 and 2 frames, 2 and 3 = over 2/1 and 1/1 frames;
# coverage steps down from every vehicle seen to one in ten, and its levels
# are the coverage itself).
# One plot per axis (rmse5_sweep_<axis>.png): host RMSE at 5 s against the
# level, one line per model.
#   iaknn suite --suite scenarios/suites/stress-stages.yaml --out runs/stress-stages --jobs 2
# `iaknn sensors ngsim-like` lists every parameter and its value.
name: stress-stages
description: ngsim-like sensor, one noise stage at a time from 0 to far past NGSIM's level; IaKNN vs NoFL vs CS-LSTM vs CV
scenarios: [us101-moderate, i80-congested]
seeds: [31]
sensor_profiles: [ngsim-like]
noise_scales: [1]
models: [iaknn, iaknn-nofl, cs-lstm, cv]
duration_s: 60
cadence_s: 1.0
sweep:
  white:  # white position noise per frame (ngsim-like: 2 mm / 1.5 mm)
    level: [0, 1, 25, 100, 250]
    white_long_sigma_m: [0, 0.002, 0.05, 0.2, 0.5]
    white_lat_sigma_m: [0, 0.0015, 0.0375, 0.15, 0.375]
  gauss_markov:  # slow, smooth position bias (ngsim-like: 0.4 m / 0.1 m, tau 4 s)
    level: [0, 1, 2.5, 5, 10]
    gm_long_sigma_m: [0, 0.4, 1, 2, 4]
    gm_lat_sigma_m: [0, 0.1, 0.25, 0.5, 1]
  jitter:  # tracking-jitter events per vehicle-second (ngsim-like: 0.34)
    level: [0, 1, 3, 6]
    jitter_rate_hz: [0, 0.34, 1.02, 2.04]
  time_varying:  # sigma modulated over time and between cameras (ngsim-like: 0.5, 0.5)
    level: [0, 1, 2, 4]
    hetero_time_amp: [0, 0.5, 1, 2]
    hetero_space_amp: [0, 0.5, 1, 2]
  kinematics:  # speeds and accelerations read exactly, or differenced over fewer frames
    level: [0, 1, 2, 3]
    derive_kinematics: [0, 1, 1, 1]
    derive_speed_frames: [4, 4, 2, 1]
    derive_accel_frames: [2, 2, 1, 1]
  dropouts:  # missed detections per vehicle-frame (ngsim-like: 0.1 %)
    level: [0, 1, 10, 50, 100]
    dropout_prob: [0, 0.001, 0.01, 0.05, 0.1]
  outliers:  # one-frame position outliers (ngsim-like: 0.01 % of frames, 0.3 m)
    level: [0, 1, 10, 100, 500]
    outlier_prob: [0, 0.0001, 0.001, 0.01, 0.05]
    outlier_sigma_m: [0.3, 0.3, 0.3, 0.3, 0.3]
  coverage:  # share of vehicles a host sees as neighbours (ngsim-like: 1; the real subset's windows: about 0.2)
    level: [1, 0.5, 0.2, 0.1]
    coverage: [1, 0.5, 0.2, 0.1]
