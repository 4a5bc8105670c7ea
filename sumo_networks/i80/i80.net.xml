<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-13T15:07:34.258310+00:00 by Eclipse SUMO netconvert 1.28.0
<netconvertConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/netconvertConfiguration.xsd">

    <input>
        <node-files value="i80.nod.xml"/>
        <edge-files value="i80.edg.xml"/>
        <connection-files value="i80.con.xml"/>
    </input>

    <output>
        <output-file value="i80.net.xml.tmp"/>
    </output>

    <processing>
        <offset.disable-normalization value="true"/>
    </processing>

    <building_defaults>
        <default.lanewidth value="3.66"/>
    </building_defaults>

    <junctions>
        <no-turnarounds value="true"/>
        <junctions.corner-detail value="0"/>
    </junctions>

</netconvertConfiguration>
-->

<net version="1.20" limitTurnSpeed="5.50" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/net_file.xsd">

    <location netOffset="0.00,0.00" convBoundary="-150.00,-50.00,653.00,0.00" origBoundary="-150.00,-50.00,653.00,0.00" projParameter="!"/>

    <edge id=":entry_0" function="internal">
        <lane id=":entry_0_0" index="0" speed="24.53" length="3.00" width="3.66" shape="-1.60,-23.94 -0.71,-23.86 -0.10,-23.82 0.51,-23.79 1.40,-23.79"/>
    </edge>
    <edge id=":entry_1" function="internal">
        <lane id=":entry_1_0" index="0" speed="29.06" length="3.00" width="3.66" shape="-1.60,-20.13 1.40,-20.13"/>
        <lane id=":entry_1_1" index="1" speed="29.06" length="3.00" width="3.66" shape="-1.60,-16.47 1.40,-16.47"/>
        <lane id=":entry_1_2" index="2" speed="29.06" length="3.00" width="3.66" shape="-1.60,-12.81 1.40,-12.81"/>
        <lane id=":entry_1_3" index="3" speed="29.06" length="3.00" width="3.66" shape="-1.60,-9.15 1.40,-9.15"/>
        <lane id=":entry_1_4" index="4" speed="29.06" length="3.00" width="3.66" shape="-1.60,-5.49 1.40,-5.49"/>
        <lane id=":entry_1_5" index="5" speed="29.06" length="3.00" width="3.66" shape="-1.60,-1.83 1.40,-1.83"/>
    </edge>
    <edge id=":exit_0" function="internal">
        <lane id=":exit_0_0" index="0" speed="29.06" length="0.10" width="3.66" shape="503.00,-20.13 503.00,-20.13"/>
        <lane id=":exit_0_1" index="1" speed="29.06" length="0.10" width="3.66" shape="503.00,-16.47 503.00,-16.47"/>
        <lane id=":exit_0_2" index="2" speed="29.06" length="0.10" width="3.66" shape="503.00,-12.81 503.00,-12.81"/>
        <lane id=":exit_0_3" index="3" speed="29.06" length="0.10" width="3.66" shape="503.00,-9.15 503.00,-9.15"/>
        <lane id=":exit_0_4" index="4" speed="29.06" length="0.10" width="3.66" shape="503.00,-5.49 503.00,-5.49"/>
        <lane id=":exit_0_5" index="5" speed="29.06" length="0.10" width="3.66" shape="503.00,-1.83 503.00,-1.83"/>
    </edge>
    <edge id=":merge_end_0" function="internal">
        <lane id=":merge_end_0_0" index="0" speed="29.06" length="8.00" width="3.66" shape="209.36,-20.13 217.36,-20.13"/>
        <lane id=":merge_end_0_1" index="1" speed="29.06" length="8.00" width="3.66" shape="209.36,-16.47 217.36,-16.47"/>
        <lane id=":merge_end_0_2" index="2" speed="29.06" length="8.00" width="3.66" shape="209.36,-12.81 217.36,-12.81"/>
        <lane id=":merge_end_0_3" index="3" speed="29.06" length="8.00" width="3.66" shape="209.36,-9.15 217.36,-9.15"/>
        <lane id=":merge_end_0_4" index="4" speed="29.06" length="8.00" width="3.66" shape="209.36,-5.49 217.36,-5.49"/>
        <lane id=":merge_end_0_5" index="5" speed="29.06" length="8.00" width="3.66" shape="209.36,-1.83 217.36,-1.83"/>
    </edge>

    <edge id="i80_down" from="exit" to="downstream" priority="10">
        <lane id="i80_down_0" index="0" speed="29.06" length="150.00" width="3.66" shape="503.00,-20.13 653.00,-20.13"/>
        <lane id="i80_down_1" index="1" speed="29.06" length="150.00" width="3.66" shape="503.00,-16.47 653.00,-16.47"/>
        <lane id="i80_down_2" index="2" speed="29.06" length="150.00" width="3.66" shape="503.00,-12.81 653.00,-12.81"/>
        <lane id="i80_down_3" index="3" speed="29.06" length="150.00" width="3.66" shape="503.00,-9.15 653.00,-9.15"/>
        <lane id="i80_down_4" index="4" speed="29.06" length="150.00" width="3.66" shape="503.00,-5.49 653.00,-5.49"/>
        <lane id="i80_down_5" index="5" speed="29.06" length="150.00" width="3.66" shape="503.00,-1.83 653.00,-1.83"/>
    </edge>
    <edge id="i80_main" from="merge_end" to="exit" priority="10">
        <lane id="i80_main_0" index="0" speed="29.06" length="285.64" width="3.66" shape="217.36,-20.13 503.00,-20.13"/>
        <lane id="i80_main_1" index="1" speed="29.06" length="285.64" width="3.66" shape="217.36,-16.47 503.00,-16.47"/>
        <lane id="i80_main_2" index="2" speed="29.06" length="285.64" width="3.66" shape="217.36,-12.81 503.00,-12.81"/>
        <lane id="i80_main_3" index="3" speed="29.06" length="285.64" width="3.66" shape="217.36,-9.15 503.00,-9.15"/>
        <lane id="i80_main_4" index="4" speed="29.06" length="285.64" width="3.66" shape="217.36,-5.49 503.00,-5.49"/>
        <lane id="i80_main_5" index="5" speed="29.06" length="285.64" width="3.66" shape="217.36,-1.83 503.00,-1.83"/>
    </edge>
    <edge id="i80_merge" from="entry" to="merge_end" priority="10">
        <lane id="i80_merge_0" index="0" speed="29.06" length="207.96" width="3.66" acceleration="1" shape="1.40,-23.79 209.36,-23.79"/>
        <lane id="i80_merge_1" index="1" speed="29.06" length="207.96" width="3.66" shape="1.40,-20.13 209.36,-20.13"/>
        <lane id="i80_merge_2" index="2" speed="29.06" length="207.96" width="3.66" shape="1.40,-16.47 209.36,-16.47"/>
        <lane id="i80_merge_3" index="3" speed="29.06" length="207.96" width="3.66" shape="1.40,-12.81 209.36,-12.81"/>
        <lane id="i80_merge_4" index="4" speed="29.06" length="207.96" width="3.66" shape="1.40,-9.15 209.36,-9.15"/>
        <lane id="i80_merge_5" index="5" speed="29.06" length="207.96" width="3.66" shape="1.40,-5.49 209.36,-5.49"/>
        <lane id="i80_merge_6" index="6" speed="29.06" length="207.96" width="3.66" shape="1.40,-1.83 209.36,-1.83"/>
    </edge>
    <edge id="i80_up" from="upstream" to="entry" priority="10">
        <lane id="i80_up_0" index="0" speed="29.06" length="148.40" width="3.66" shape="-150.00,-20.13 -1.60,-20.13"/>
        <lane id="i80_up_1" index="1" speed="29.06" length="148.40" width="3.66" shape="-150.00,-16.47 -1.60,-16.47"/>
        <lane id="i80_up_2" index="2" speed="29.06" length="148.40" width="3.66" shape="-150.00,-12.81 -1.60,-12.81"/>
        <lane id="i80_up_3" index="3" speed="29.06" length="148.40" width="3.66" shape="-150.00,-9.15 -1.60,-9.15"/>
        <lane id="i80_up_4" index="4" speed="29.06" length="148.40" width="3.66" shape="-150.00,-5.49 -1.60,-5.49"/>
        <lane id="i80_up_5" index="5" speed="29.06" length="148.40" width="3.66" shape="-150.00,-1.83 -1.60,-1.83"/>
    </edge>
    <edge id="powell_ramp" from="ramp_start" to="entry" priority="5" shape="-150.00,-50.00 -60.00,-30.00 -20.00,-23.79 0.00,-21.96">
        <lane id="powell_ramp_0" index="0" speed="20.00" length="150.75" width="3.66" shape="-149.60,-51.79 -59.66,-31.80 -19.78,-25.61 -1.60,-23.94"/>
    </edge>

    <junction id="downstream" type="dead_end" x="653.00" y="0.00" incLanes="i80_down_0 i80_down_1 i80_down_2 i80_down_3 i80_down_4 i80_down_5" intLanes="" shape="653.00,-21.96 653.00,0.00"/>
    <junction id="entry" type="priority" x="0.00" y="0.00" incLanes="powell_ramp_0 i80_up_0 i80_up_1 i80_up_2 i80_up_3 i80_up_4 i80_up_5" intLanes=":entry_0_0 :entry_1_0 :entry_1_1 :entry_1_2 :entry_1_3 :entry_1_4 :entry_1_5" shape="1.40,0.00 1.40,-25.62 -1.60,-25.78 -1.60,0.00">
        <request index="0" response="0000000" foes="0000000" cont="0"/>
        <request index="1" response="0000000" foes="0000000" cont="0"/>
        <request index="2" response="0000000" foes="0000000" cont="0"/>
        <request index="3" response="0000000" foes="0000000" cont="0"/>
        <request index="4" response="0000000" foes="0000000" cont="0"/>
        <request index="5" response="0000000" foes="0000000" cont="0"/>
        <request index="6" response="0000000" foes="0000000" cont="0"/>
    </junction>
    <junction id="exit" type="priority" x="503.00" y="0.00" incLanes="i80_main_0 i80_main_1 i80_main_2 i80_main_3 i80_main_4 i80_main_5" intLanes=":exit_0_0 :exit_0_1 :exit_0_2 :exit_0_3 :exit_0_4 :exit_0_5" shape="503.00,0.00 503.00,-21.96 503.00,0.00">
        <request index="0" response="000000" foes="000000" cont="0"/>
        <request index="1" response="000000" foes="000000" cont="0"/>
        <request index="2" response="000000" foes="000000" cont="0"/>
        <request index="3" response="000000" foes="000000" cont="0"/>
        <request index="4" response="000000" foes="000000" cont="0"/>
        <request index="5" response="000000" foes="000000" cont="0"/>
    </junction>
    <junction id="merge_end" type="priority" x="213.36" y="0.00" incLanes="i80_merge_0 i80_merge_1 i80_merge_2 i80_merge_3 i80_merge_4 i80_merge_5 i80_merge_6" intLanes=":merge_end_0_0 :merge_end_0_1 :merge_end_0_2 :merge_end_0_3 :merge_end_0_4 :merge_end_0_5" shape="217.36,0.00 217.36,-21.96 209.36,-25.62 209.36,0.00">
        <request index="0" response="000000" foes="000000" cont="0"/>
        <request index="1" response="000000" foes="000000" cont="0"/>
        <request index="2" response="000000" foes="000000" cont="0"/>
        <request index="3" response="000000" foes="000000" cont="0"/>
        <request index="4" response="000000" foes="000000" cont="0"/>
        <request index="5" response="000000" foes="000000" cont="0"/>
    </junction>
    <junction id="ramp_start" type="dead_end" x="-150.00" y="-50.00" incLanes="" intLanes="" shape="-150.00,-50.00 -149.21,-53.57"/>
    <junction id="upstream" type="dead_end" x="-150.00" y="0.00" incLanes="" intLanes="" shape="-150.00,0.00 -150.00,-21.96"/>

    <connection from="i80_main" to="i80_down" fromLane="0" toLane="0" via=":exit_0_0" dir="s" state="M"/>
    <connection from="i80_main" to="i80_down" fromLane="1" toLane="1" via=":exit_0_1" dir="s" state="M"/>
    <connection from="i80_main" to="i80_down" fromLane="2" toLane="2" via=":exit_0_2" dir="s" state="M"/>
    <connection from="i80_main" to="i80_down" fromLane="3" toLane="3" via=":exit_0_3" dir="s" state="M"/>
    <connection from="i80_main" to="i80_down" fromLane="4" toLane="4" via=":exit_0_4" dir="s" state="M"/>
    <connection from="i80_main" to="i80_down" fromLane="5" toLane="5" via=":exit_0_5" dir="s" state="M"/>
    <connection from="i80_merge" to="i80_main" fromLane="1" toLane="0" via=":merge_end_0_0" dir="s" state="M"/>
    <connection from="i80_merge" to="i80_main" fromLane="2" toLane="1" via=":merge_end_0_1" dir="s" state="M"/>
    <connection from="i80_merge" to="i80_main" fromLane="3" toLane="2" via=":merge_end_0_2" dir="s" state="M"/>
    <connection from="i80_merge" to="i80_main" fromLane="4" toLane="3" via=":merge_end_0_3" dir="s" state="M"/>
    <connection from="i80_merge" to="i80_main" fromLane="5" toLane="4" via=":merge_end_0_4" dir="s" state="M"/>
    <connection from="i80_merge" to="i80_main" fromLane="6" toLane="5" via=":merge_end_0_5" dir="s" state="M"/>
    <connection from="i80_up" to="i80_merge" fromLane="0" toLane="1" via=":entry_1_0" dir="s" state="M"/>
    <connection from="i80_up" to="i80_merge" fromLane="1" toLane="2" via=":entry_1_1" dir="s" state="M"/>
    <connection from="i80_up" to="i80_merge" fromLane="2" toLane="3" via=":entry_1_2" dir="s" state="M"/>
    <connection from="i80_up" to="i80_merge" fromLane="3" toLane="4" via=":entry_1_3" dir="s" state="M"/>
    <connection from="i80_up" to="i80_merge" fromLane="4" toLane="5" via=":entry_1_4" dir="s" state="M"/>
    <connection from="i80_up" to="i80_merge" fromLane="5" toLane="6" via=":entry_1_5" dir="s" state="M"/>
    <connection from="powell_ramp" to="i80_merge" fromLane="0" toLane="0" via=":entry_0_0" dir="s" state="M"/>

    <connection from=":entry_0" to="i80_merge" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":entry_1" to="i80_merge" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":entry_1" to="i80_merge" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":entry_1" to="i80_merge" fromLane="2" toLane="3" dir="s" state="M"/>
    <connection from=":entry_1" to="i80_merge" fromLane="3" toLane="4" dir="s" state="M"/>
    <connection from=":entry_1" to="i80_merge" fromLane="4" toLane="5" dir="s" state="M"/>
    <connection from=":entry_1" to="i80_merge" fromLane="5" toLane="6" dir="s" state="M"/>
    <connection from=":exit_0" to="i80_down" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":exit_0" to="i80_down" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":exit_0" to="i80_down" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":exit_0" to="i80_down" fromLane="3" toLane="3" dir="s" state="M"/>
    <connection from=":exit_0" to="i80_down" fromLane="4" toLane="4" dir="s" state="M"/>
    <connection from=":exit_0" to="i80_down" fromLane="5" toLane="5" dir="s" state="M"/>
    <connection from=":merge_end_0" to="i80_main" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":merge_end_0" to="i80_main" fromLane="1" toLane="1" dir="s" state="M"/>
    <connection from=":merge_end_0" to="i80_main" fromLane="2" toLane="2" dir="s" state="M"/>
    <connection from=":merge_end_0" to="i80_main" fromLane="3" toLane="3" dir="s" state="M"/>
    <connection from=":merge_end_0" to="i80_main" fromLane="4" toLane="4" dir="s" state="M"/>
    <connection from=":merge_end_0" to="i80_main" fromLane="5" toLane="5" dir="s" state="M"/>

</net>
