# Test network: one straight lane, no ramps; the road ends 60 m after the
# study area so that predictions there are cut short by vehicles leaving.
name: lane1
description: "Test: one straight lane, 640 m study area, road ends at 700 m"
net_file: road.net.xml
reference_path: [road]
origin: {edge: road, offset_m: 1000}
study_area: {start_m: 0, end_m: 640}
routes:
  - {id: main, edges: [road], demand: mainline}
mainline_depart_speed: desired   # test traffic starts at its free speed
global_time_epoch_ms: 1118847000000
