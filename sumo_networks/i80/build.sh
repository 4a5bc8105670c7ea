#!/usr/bin/env bash
# Rebuilds i80.net.xml from the plain-XML sources with SUMO's netconvert.
# Uses the netconvert of the eclipse-sumo package when no other is on PATH.
set -euo pipefail
cd "$(dirname "$0")"
NETCONVERT="${NETCONVERT:-$(command -v netconvert || "${PYTHON:-python3}" -c 'import sumo, os; print(os.path.join(sumo.SUMO_HOME, "bin", "netconvert"))')}"
"$NETCONVERT" \
  --node-files i80.nod.xml --edge-files i80.edg.xml --connection-files i80.con.xml \
  --offset.disable-normalization true \
  --no-turnarounds true \
  --junctions.corner-detail 0 \
  --default.lanewidth 3.66 \
  --output-file i80.net.xml.tmp
mv i80.net.xml.tmp i80.net.xml
echo "wrote $(pwd)/i80.net.xml"
