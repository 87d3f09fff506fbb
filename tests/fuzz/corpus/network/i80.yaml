# I-80 eastbound at Emeryville: 6 lanes, lane 1 (leftmost) HOV, the Powell St
# on-ramp (7) merging through a 200 m merge lane (also 7). ../README.md.
name: i80
description: "I-80 Emeryville: 6 lanes (lane 1 HOV) + on-ramp merge lane, 500 m study area"
net_file: road.net.xml
reference_path: [up, study_merge, study, down, bneck, exit]
origin: {edge: study_merge}
study_area: {start_m: 0, end_m: 500}
routes:
  - {id: main, edges: [up, study_merge, study, down, bneck, exit], demand: mainline}
  - {id: ramp_main, edges: [onramp, study_merge, study, down, bneck, exit], demand: onramp}
bottleneck_edge: bneck
hov_lanes: [1]
mainline_lanes: 6
mainline_depart_speed: 22
global_time_epoch_ms: 1113433200000   # 13 April 2005, 4:00 pm PDT
ngsim_lanes:
  onramp: [7]
