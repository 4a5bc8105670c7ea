<?xml version="1.0" encoding="UTF-8"?>
<connections>
    <!-- upstream mainline lanes 0..5 continue on merge lanes 1..6 (at ramp_join) -->
    <connection from="i80_up" to="i80_merge" fromLane="0" toLane="1"/>
    <connection from="i80_up" to="i80_merge" fromLane="1" toLane="2"/>
    <connection from="i80_up" to="i80_merge" fromLane="2" toLane="3"/>
    <connection from="i80_up" to="i80_merge" fromLane="3" toLane="4"/>
    <connection from="i80_up" to="i80_merge" fromLane="4" toLane="5"/>
    <connection from="i80_up" to="i80_merge" fromLane="5" toLane="6"/>
    <!-- the ramp becomes the acceleration lane (NGSIM lane 7) -->
    <connection from="powell_ramp" to="i80_merge" fromLane="0" toLane="0"/>
    <!-- the acceleration lane ends at merge_end: lanes 1..6 continue as 0..5 -->
    <connection from="i80_merge" to="i80_main" fromLane="1" toLane="0"/>
    <connection from="i80_merge" to="i80_main" fromLane="2" toLane="1"/>
    <connection from="i80_merge" to="i80_main" fromLane="3" toLane="2"/>
    <connection from="i80_merge" to="i80_main" fromLane="4" toLane="3"/>
    <connection from="i80_merge" to="i80_main" fromLane="5" toLane="4"/>
    <connection from="i80_merge" to="i80_main" fromLane="6" toLane="5"/>
    <connection from="i80_main" to="i80_down" fromLane="0" toLane="0"/>
    <connection from="i80_main" to="i80_down" fromLane="1" toLane="1"/>
    <connection from="i80_main" to="i80_down" fromLane="2" toLane="2"/>
    <connection from="i80_main" to="i80_down" fromLane="3" toLane="3"/>
    <connection from="i80_main" to="i80_down" fromLane="4" toLane="4"/>
    <connection from="i80_main" to="i80_down" fromLane="5" toLane="5"/>
</connections>
