"""The committed I-80 network matches the documented geometry and loads in SUMO."""

import shutil
import subprocess
from pathlib import Path

import numpy as np
import sumolib

import sumo_networks as net


def test_lane_centres_follow_ngsim_frame():
    network = sumolib.net.readNet(str(net.I80_NET))
    main = network.getEdge(net.EDGE_MAIN)
    assert main.getLaneNumber() == 6
    for lane_id in range(1, 7):
        lane = main.getLane(int(net.sumo_lane_index(lane_id, 300.0)))
        ys = [p[1] for p in lane.getShape()]
        assert np.allclose(ys, net.lane_center_y(lane_id), atol=1e-2)
        assert abs(lane.getWidth() - net.LANE_WIDTH_M) < 1e-6
    merge = network.getEdge(net.EDGE_MERGE)
    assert merge.getLaneNumber() == 7
    assert net.edge_at(200.0, net.RAMP_LANE_ID) == net.EDGE_MERGE
    accel_lane = merge.getLane(int(net.sumo_lane_index(net.RAMP_LANE_ID, 200.0)))
    assert np.allclose([p[1] for p in accel_lane.getShape()], net.lane_center_y(7), atol=1e-2)
    # the acceleration lane ends at the merge: it has no successor on i80_main
    assert not accel_lane.getOutgoing()
    # upstream of the join, lane 7 is the ramp's own edge, right of lane 6 with a gore between them
    assert net.edge_at(100.0, net.RAMP_LANE_ID) == net.EDGE_RAMP and net.edge_at(100.0, 6) == net.EDGE_UP
    assert net.sumo_lane_index(net.RAMP_LANE_ID, 100.0) == 0
    assert net.sumo_lane_index(net.RAMP_LANE_ID, net.MERGE_END_X_M + 1.0) == -1
    ramp_lane = network.getEdge(net.EDGE_RAMP).getLane(0)
    shape = np.asarray(ramp_lane.getShape())
    beside = (shape[:, 0] > 0.0) & (shape[:, 0] < net.RAMP_JOIN_X_M - 5.0)
    assert (shape[beside, 1] + 0.5 * ramp_lane.getWidth() < -6 * net.LANE_WIDTH_M).all()


def test_transforms_round_trip():
    x_m, y_m = net.ngsim_to_network([6.0, 42.0], [0.0, 1650.0])
    assert np.allclose(x_m, [0.0, 1650 * 0.3048])
    assert np.allclose(y_m, [-6 * 0.3048, -42 * 0.3048])
    lx, ly = net.network_to_ngsim(x_m, y_m)
    assert np.allclose(lx, [6.0, 42.0]) and np.allclose(ly, [0.0, 1650.0])
    h = np.array([0.0, 0.3, -0.2])
    assert np.allclose(net.sumo_angle_to_heading(net.heading_to_sumo_angle(h)), h)
    assert net.heading_to_sumo_angle(0.0) == 90.0  # driving along +x is due east in SUMO


def test_rebuild_reproduces_committed_network(tmp_path):
    src = Path(net.I80_DIR)
    for f in ("i80.nod.xml", "i80.edg.xml", "i80.con.xml", "build.sh"):
        shutil.copy(src / f, tmp_path / f)
    import os

    import sumo
    env = dict(os.environ, NETCONVERT=str(Path(sumo.SUMO_HOME) / "bin" / "netconvert"))
    subprocess.run(["bash", str(tmp_path / "build.sh")], check=True, capture_output=True, env=env)
    rebuilt = sumolib.net.readNet(str(tmp_path / "i80.net.xml"))
    committed = sumolib.net.readNet(str(net.I80_NET))
    for edge in committed.getEdges():
        other = rebuilt.getEdge(edge.getID())
        assert [lane.getShape() for lane in edge.getLanes()] == [lane.getShape() for lane in other.getLanes()]


def test_sumo_runs_the_config_without_warnings():
    import sumo
    sumo_bin = Path(sumo.SUMO_HOME) / "bin" / "sumo"
    res = subprocess.run([str(sumo_bin), "-c", str(net.I80_SUMOCFG), "--end", "5"],
                         capture_output=True, text=True, check=True)
    assert "Warning" not in res.stderr and "Error" not in res.stderr


def test_lane_from_y_boundaries_belong_to_the_lane_on_the_right():
    from preprocessing.grouped import Groups
    from preprocessing.steps import lanes_from_position

    k = np.arange(0, 8)
    on_line = -k * net.LANE_WIDTH_M
    assert (net.lane_from_y(on_line) == k + 1).all()            # y = 0 is lane 1, y = -W lane 2, ...
    assert (net.lane_from_y(on_line + 1e-9) == k).all()         # just left of a line: the lane to its left
    assert (net.lane_from_y(net.lane_center_y(np.arange(1, 8))) == np.arange(1, 8)).all()
    # the pipeline's lanes (no hysteresis) use the same convention: lane 7 is the ramp on the merge
    y = on_line[1:7]
    g = Groups.from_ids(np.arange(y.size))
    assert (lanes_from_position(np.full(y.size, 100.0), y, g, 0.0) == [2, 3, 4, 5, 6, 7]).all()
    assert (lanes_from_position(np.full(y.size, 300.0), y, g, 0.0) == [2, 3, 4, 5, 6, 9]).all()
