<?xml version="1.0" encoding="UTF-8"?>
<!-- US-101 edges, as ../us101 with the study edge in three: study, weave
     (x 300 .. 360, the edge a scenario's bottleneck_speed_mps slows), study2.
     Mainline edges use spreadType="right" with their geometry on
     y = 0, so the left edge of the road is y = 0 and the centre of the lane with
     NGSIM id i is at y = -(i - 0.5) * 3.7 on every mainline edge.
     Ramps use spreadType="center"; their geometry is the lane centre line and
     joins / leaves the auxiliary lane (NGSIM 6, y = -20.35) tangentially.
     Ramp angle is ~7 deg so that the per-step y change stays small. -->
<edges>
    <edge id="up"      from="up_start" to="merge"    priority="3" numLanes="5" speed="29.00" width="3.70" spreadType="right"/>
    <edge id="onramp"  from="on_start" to="merge"    priority="1" numLanes="1" speed="20.00" width="3.70" spreadType="center"
          shape="-250.00,-44.90 -150.00,-32.62 -100.00,-26.48 -75.00,-23.51 -50.00,-21.35 -30.00,-20.50 0.00,-20.35"/>
    <edge id="study"   from="merge"    to="weave_start" priority="3" numLanes="6" speed="29.00" width="3.70" spreadType="right"/>
    <edge id="weave"   from="weave_start" to="weave_end" priority="3" numLanes="6" speed="29.00" width="3.70" spreadType="right"/>
    <edge id="study2"  from="weave_end" to="diverge"  priority="3" numLanes="6" speed="29.00" width="3.70" spreadType="right"/>
    <edge id="offramp" from="diverge"  to="off_end"  priority="1" numLanes="1" speed="20.00" width="3.70" spreadType="center"
          shape="640.00,-20.35 670.00,-20.50 690.00,-21.35 715.00,-23.51 740.00,-26.48 790.00,-32.62 890.00,-44.90"/>
    <edge id="down"    from="diverge"  to="bn_start" priority="3" numLanes="5" speed="29.00" width="3.70" spreadType="right"/>
    <edge id="bneck"   from="bn_start" to="bn_end"   priority="3" numLanes="5" speed="29.00" width="3.70" spreadType="right"/>
    <edge id="exit"    from="bn_end"   to="exit_end" priority="3" numLanes="5" speed="29.00" width="3.70" spreadType="right"/>
</edges>
