"""The SUMO network `sumo_networks/i80` against the real road's CAD lane lines.

Fits the state-plane -> NGSIM local transform on the real rows of one vehicle (both frames on
every row), projects sisl/NGSIM.jl's I-80 boundaries and centre lines into the network frame,
and prints: the fit and its residuals; how straight the projected lines are; whether real
trajectories follow the CAD's bend (they do not: NGSIM's Local frame follows the road); per CAD
line, its distance from the nearest network lane edge; lane widths; lane counts per section of x;
where the Powell Street ramp joins and where its acceleration lane ends. Writes a plot of the
projected lines over the network's lane edges.

    .venv/bin/python benchmarks/check_network_geometry.py [--out /tmp/check_network_geometry.png]

Inputs default to the real fixtures in tests/data/ (see its README for provenance).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
import sumolib

import sumo_networks as net
from sumo_networks import cad

DATA = Path(__file__).resolve().parents[1] / "tests" / "data"
STUDY = (0.0, net.STUDY_LENGTH_M)


def network_lanes(net_file: Path, internal: bool = False) -> list[tuple[str, list, float]]:
    """``(lane_id, shape, width)`` of every lane (junction-internal ones too with ``internal``)."""
    network = sumolib.net.readNet(str(net_file), withInternal=internal)
    return [(lane.getID(), lane.getShape(), lane.getWidth())
            for e in network.getEdges(withInternal=internal) for lane in e.getLanes()]


def lanes_covering(lanes, x: float) -> list[str]:
    """Ids of the lanes whose shape spans ``x`` (half-open: from its first x, short of its last)."""
    out = []
    for lane_id, shape, _ in lanes:
        xs = [p[0] for p in shape]
        if min(xs) <= x < max(xs):
            out.append(lane_id)
    return out


def sections(xs: np.ndarray, values: np.ndarray) -> list[tuple[float, float, str]]:
    """Runs of equal values along xs, as (x_from, x_to, value)."""
    out, start = [], 0
    for i in range(1, xs.size + 1):
        if i == xs.size or values[i] != values[start]:
            out.append((float(xs[start]), float(xs[i - 1]), str(values[start])))
            start = i
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--raw", type=Path, default=DATA / "i80-0515-0530-vehicle3.txt")
    ap.add_argument("--boundaries", type=Path, default=DATA / "boundaries80.txt")
    ap.add_argument("--centerlines", type=Path, default=DATA / "centerlines80.txt")
    ap.add_argument("--scene", type=Path, default=DATA / "crash-scene-ego242.parquet",
                    help="cleaned real trajectories far downstream, to test which frame the data uses")
    ap.add_argument("--net", type=Path, default=net.I80_NET)
    ap.add_argument("--out", type=Path, default=Path("/tmp/check_network_geometry.png"))
    args = ap.parse_args(argv)

    # 1. the fit
    raw = cad.read_raw_txt(args.raw)
    src = np.column_stack([raw["Global_X"], raw["Global_Y"]])
    dst = np.column_stack([raw["Local_X"], raw["Local_Y"]])
    fit = cad.fit_transform(src, dst)
    refl = cad.fit_transform(src, dst, reflect=True)
    sim = cad.fit_transform(src, dst, scale=True)
    halves = [cad.fit_transform(src[s], dst[s]).angle_deg for s in (slice(0, 50), slice(50, None))]
    spread = np.linalg.svd(src - src.mean(axis=0), compute_uv=False)
    print(f"== Fit: state plane -> local, {len(src)} rows of vehicle {int(raw['Vehicle_ID'][0])} "
          f"(Local_Y {raw['Local_Y'].min():.1f}-{raw['Local_Y'].max():.1f} ft, one lane)")
    print(f"rotation {fit.angle_deg:.4f} deg (proper), translation {fit.translation.round(3)} ft")
    for name, f in (("rigid", fit), ("reflected", refl), ("similarity", sim)):
        mx = np.abs(f.residuals).max(axis=0)
        mm = f.rms * net.FT_TO_M * 1000
        print(f"  {name:10s} scale {f.scale:.6f}  residual rms Local_X {f.rms[0]:.4f} ft ({mm[0]:.1f} mm), "
              f"Local_Y {f.rms[1]:.4f} ft ({mm[1]:.1f} mm); max {mx[0]:.4f} / {mx[1]:.4f} ft")
    dtheta = np.radians(abs(halves[0] - halves[1]))
    print(f"  spread of the points: {spread[0]:.1f} ft along, {spread[1]:.2f} ft across (singular values)")
    print(f"  rotation from each half of the rows: {halves[0]:.4f} / {halves[1]:.4f} deg: "
          f"{dtheta * net.STUDY_LENGTH_M:.2f} m lateral over the study length")

    proj = cad.project_i80(args.raw, args.boundaries, args.centerlines)
    rigid, straight = proj.rigid, proj.straight

    # 2. the sample against the CAD lanes
    veh = cad.state_plane_to_network(fit, src)
    print("\n== The sample vehicle against the projected CAD lanes")
    lines_y = {k: cad.lateral_at(rigid[k], veh[:, 0]) for k in (*cad.MAINLINE_LINES, "BOUNDARY 1")}
    order = [*cad.MAINLINE_LINES, "BOUNDARY 1"]
    ys = np.array([lines_y[k] for k in order])
    cad_lane = (ys > veh[:, 1]).sum(axis=0)  # lines left of the vehicle
    print(f"  Lane_ID {sorted(set(raw['Lane_ID'].astype(int)))}; CAD lane {sorted(set(cad_lane))}; "
          f"straight-network lane {sorted(set(net.lane_from_y(-raw['Local_X'] * net.FT_TO_M)))}")
    centre = cad.lateral_at(rigid["centerline3"], veh[:, 0])
    print(f"  offset from the CAD lane-3 centre line: {np.mean(veh[:, 1] - centre):+.2f} m "
          f"(network lane centre: {np.mean(veh[:, 1] - net.lane_center_y(3)):+.2f} m)")

    # 3. straightness
    print(f"\n== Straightness over x in [0, {net.STUDY_LENGTH_M:.0f}] m (network metres)")
    print(f"{'line':12s} {'role':58s} {'rigid: level dev':>16s} {'line dev':>9s} {'slope':>8s} "
          f"{'straightened: level dev':>24s}")
    for k, role in cad.I80_LINES.items():
        r, s = cad.straightness(rigid[k], *STUDY), cad.straightness(straight[k], *STUDY)
        if np.isfinite(r["level_dev"]):
            print(f"{k:12s} {role:58s} {r['level_dev']:16.2f} {r['line_dev']:9.2f} {r['slope']:8.4f} "
                  f"{s['level_dev']:24.2f}   (x {r['x_lo']:.0f}-{r['x_hi']:.0f})")
    early = cad.straightness(rigid["BOUNDARY 7"], 0.0, 180.0)
    print(f"  x in [0, 180] m, rigid: lane line 5|6 slope {early['slope']:.5f} (the fit's rotation against the "
          f"road: {np.degrees(np.arctan(early['slope'])):.3f} deg), level dev {early['level_dev']:.2f} m")

    # 4. which frame the data uses
    scene = None
    if args.scene.exists():
        d = pd.read_parquet(args.scene)
        x, y = d["x_m"].to_numpy(), d["y_m"].to_numpy()
        scene = (x, y)
        print(f"\n== Which frame real data uses: {args.scene.name}, {len(d)} rows, x {x.min():.0f}-{x.max():.0f} m")
        for name, lines in (("rigid", rigid), ("straightened", straight)):
            left = cad.lateral_at(lines["BOUNDARY 8"], x)
            right = cad.lateral_at(lines["BOUNDARY 11"], x)
            inside = (y <= left + 0.3) & (y >= right - 0.3)
            print(f"  {name:12s}: {inside.sum()} of {len(y)} rows inside the CAD road (0.3 m margin); "
                  f"farthest right of it {np.nanmax(right - y):.2f} m")
        slopes = [np.polyfit(g["x_m"], g["y_m"], 1)[0] for _, g in d.groupby("vehicle_id")
                  if np.ptp(g["x_m"]) > 20.0]
        bend = cad.straightness(rigid["centerline4"], x.min(), x.max())["slope"]
        print(f"  {len(slopes)} vehicles driving > 20 m: |dy/dx| <= {np.max(np.abs(slopes)):.4f}; "
              f"the CAD lanes there (rigid frame): dy/dx = {bend:.4f}")

    # 5. the network against the CAD, road-following frame
    all_lanes = network_lanes(args.net, internal=True)  # junction lanes fill the gaps between edges
    sides = cad.network_sides(all_lanes)
    xs = np.arange(STUDY[0], STUDY[1] + 1e-9, 0.5)
    geo = cad.merge_geometry(straight)
    print("\n== Each CAD line against the nearest network lane edge (straightened frame, x in the study area)")
    print(f"{'line':12s} {'x from':>7s} {'x to':>7s} {'max |dy|':>9s} {'at x':>7s} {'mean dy':>8s}  "
          "nearest network edges")
    for k in cad.I80_LINES:
        d, names = cad.nearest_side(straight[k], sides, xs)
        ok = np.isfinite(d)
        if not ok.any():
            continue
        i = np.nanargmax(np.abs(d))
        used = sorted(set(names[ok]), key=lambda n: list(sides).index(n))
        print(f"{k:12s} {xs[ok][0]:7.1f} {xs[ok][-1]:7.1f} {abs(d[i]):9.2f} {xs[i]:7.1f} {np.nanmean(d):+8.2f}  "
              f"{', '.join(used)}")
    taper = (xs >= geo["join_x"]) & (xs <= geo["taper_end_x"])
    d, _ = cad.nearest_side(straight["BOUNDARY 11"], sides, xs)
    j = np.nanargmax(np.where(taper, np.nan, np.abs(d)))
    print(f"  BOUNDARY 11 over the merge taper (x {geo['join_x']:.1f}-{geo['taper_end_x']:.1f}): "
          f"max |dy| {np.nanmax(np.abs(d[taper])):.2f} m; elsewhere {abs(d[j]):.2f} m (at x {xs[j]:.1f})")

    # 6. widths
    print("\n== Lane widths (m), straightened frame, x in the study area: CAD min / mean / max vs network")
    widths = {f"lane {i + 1}": (*cad.MAINLINE_LINES, "right edge")[i:i + 2] for i in range(6)}
    y_of = {k: cad.lateral_at(straight[k], xs) for k in (*cad.MAINLINE_LINES, "BOUNDARY 1", "BOUNDARY 2",
                                                          "BOUNDARY 11")}
    y_of["right edge"] = np.where(np.isfinite(y_of["BOUNDARY 1"]), y_of["BOUNDARY 1"],
                                  np.where(xs > geo["taper_end_x"], y_of["BOUNDARY 11"], np.nan))
    rows = [(name, y_of[a] - y_of[b]) for name, (a, b) in widths.items()]
    lane6 = rows.pop()[1]
    rows.append(("lane 6, to the join", np.where(xs <= geo["join_x"], lane6, np.nan)))
    rows.append(("lane 6, past the taper", np.where(xs > geo["taper_end_x"], lane6, np.nan)))
    rows.append(("ramp (beside lane 6)", y_of["BOUNDARY 2"] - y_of["BOUNDARY 11"]))
    network = sumolib.net.readNet(str(args.net))
    w_net = {lane.getWidth() for e in network.getEdges() for lane in e.getLanes()}
    for name, w in rows:
        print(f"  {name:22s} {np.nanmin(w):5.2f} / {np.nanmean(w):5.2f} / {np.nanmax(w):5.2f}   network "
              f"{', '.join(f'{v:.2f}' for v in sorted(w_net))}")
    print("  (between the join and the taper's end lane 6 is wider: see BOUNDARY 11 above and the ramp below)")

    # 7. lane counts
    main_n, ramp_n = cad.i80_lane_counts(straight, xs)
    cad_count = np.array([f"{m}" + (f" + ramp {r}" if r else "") for m, r in zip(main_n, ramp_n)])
    ramp_cover = (xs >= 12.55)  # the CAD's ramp lines start at x = 12.6 m
    net_count = []
    for x in xs:
        on = lanes_covering(all_lanes, x)
        ramp = sum(1 for n in on if n.startswith(net.EDGE_RAMP))
        net_count.append(f"{len(on) - ramp}" + (f" + ramp {ramp}" if ramp else ""))
    net_count = np.array(net_count)
    print("\n== Lane count per section of x (mainline + ramp beside it)")
    print("  CAD:     " + "; ".join(f"[{a:.1f}, {b:.1f}] {v}" for a, b, v in sections(xs, cad_count)))
    print("  network: " + "; ".join(f"[{a:.1f}, {b:.1f}] {v}" for a, b, v in sections(xs, net_count)))
    print("  (the CAD has no ramp lines upstream of x = 12.6 m; the network's counts include the lanes inside its "
          "junctions, which reach 0.5-1.5 m either side of a node)")
    agree = (cad_count == net_count) | ~ramp_cover
    print(f"  the counts agree on {agree.mean() * 100:.1f} % of the study length")

    # 8. ramp join and acceleration-lane end
    print("\n== The Powell Street ramp")
    print(f"  joins (end of the ramp | lane 6 line): CAD x = {geo['join_x']:.2f} m; network RAMP_JOIN_X_M = "
          f"{net.RAMP_JOIN_X_M} m")
    print(f"  acceleration lane: CAD taper narrower than half a lane from x = {geo['half_lane_x']:.1f} m, "
          f"gone (< 0.3 m) from x = {geo['taper_end_x']:.1f} m; network MERGE_END_X_M = {net.MERGE_END_X_M} m")

    # 9. plot
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(14, 8), sharex=True)
    for ax, lines, title in ((axes[0], rigid, "CAD, rigid projection (fitted on vehicle 3)"),
                             (axes[1], straight, "CAD, road-following frame (the frame of NGSIM's Local_X)")):
        drawn = [line for n, line in sides.items() if not n.startswith(":")]
        for i, line in enumerate(drawn):
            ax.plot(line[:, 0], line[:, 1], color="0.6", lw=0.8, label=None if i else "network lane edges")
        for i, (k, line) in enumerate(lines.items()):
            if k.startswith("BOUNDARY"):
                ax.plot(line[:, 0], line[:, 1], color="C3", lw=1.2, label="CAD boundaries" if i == 0 else None)
        ax.plot(veh[:, 0], veh[:, 1], color="C0", lw=3, label="vehicle 3 (real rows)")
        if scene is not None:
            ax.plot(scene[0], scene[1], ",", color="C1", label=f"{args.scene.name} (real, cleaned)")
        ax.axvline(net.RAMP_JOIN_X_M, color="C2", ls=":", lw=1)
        ax.axvline(net.MERGE_END_X_M, color="C2", ls="--", lw=1)
        ax.set_xlim(-20, net.STUDY_LENGTH_M + 20)
        ax.set_ylim(-36, 12)
        ax.set_ylabel("y (m)")
        ax.set_title(title)
        ax.legend(loc="upper left", fontsize=8)
    axes[1].set_xlabel("x (m); dotted: RAMP_JOIN_X_M, dashed: MERGE_END_X_M")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print(f"\nplot: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
