<?xml version="1.0" encoding="UTF-8"?>
<!-- Explicit lane connections (SUMO lane index; 0 = rightmost).
     merge  : up 0..4 -> study 1..5, onramp 0 -> study 0 (auxiliary lane)
     study -> weave -> study2: lane k -> lane k
     diverge: study2 0 (auxiliary) -> offramp 0 ONLY (the auxiliary lane ends in
              the off-ramp; through traffic coming from the on-ramp must move
              left into study lane >= 1 before x = 640),
              study2 1..5 -> down 0..4 -->
<connections>
    <connection from="up"     to="study"   fromLane="0" toLane="1"/>
    <connection from="up"     to="study"   fromLane="1" toLane="2"/>
    <connection from="up"     to="study"   fromLane="2" toLane="3"/>
    <connection from="up"     to="study"   fromLane="3" toLane="4"/>
    <connection from="up"     to="study"   fromLane="4" toLane="5"/>
    <connection from="onramp" to="study"   fromLane="0" toLane="0"/>

    <connection from="study2" to="offramp" fromLane="0" toLane="0"/>
    <connection from="study2" to="down"    fromLane="1" toLane="0"/>
    <connection from="study2" to="down"    fromLane="2" toLane="1"/>
    <connection from="study2" to="down"    fromLane="3" toLane="2"/>
    <connection from="study2" to="down"    fromLane="4" toLane="3"/>
    <connection from="study2" to="down"    fromLane="5" toLane="4"/>

    <connection from="study"  to="weave"   fromLane="0" toLane="0"/>
    <connection from="study"  to="weave"   fromLane="1" toLane="1"/>
    <connection from="study"  to="weave"   fromLane="2" toLane="2"/>
    <connection from="study"  to="weave"   fromLane="3" toLane="3"/>
    <connection from="study"  to="weave"   fromLane="4" toLane="4"/>
    <connection from="study"  to="weave"   fromLane="5" toLane="5"/>
    <connection from="weave"  to="study2"  fromLane="0" toLane="0"/>
    <connection from="weave"  to="study2"  fromLane="1" toLane="1"/>
    <connection from="weave"  to="study2"  fromLane="2" toLane="2"/>
    <connection from="weave"  to="study2"  fromLane="3" toLane="3"/>
    <connection from="weave"  to="study2"  fromLane="4" toLane="4"/>
    <connection from="weave"  to="study2"  fromLane="5" toLane="5"/>
</connections>
