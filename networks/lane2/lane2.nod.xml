<?xml version="1.0" encoding="UTF-8"?>
<!-- Test network: two straight lanes, one edge. The study area is x = 0 ..
     1240 m and the road ends at 1300 m. Used by tests only. -->
<nodes>
    <node id="start" x="-1000.00" y="0.00" type="priority"/>
    <node id="end"   x="1300.00"  y="0.00" type="priority"/>
</nodes>
