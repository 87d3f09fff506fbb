<?xml version="1.0" encoding="UTF-8"?>
<!-- I-80 (Emeryville, NGSIM) idealised study network.
     Mainline runs in +x along y = 0 (y = 0 is the LEFT edge of the carriageway,
     lanes are spread to the right, i.e. towards negative y; lane width 3.7 m).
     Study area: x = 0 .. 500 m (edges "study_merge" x 0..200 and "study" x 200..500).
     See ../README.md. -->
<nodes>
    <node id="up_start"  x="-1000.00" y="0.00"   type="priority"/>
    <node id="merge"     x="0.00"     y="0.00"   type="priority"/>
    <node id="lanedrop"  x="200.00"   y="0.00"   type="priority"/>
    <node id="study_end" x="500.00"   y="0.00"   type="priority"/>
    <node id="bn_start"  x="1100.00"  y="0.00"   type="priority"/>
    <node id="bn_end"    x="1400.00"  y="0.00"   type="priority"/>
    <node id="exit_end"  x="1600.00"  y="0.00"   type="priority"/>
    <!-- on-ramp start, south-west of the mainline -->
    <node id="on_start"  x="-250.00"  y="-48.60" type="priority"/>
</nodes>
