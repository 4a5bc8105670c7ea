<?xml version="1.0" encoding="UTF-8"?>
<!-- Lane widths 3.66 m (12 ft). SUMO lane index 0 is the rightmost lane.
     i80_merge has seven lanes: index 0 is the Powell Street acceleration lane (NGSIM lane 7),
     indices 1..6 are NGSIM lanes 6..1. On the six-lane edges, sumo_index = 6 - NGSIM Lane_ID.
     powell_ramp's shape is its lane's left edge (spreadType="right"). From x = 12.55 m on it is
     the CAD's ramp left boundary (sisl/NGSIM.jl boundaries80.txt, BOUNDARY 2, projected into the
     network frame by sumo_networks.cad); upstream of that, where the CAD has no ramp, it is drawn
     by hand. It ends at the mainline's right edge (y = -21.96 m) at ramp_join, so its lane joins
     from the right instead of cutting across the mainline. -->
<edges>
    <edge id="i80_up"    from="upstream"  to="ramp_join"  numLanes="6" speed="29.06" width="3.66" spreadType="right" priority="10"/>
    <edge id="i80_merge" from="ramp_join" to="merge_end"  numLanes="7" speed="29.06" width="3.66" spreadType="right" priority="10"/>
    <edge id="i80_main"  from="merge_end" to="exit"       numLanes="6" speed="29.06" width="3.66" spreadType="right" priority="10"/>
    <edge id="i80_down"  from="exit"      to="downstream" numLanes="6" speed="29.06" width="3.66" spreadType="right" priority="10"/>
    <edge id="powell_ramp" from="ramp_start" to="ramp_join" numLanes="1" speed="20.0" width="3.66" spreadType="right" priority="5"
          shape="-150.0,-48.0 -100.0,-39.5 -50.0,-33.2 0.0,-29.77 12.55,-29.28 46.27,-27.97 70.74,-26.35 87.26,-25.76 103.88,-25.19 120.48,-24.58 137.10,-23.92 142.33,-23.67 180.9,-21.96"/>
</edges>
