<?xml version="1.0" encoding="UTF-8"?>
<!-- I-80 edges. Mainline edges use spreadType="right" with their geometry on
     y = 0, so the left edge of the road is y = 0 and the centre of the lane with
     NGSIM id i is at y = -(i - 0.5) * 3.7 on every mainline edge
     (NGSIM 1 = HOV lane, y = -1.85; NGSIM 7 = merge lane, y = -24.05).
     The leftmost lane (highest index) of every mainline edge is an HOV lane.
     The on-ramp (spreadType="center") joins the merge lane tangentially at x = 0;
     the merge lane (study_merge lane 0) ends at x = 200 (lane drop, no
     successor: vehicles must change left before its end). -->
<edges>
    <edge id="up"          from="up_start"  to="merge"     priority="3" numLanes="6" speed="29.00" width="3.70" spreadType="right">
        <lane index="5" allow="hov emergency authority"/>
    </edge>
    <edge id="onramp"      from="on_start"  to="merge"     priority="1" numLanes="1" speed="20.00" width="3.70" spreadType="center"
          shape="-250.00,-48.60 -150.00,-36.32 -100.00,-30.18 -75.00,-27.21 -50.00,-25.05 -30.00,-24.20 0.00,-24.05"/>
    <edge id="study_merge" from="merge"     to="lanedrop"  priority="3" numLanes="7" speed="29.00" width="3.70" spreadType="right">
        <lane index="6" allow="hov emergency authority"/>
    </edge>
    <edge id="study"       from="lanedrop"  to="study_end" priority="3" numLanes="6" speed="29.00" width="3.70" spreadType="right">
        <lane index="5" allow="hov emergency authority"/>
    </edge>
    <edge id="down"        from="study_end" to="bn_start"  priority="3" numLanes="6" speed="29.00" width="3.70" spreadType="right">
        <lane index="5" allow="hov emergency authority"/>
    </edge>
    <edge id="bneck"       from="bn_start"  to="bn_end"    priority="3" numLanes="6" speed="29.00" width="3.70" spreadType="right">
        <lane index="5" allow="hov emergency authority"/>
    </edge>
    <edge id="exit"        from="bn_end"    to="exit_end"  priority="3" numLanes="6" speed="29.00" width="3.70" spreadType="right">
        <lane index="5" allow="hov emergency authority"/>
    </edge>
</edges>
