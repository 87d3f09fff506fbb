# US-101 southbound (Hollywood Freeway) at the NGSIM site: 5 mainline lanes,
# an auxiliary lane (NGSIM 6) from the Ventura on-ramp (7) to the Cahuenga
# off-ramp (8). Geometry and lane tables: ../README.md.
name: us101
description: "US-101 Hollywood Fwy: 5 lanes + auxiliary lane between on- and off-ramp, 640 m study area"
sources: {nodes: us101.nod.xml, edges: us101.edg.xml, connections: us101.con.xml}
reference_path: [up, study, down, bneck, exit]
origin: {edge: study}            # road x = 0 where the on-ramp joins
study_area: {start_m: 0, end_m: 640}
routes:                          # flows are written in this order
  - {id: main, edges: [up, study, down, bneck, exit], demand: mainline}
  - {id: main_exit, edges: [up, study, offramp], demand: mainline, offramp: true}
  - {id: ramp_main, edges: [onramp, study, down, bneck, exit], demand: onramp}
  - {id: ramp_exit, edges: [onramp, study, offramp], demand: onramp, offramp: true}
bottleneck_edge: bneck
mainline_lanes: 6                # 5 + auxiliary inside the study area
mainline_depart_speed: 22        # m/s; "desired" insertion caps inflow near 1350 veh/h/lane
global_time_epoch_ms: 1118847000000   # 15 June 2005, 7:50 am PDT
ngsim_lanes:                     # the site numbers its ramps 7 and 8 (rightmost SUMO lane first)
  onramp: [7]
  offramp: [8]
