# Test suite: 4 short cells on the one-lane test network.
name: lane1-suite
scenarios: [lane1-constant.yaml]
seeds: [1, 2]
sensor_profiles: [gps]
noise_scales: [0, 2]
models: [cv, cv-ls]
duration_s: 30
warmup_s: 45
cadence_s: 1.0
