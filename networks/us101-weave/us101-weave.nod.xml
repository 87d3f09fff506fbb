<?xml version="1.0" encoding="UTF-8"?>
<!-- US-101 (Hollywood Freeway, NGSIM) idealised study network, as ../us101,
     with the study edge split around the weaving bottleneck (x = 300 .. 360).
     Mainline runs in +x along y = 0 (y = 0 is the LEFT edge of the carriageway,
     lanes are spread to the right, i.e. towards negative y; lane width 3.7 m).
     Study area: x = 0 .. 640 m (edge "study"). See ../README.md. -->
<nodes>
    <node id="up_start"  x="-1000.00" y="0.00"   type="priority"/>
    <node id="merge"     x="0.00"     y="0.00"   type="priority"/>
    <node id="weave_start" x="300.00"   y="0.00"   type="priority"/>
    <node id="weave_end"   x="360.00"   y="0.00"   type="priority"/>
    <node id="diverge"   x="640.00"   y="0.00"   type="priority"/>
    <node id="bn_start"  x="1240.00"  y="0.00"   type="priority"/>
    <node id="bn_end"    x="1540.00"  y="0.00"   type="priority"/>
    <node id="exit_end"  x="1740.00"  y="0.00"   type="priority"/>
    <!-- ramp ends (south-west / south-east of the mainline) -->
    <node id="on_start"  x="-250.00"  y="-44.90" type="priority"/>
    <node id="off_end"   x="890.00"   y="-44.90" type="priority"/>
</nodes>
