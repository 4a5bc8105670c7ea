<?xml version="1.0" encoding="UTF-8"?>
<!-- Lane widths 3.66 m (12 ft). SUMO lane index 0 is the rightmost lane.
     i80_merge has seven lanes: index 0 is the Powell Street acceleration lane (NGSIM lane 7),
     indices 1..6 are NGSIM lanes 6..1. On the six-lane edges, sumo_index = 6 - NGSIM Lane_ID.
     The ramp's shape ends at the mainline's right edge (y = -21.96 m) so its lane joins from the
     right instead of cutting across the mainline. -->
<edges>
    <edge id="i80_up"    from="upstream"  to="entry"      numLanes="6" speed="29.06" width="3.66" spreadType="right" priority="10"/>
    <edge id="i80_merge" from="entry"     to="merge_end"  numLanes="7" speed="29.06" width="3.66" spreadType="right" priority="10"/>
    <edge id="i80_main"  from="merge_end" to="exit"       numLanes="6" speed="29.06" width="3.66" spreadType="right" priority="10"/>
    <edge id="i80_down"  from="exit"      to="downstream" numLanes="6" speed="29.06" width="3.66" spreadType="right" priority="10"/>
    <edge id="powell_ramp" from="ramp_start" to="entry" numLanes="1" speed="20.0" width="3.66" spreadType="right" priority="5"
          shape="-150.0,-50.0 -60.0,-30.0 -20.0,-23.79 0.0,-21.96"/>
</edges>
