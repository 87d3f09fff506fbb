# Test network: two straight lanes, no ramps, a 1,240 m study area (room for
# a closed-loop ego to catch up with a slow vehicle and pass it).
name: lane2
description: "Test: two straight lanes, 1240 m study area, road ends at 1300 m"
sources: {nodes: lane2.nod.xml, edges: lane2.edg.xml}
reference_path: [road]
origin: {edge: road, offset_m: 1000}
study_area: {start_m: 0, end_m: 1240}
routes:
  - {id: main, edges: [road], demand: mainline}
mainline_depart_speed: desired   # test traffic starts at its free speed
global_time_epoch_ms: 1118847000000
