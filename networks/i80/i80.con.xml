<?xml version="1.0" encoding="UTF-8"?>
<!-- Explicit lane connections (SUMO lane index; 0 = rightmost).
     merge   : up 0..5 -> study_merge 1..6, onramp 0 -> study_merge 0 (merge lane)
     lanedrop: study_merge 1..6 -> study 0..5; study_merge lane 0 has NO
               successor (lane drop at x = 200). -->
<connections>
    <connection from="up"          to="study_merge" fromLane="0" toLane="1"/>
    <connection from="up"          to="study_merge" fromLane="1" toLane="2"/>
    <connection from="up"          to="study_merge" fromLane="2" toLane="3"/>
    <connection from="up"          to="study_merge" fromLane="3" toLane="4"/>
    <connection from="up"          to="study_merge" fromLane="4" toLane="5"/>
    <connection from="up"          to="study_merge" fromLane="5" toLane="6"/>
    <connection from="onramp"      to="study_merge" fromLane="0" toLane="0"/>

    <connection from="study_merge" to="study"       fromLane="1" toLane="0"/>
    <connection from="study_merge" to="study"       fromLane="2" toLane="1"/>
    <connection from="study_merge" to="study"       fromLane="3" toLane="2"/>
    <connection from="study_merge" to="study"       fromLane="4" toLane="3"/>
    <connection from="study_merge" to="study"       fromLane="5" toLane="4"/>
    <connection from="study_merge" to="study"       fromLane="6" toLane="5"/>
</connections>
