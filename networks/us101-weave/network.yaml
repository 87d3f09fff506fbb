# US-101 southbound as ../us101/ (5 lanes, auxiliary lane NGSIM 6 from the
# Ventura on-ramp 7 to the Cahuenga off-ramp 8), with its bottleneck inside
# the study area: the edge `weave` (x 300 .. 360 m) where a scenario's
# bottleneck_speed_mps holds the queue head. The real 7:50 am vehicles queue
# over the first half of the study area and speed up after it (../README.md).
name: us101-weave
description: "US-101 as us101, the bottleneck at x 300-360 m inside the study area (queue head, then discharge)"
sources: {nodes: us101-weave.nod.xml, edges: us101-weave.edg.xml, connections: us101-weave.con.xml}
reference_path: [up, study, weave, study2, down, bneck, exit]
origin: {edge: study}            # road x = 0 where the on-ramp joins
study_area: {start_m: 0, end_m: 640}
routes:                          # flows are written in this order
  - {id: main, edges: [up, study, weave, study2, down, bneck, exit], demand: mainline}
  - {id: main_exit, edges: [up, study, weave, study2, offramp], demand: mainline, offramp: true}
  - {id: ramp_main, edges: [onramp, study, weave, study2, down, bneck, exit], demand: onramp}
  - {id: ramp_exit, edges: [onramp, study, weave, study2, offramp], demand: onramp, offramp: true}
bottleneck_edge: weave
mainline_lanes: 6                # 5 + auxiliary inside the study area
mainline_depart_speed: 22        # m/s; "desired" insertion caps inflow near 1350 veh/h/lane
global_time_epoch_ms: 1118847000000   # 15 June 2005, 7:50 am PDT
ngsim_lanes:                     # the site numbers its ramps 7 and 8 (rightmost SUMO lane first)
  onramp: [7]
  offramp: [8]
