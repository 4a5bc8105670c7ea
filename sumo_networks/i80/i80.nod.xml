<?xml version="1.0" encoding="UTF-8"?>
<!-- I-80 eastbound study area (NGSIM, Emeryville CA) in the NGSIM frame, metres.
     SUMO x = NGSIM Local_Y (longitudinal, from the study area's entry edge);
     SUMO y = -NGSIM Local_X (lateral: 0 at the left road edge, negative to the right).
     Node positions are on the mainline's left edge (y = 0); edges carry spreadType="right"
     so lanes extend to the right of the node line, as the NGSIM lateral axis does.
     ramp_join (x = 180.9 m) is where the CAD lane lines put the end of the gore between the
     Powell Street ramp and lane 6; merge_end (x = 236.5 m) is where the CAD's merge taper is
     down to half a lane (docs/env.md, "The network against the CAD lane lines"). Its junction
     has a 1 m custom shape so that the acceleration lane stops at x = 236.0 m (netconvert's own
     shape would end it 4 m short of the node). -->
<nodes>
    <node id="upstream"   x="-150.0" y="0.0" type="priority"/>
    <node id="ramp_join"  x="180.9"  y="0.0" type="priority"/>
    <node id="merge_end"  x="236.5"  y="0.0" type="priority" shape="236.0,0.0 237.0,0.0 237.0,-25.62 236.0,-25.62"/>
    <node id="exit"       x="503.0"  y="0.0" type="priority"/>
    <node id="downstream" x="653.0"  y="0.0" type="priority"/>
    <node id="ramp_start" x="-150.0" y="-48.0" type="priority"/>
</nodes>
