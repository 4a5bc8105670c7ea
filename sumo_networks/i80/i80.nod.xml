<?xml version="1.0" encoding="UTF-8"?>
<!-- I-80 eastbound study area (NGSIM, Emeryville CA) in the NGSIM frame, metres.
     SUMO x = NGSIM Local_Y (longitudinal, from the study area's entry edge);
     SUMO y = -NGSIM Local_X (lateral: 0 at the left road edge, negative to the right).
     Node positions are on the mainline's left edge (y = 0); edges carry spreadType="right"
     so lanes extend to the right of the node line, as the NGSIM lateral axis does. -->
<nodes>
    <node id="upstream"   x="-150.0" y="0.0" type="priority"/>
    <node id="entry"      x="0.0"    y="0.0" type="priority"/>
    <node id="merge_end"  x="213.36" y="0.0" type="priority"/>
    <node id="exit"       x="503.0"  y="0.0" type="priority"/>
    <node id="downstream" x="653.0"  y="0.0" type="priority"/>
    <node id="ramp_start" x="-150.0" y="-50.0" type="priority"/>
</nodes>
