# Test network: an S-curve of 400 m radius (left arc, right arc, 400 m each)
# between straights, three lanes and an on-ramp joining a 150 m acceleration
# lane on the first arc. The sources are written by make_curve.py.
name: curve
description: "Test: S-curve, 400 m radius, 3 lanes + on-ramp acceleration lane, 800 m study area on the curves"
sources: {nodes: curve.nod.xml, edges: curve.edg.xml, connections: curve.con.xml}
reference_path: [up, acc, arc_a, arc_b, down]
origin: {edge: acc}              # road x = 0 where the on-ramp joins
study_area: {start_m: 0, end_m: 800}
routes:
  - {id: main, edges: [up, acc, arc_a, arc_b, down], demand: mainline}
  - {id: ramp_main, edges: [onramp, acc, arc_a, arc_b, down], demand: onramp}
mainline_depart_speed: 22
global_time_epoch_ms: 1118847000000
# NGSIM lane numbers come from the geometry: 1..3 across the road from the
# left, the acceleration lane 4, and the on-ramp (which runs into it) 4.
