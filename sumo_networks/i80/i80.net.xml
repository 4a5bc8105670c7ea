<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-15T14:20:07.604174+00:00 by Eclipse SUMO netconvert 1.28.0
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

    <location netOffset="0.00,0.00" convBoundary="-150.00,-48.00,653.00,0.00" origBoundary="-150.00,-48.00,653.00,0.00" projParameter="!"/>

    <edge id=":exit_0" function="internal">
        <lane id=":exit_0_0" index="0" speed="29.06" length="0.10" width="3.66" shape="503.00,-20.13 503.00,-20.13"/>
        <lane id=":exit_0_1" index="1" speed="29.06" length="0.10" width="3.66" shape="503.00,-16.47 503.00,-16.47"/>
        <lane id=":exit_0_2" index="2" speed="29.06" length="0.10" width="3.66" shape="503.00,-12.81 503.00,-12.81"/>
        <lane id=":exit_0_3" index="3" speed="29.06" length="0.10" width="3.66" shape="503.00,-9.15 503.00,-9.15"/>
        <lane id=":exit_0_4" index="4" speed="29.06" length="0.10" width="3.66" shape="503.00,-5.49 503.00,-5.49"/>
        <lane id=":exit_0_5" index="5" speed="29.06" length="0.10" width="3.66" shape="503.00,-1.83 503.00,-1.83"/>
    </edge>
    <edge id=":merge_end_0" function="internal">
        <lane id=":merge_end_0_0" index="0" speed="29.06" length="1.00" width="3.66" shape="236.00,-20.13 237.00,-20.13"/>
        <lane id=":merge_end_0_1" index="1" speed="29.06" length="1.00" width="3.66" shape="236.00,-16.47 237.00,-16.47"/>
        <lane id=":merge_end_0_2" index="2" speed="29.06" length="1.00" width="3.66" shape="236.00,-12.81 237.00,-12.81"/>
        <lane id=":merge_end_0_3" index="3" speed="29.06" length="1.00" width="3.66" shape="236.00,-9.15 237.00,-9.15"/>
        <lane id=":merge_end_0_4" index="4" speed="29.06" length="1.00" width="3.66" shape="236.00,-5.49 237.00,-5.49"/>
        <lane id=":merge_end_0_5" index="5" speed="29.06" length="1.00" width="3.66" shape="236.00,-1.83 237.00,-1.83"/>
    </edge>
    <edge id=":ramp_join_0" function="internal">
        <lane id=":ramp_join_0_0" index="0" speed="24.53" length="3.00" width="3.66" shape="179.38,-23.86 182.38,-23.79"/>
    </edge>
    <edge id=":ramp_join_1" function="internal">
        <lane id=":ramp_join_1_0" index="0" speed="29.06" length="3.00" width="3.66" shape="179.38,-20.13 182.38,-20.13"/>
        <lane id=":ramp_join_1_1" index="1" speed="29.06" length="3.00" width="3.66" shape="179.38,-16.47 182.38,-16.47"/>
        <lane id=":ramp_join_1_2" index="2" speed="29.06" length="3.00" width="3.66" shape="179.38,-12.81 182.38,-12.81"/>
        <lane id=":ramp_join_1_3" index="3" speed="29.06" length="3.00" width="3.66" shape="179.38,-9.15 182.38,-9.15"/>
        <lane id=":ramp_join_1_4" index="4" speed="29.06" length="3.00" width="3.66" shape="179.38,-5.49 182.38,-5.49"/>
        <lane id=":ramp_join_1_5" index="5" speed="29.06" length="3.00" width="3.66" shape="179.38,-1.83 182.38,-1.83"/>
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
        <lane id="i80_main_0" index="0" speed="29.06" length="266.00" width="3.66" shape="237.00,-20.13 503.00,-20.13"/>
        <lane id="i80_main_1" index="1" speed="29.06" length="266.00" width="3.66" shape="237.00,-16.47 503.00,-16.47"/>
        <lane id="i80_main_2" index="2" speed="29.06" length="266.00" width="3.66" shape="237.00,-12.81 503.00,-12.81"/>
        <lane id="i80_main_3" index="3" speed="29.06" length="266.00" width="3.66" shape="237.00,-9.15 503.00,-9.15"/>
        <lane id="i80_main_4" index="4" speed="29.06" length="266.00" width="3.66" shape="237.00,-5.49 503.00,-5.49"/>
        <lane id="i80_main_5" index="5" speed="29.06" length="266.00" width="3.66" shape="237.00,-1.83 503.00,-1.83"/>
    </edge>
    <edge id="i80_merge" from="ramp_join" to="merge_end" priority="10">
        <lane id="i80_merge_0" index="0" speed="29.06" length="53.62" width="3.66" acceleration="1" shape="182.38,-23.79 236.00,-23.79"/>
        <lane id="i80_merge_1" index="1" speed="29.06" length="53.62" width="3.66" shape="182.38,-20.13 236.00,-20.13"/>
        <lane id="i80_merge_2" index="2" speed="29.06" length="53.62" width="3.66" shape="182.38,-16.47 236.00,-16.47"/>
        <lane id="i80_merge_3" index="3" speed="29.06" length="53.62" width="3.66" shape="182.38,-12.81 236.00,-12.81"/>
        <lane id="i80_merge_4" index="4" speed="29.06" length="53.62" width="3.66" shape="182.38,-9.15 236.00,-9.15"/>
        <lane id="i80_merge_5" index="5" speed="29.06" length="53.62" width="3.66" shape="182.38,-5.49 236.00,-5.49"/>
        <lane id="i80_merge_6" index="6" speed="29.06" length="53.62" width="3.66" shape="182.38,-1.83 236.00,-1.83"/>
    </edge>
    <edge id="i80_up" from="upstream" to="ramp_join" priority="10">
        <lane id="i80_up_0" index="0" speed="29.06" length="329.38" width="3.66" shape="-150.00,-20.13 179.38,-20.13"/>
        <lane id="i80_up_1" index="1" speed="29.06" length="329.38" width="3.66" shape="-150.00,-16.47 179.38,-16.47"/>
        <lane id="i80_up_2" index="2" speed="29.06" length="329.38" width="3.66" shape="-150.00,-12.81 179.38,-12.81"/>
        <lane id="i80_up_3" index="3" speed="29.06" length="329.38" width="3.66" shape="-150.00,-9.15 179.38,-9.15"/>
        <lane id="i80_up_4" index="4" speed="29.06" length="329.38" width="3.66" shape="-150.00,-5.49 179.38,-5.49"/>
        <lane id="i80_up_5" index="5" speed="29.06" length="329.38" width="3.66" shape="-150.00,-1.83 179.38,-1.83"/>
    </edge>
    <edge id="powell_ramp" from="ramp_start" to="ramp_join" priority="5" shape="-150.00,-48.00 -100.00,-39.50 -50.00,-33.20 0.00,-29.77 12.55,-29.28 46.27,-27.97 70.74,-26.35 87.26,-25.76 103.88,-25.19 120.48,-24.58 137.10,-23.92 142.33,-23.67 180.90,-21.96">
        <lane id="powell_ramp_0" index="0" speed="20.00" length="330.47" width="3.66" shape="-149.69,-49.80 -99.73,-41.31 -49.82,-35.02 0.10,-31.60 12.62,-31.11 46.37,-29.80 70.83,-28.18 87.32,-27.59 103.94,-27.02 120.55,-26.41 137.18,-25.75 142.41,-25.50 179.38,-23.86"/>
    </edge>

    <junction id="downstream" type="dead_end" x="653.00" y="0.00" incLanes="i80_down_0 i80_down_1 i80_down_2 i80_down_3 i80_down_4 i80_down_5" intLanes="" shape="653.00,-21.96 653.00,0.00"/>
    <junction id="exit" type="priority" x="503.00" y="0.00" incLanes="i80_main_0 i80_main_1 i80_main_2 i80_main_3 i80_main_4 i80_main_5" intLanes=":exit_0_0 :exit_0_1 :exit_0_2 :exit_0_3 :exit_0_4 :exit_0_5" shape="503.00,0.00 503.00,-21.96 503.00,0.00">
        <request index="0" response="000000" foes="000000" cont="0"/>
        <request index="1" response="000000" foes="000000" cont="0"/>
        <request index="2" response="000000" foes="000000" cont="0"/>
        <request index="3" response="000000" foes="000000" cont="0"/>
        <request index="4" response="000000" foes="000000" cont="0"/>
        <request index="5" response="000000" foes="000000" cont="0"/>
    </junction>
    <junction id="merge_end" type="priority" x="236.50" y="0.00" incLanes="i80_merge_0 i80_merge_1 i80_merge_2 i80_merge_3 i80_merge_4 i80_merge_5 i80_merge_6" intLanes=":merge_end_0_0 :merge_end_0_1 :merge_end_0_2 :merge_end_0_3 :merge_end_0_4 :merge_end_0_5" shape="236.00,0.00 237.00,0.00 237.00,-25.62 236.00,-25.62" customShape="1">
        <request index="0" response="000000" foes="000000" cont="0"/>
        <request index="1" response="000000" foes="000000" cont="0"/>
        <request index="2" response="000000" foes="000000" cont="0"/>
        <request index="3" response="000000" foes="000000" cont="0"/>
        <request index="4" response="000000" foes="000000" cont="0"/>
        <request index="5" response="000000" foes="000000" cont="0"/>
    </junction>
    <junction id="ramp_join" type="priority" x="180.90" y="0.00" incLanes="powell_ramp_0 i80_up_0 i80_up_1 i80_up_2 i80_up_3 i80_up_4 i80_up_5" intLanes=":ramp_join_0_0 :ramp_join_1_0 :ramp_join_1_1 :ramp_join_1_2 :ramp_join_1_3 :ramp_join_1_4 :ramp_join_1_5" shape="182.38,0.00 182.38,-25.62 179.38,-25.69 179.38,0.00">
        <request index="0" response="0000000" foes="0000000" cont="0"/>
        <request index="1" response="0000000" foes="0000000" cont="0"/>
        <request index="2" response="0000000" foes="0000000" cont="0"/>
        <request index="3" response="0000000" foes="0000000" cont="0"/>
        <request index="4" response="0000000" foes="0000000" cont="0"/>
        <request index="5" response="0000000" foes="0000000" cont="0"/>
        <request index="6" response="0000000" foes="0000000" cont="0"/>
    </junction>
    <junction id="ramp_start" type="dead_end" x="-150.00" y="-48.00" incLanes="" intLanes="" shape="-150.00,-48.00 -149.39,-51.61"/>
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
    <connection from="i80_up" to="i80_merge" fromLane="0" toLane="1" via=":ramp_join_1_0" dir="s" state="M"/>
    <connection from="i80_up" to="i80_merge" fromLane="1" toLane="2" via=":ramp_join_1_1" dir="s" state="M"/>
    <connection from="i80_up" to="i80_merge" fromLane="2" toLane="3" via=":ramp_join_1_2" dir="s" state="M"/>
    <connection from="i80_up" to="i80_merge" fromLane="3" toLane="4" via=":ramp_join_1_3" dir="s" state="M"/>
    <connection from="i80_up" to="i80_merge" fromLane="4" toLane="5" via=":ramp_join_1_4" dir="s" state="M"/>
    <connection from="i80_up" to="i80_merge" fromLane="5" toLane="6" via=":ramp_join_1_5" dir="s" state="M"/>
    <connection from="powell_ramp" to="i80_merge" fromLane="0" toLane="0" via=":ramp_join_0_0" dir="s" state="M"/>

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
    <connection from=":ramp_join_0" to="i80_merge" fromLane="0" toLane="0" dir="s" state="M"/>
    <connection from=":ramp_join_1" to="i80_merge" fromLane="0" toLane="1" dir="s" state="M"/>
    <connection from=":ramp_join_1" to="i80_merge" fromLane="1" toLane="2" dir="s" state="M"/>
    <connection from=":ramp_join_1" to="i80_merge" fromLane="2" toLane="3" dir="s" state="M"/>
    <connection from=":ramp_join_1" to="i80_merge" fromLane="3" toLane="4" dir="s" state="M"/>
    <connection from=":ramp_join_1" to="i80_merge" fromLane="4" toLane="5" dir="s" state="M"/>
    <connection from=":ramp_join_1" to="i80_merge" fromLane="5" toLane="6" dir="s" state="M"/>

</net>
