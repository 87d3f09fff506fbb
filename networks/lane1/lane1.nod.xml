<?xml version="1.0" encoding="UTF-8"?>
<!-- Test network: one straight lane, one edge (no junction, whose internal
     lanes would shift positions by centimetres). The study area is x = 0 ..
     640 m and the road ends at 700 m, so vehicles leave within a
     prediction's horizon (the "left early" case). Used by tests only. -->
<nodes>
    <node id="start" x="-1000.00" y="0.00" type="priority"/>
    <node id="end"   x="700.00"   y="0.00" type="priority"/>
</nodes>
