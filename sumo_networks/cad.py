"""The I-80 CAD lane lines against the NGSIM frames: read them, fit the state-plane -> local
transform from real rows, and project.

Frames and units
----------------
* **State plane**: NGSIM ``Global_X``/``Global_Y`` and the CAD files, international feet, NAD83
  California State Plane zone 3 (EPSG:2227); X east, Y north.
* **Local**: NGSIM ``Local_X`` (lateral, feet, growing to the right of the direction of travel)
  and ``Local_Y`` (longitudinal, feet, from the study area's entry edge). Both are right-handed
  with the state plane (X right of Y), so the transform between them is a proper rotation.
* **Network**: metres, ``x_m = Local_Y * 0.3048``, ``y_m = -Local_X * 0.3048``
  (:func:`sumo_networks.ngsim_to_network`).

The CAD files (``boundaries80.txt``, ``centerlines80.txt``, from sisl/NGSIM.jl) hold polylines:
a ``BOUNDARIES`` or ``CENTERLINES`` line, a count, then per polyline either a ``BOUNDARY k`` line or a
``CENTERLINE`` line followed by its name, the number of points, and one ``x y`` pair per line.

:func:`road_frame` builds a second, road-following projection (arc length along a reference
line, offset across it) for comparing widths where the road bends. The network-side helpers
(:func:`network_sides`, :func:`nearest_side`) take lane shapes and widths as plain arrays, so this
module needs only numpy (callers read the ``.net.xml`` with sumolib).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ngsim_gail.base.schema import RAW_COLUMNS

from . import LANE_WIDTH_M, MAINLINE_LANES, ngsim_to_network


def read_polylines(path: str | Path) -> dict[str, np.ndarray]:
    """The polylines of a CAD file as ``{name: (n, 2) array of state-plane feet}``, in file order.

    Boundaries are named ``"BOUNDARY k"`` as in the file, centre lines by their own name line
    (``"centerline1"``, ``"onramp"``, ...). Raises ``ValueError`` on a malformed file.
    """
    lines = [ln.strip() for ln in Path(path).read_text().splitlines()]
    lines = [ln for ln in lines if ln]
    if not lines or lines[0] not in ("BOUNDARIES", "CENTERLINES"):
        raise ValueError(f"{path}: expected a BOUNDARIES or CENTERLINES line first")
    count, i, out = int(lines[1]), 2, {}
    for _ in range(count):
        name = lines[i]
        i += 1
        if name == "CENTERLINE":
            name = lines[i]
            i += 1
        n = int(lines[i])
        i += 1
        pts = np.array([[float(v) for v in ln.split()[:2]] for ln in lines[i:i + n]], dtype=float)
        if pts.shape != (n, 2):
            raise ValueError(f"{path}: polyline {name!r} has {pts.shape[0]} points, expected {n}")
        out[name] = pts
        i += n
    return out


def read_raw_txt(path: str | Path) -> dict[str, np.ndarray]:
    """The columns of a raw 18-column NGSIM TXT file as ``{column name: float array}`` (units as
    in the file: feet, ms, ft/s). Tolerates trailing spaces, lost padding and no final newline."""
    data = np.loadtxt(path, ndmin=2)
    if data.shape[1] != len(RAW_COLUMNS):
        raise ValueError(f"{path}: {data.shape[1]} columns, expected {len(RAW_COLUMNS)}")
    return dict(zip(RAW_COLUMNS, data.T))


@dataclass(frozen=True)
class Similarity2D:
    """``dst = scale * rotation @ src + translation`` for points as rows (feet in, feet out).

    ``rotation`` is 2x2 orthonormal (determinant -1 for a reflection). The fit's diagnostics are
    carried along: ``residuals`` (n, 2) = fitted - target, in the target's units.
    """

    rotation: np.ndarray
    translation: np.ndarray
    scale: float
    residuals: np.ndarray

    def apply(self, points) -> np.ndarray:
        """Map ``(n, 2)`` points (state-plane feet) to the target frame (local feet)."""
        p = np.asarray(points, dtype=float)
        return self.scale * p @ self.rotation.T + self.translation

    @property
    def angle_deg(self) -> float:
        """Rotation angle, degrees counter-clockwise (of the proper part, for a reflection)."""
        r = self.rotation
        return float(np.degrees(np.arctan2(r[1, 0], r[0, 0])))

    @property
    def reflected(self) -> bool:
        return bool(np.linalg.det(self.rotation) < 0)

    @property
    def rms(self) -> np.ndarray:
        """Root-mean-square residual per target axis (target units)."""
        return np.sqrt(np.mean(self.residuals ** 2, axis=0))


def fit_transform(src, dst, *, reflect: bool | None = False, scale: bool = False) -> Similarity2D:
    """Least-squares rigid (optionally similarity, optionally reflecting) 2-D transform taking
    ``src`` points to ``dst`` points (Kabsch / Umeyama).

    ``src``, ``dst``: ``(n, 2)`` arrays, here state-plane feet and local feet. ``reflect=False``:
    a proper rotation (det +1); ``True``: a reflection (det -1); ``None``: whichever fits better.
    With ``scale=False`` the scale is fixed at 1, else fitted.
    """
    p = np.asarray(src, dtype=float)
    q = np.asarray(dst, dtype=float)
    if p.shape != q.shape or p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 2:
        raise ValueError("src and dst must be (n, 2) arrays with the same n >= 2")
    pm, qm = p.mean(axis=0), q.mean(axis=0)
    pc, qc = p - pm, q - qm
    u, sv, vt = np.linalg.svd(pc.T @ qc)
    best = None
    for d in {False: (1.0,), True: (-1.0,), None: (1.0, -1.0)}[reflect]:
        # the proper solution has det(R) = +1; d flips the last singular direction
        sign = np.sign(np.linalg.det(u @ vt)) * d
        flip = np.diag([1.0, sign])
        rot = (u @ flip @ vt).T
        s = float((sv * np.diag(flip)).sum() / (pc ** 2).sum()) if scale else 1.0
        t = qm - s * rot @ pm
        fit = Similarity2D(rot, t, s, s * p @ rot.T + t - q)
        if best is None or (fit.residuals ** 2).sum() < (best.residuals ** 2).sum():
            best = fit
    return best


def fit_state_plane_to_local(raw: dict[str, np.ndarray], **kwargs) -> Similarity2D:
    """:func:`fit_transform` from the rows' ``(Global_X, Global_Y)`` to ``(Local_X, Local_Y)``, feet."""
    src = np.column_stack([raw["Global_X"], raw["Global_Y"]])
    dst = np.column_stack([raw["Local_X"], raw["Local_Y"]])
    return fit_transform(src, dst, **kwargs)


def state_plane_to_network(transform: Similarity2D, points) -> np.ndarray:
    """State-plane feet -> network metres ``(n, 2)`` through local feet and
    :func:`sumo_networks.ngsim_to_network`."""
    local = transform.apply(points)
    x_m, y_m = ngsim_to_network(local[:, 0], local[:, 1])
    return np.column_stack([x_m, y_m])


def lateral_at(polyline, x) -> np.ndarray:
    """Lateral coordinate of an ``(n, 2)`` polyline (any one frame, e.g. network metres) at the
    longitudinal positions ``x``: linear interpolation, NaN outside the polyline's x range. The
    polyline must run monotonically in x (as the CAD lines do in the study area)."""
    pl = np.asarray(polyline, dtype=float)
    order = np.argsort(pl[:, 0])
    return np.interp(np.asarray(x, dtype=float), pl[order, 0], pl[order, 1], left=np.nan, right=np.nan)


def straightness(polyline, x_lo: float, x_hi: float, step: float = 1.0) -> dict[str, float]:
    """How straight and how level a polyline is over ``[x_lo, x_hi]`` (metres in, metres out).

    ``level_dev``: max |y - y(x_lo)|, the deviation from the straight line parallel to x through its
    first point (what a straight network edge would need); ``line_dev``: max |residual| from its own
    least-squares line (curvature alone); ``slope``: that line's dy/dx. Computed on a ``step`` grid
    over the part of ``[x_lo, x_hi]`` the polyline covers; ``x_lo``/``x_hi`` in the result are that part.
    """
    xs = np.arange(x_lo, x_hi + 1e-9, step)
    ys = lateral_at(polyline, xs)
    ok = np.isfinite(ys)
    xs, ys = xs[ok], ys[ok]
    if xs.size < 2:
        return {"x_lo": np.nan, "x_hi": np.nan, "level_dev": np.nan, "line_dev": np.nan, "slope": np.nan}
    slope, icpt = np.polyfit(xs, ys, 1)
    return {"x_lo": float(xs[0]), "x_hi": float(xs[-1]), "level_dev": float(np.abs(ys - ys[0]).max()),
            "line_dev": float(np.abs(ys - (slope * xs + icpt)).max()), "slope": float(slope)}


def road_frame(reference, points) -> np.ndarray:
    """Project ``(n, 2)`` points onto a reference polyline (same frame and units, e.g. network
    metres): returns ``(n, 2)`` of ``(s, d)``, ``s`` the arc length along the reference from its
    first point to the foot of the perpendicular, ``d`` the signed distance (positive to the left
    of the reference's direction). The nearest segment wins; beyond the ends the end segments
    are extended. Perpendicular distances between lines measured this way are independent of
    any rotation or bend of the frame they were given in.
    """
    ref = np.asarray(reference, dtype=float)
    p = np.atleast_2d(np.asarray(points, dtype=float))
    a, b = ref[:-1], ref[1:]
    seg = b - a
    length = np.hypot(seg[:, 0], seg[:, 1])
    u = seg / length[:, None]
    s0 = np.concatenate([[0.0], np.cumsum(length)[:-1]])
    r = p[:, None, :] - a[None, :, :]
    along = r[..., 0] * u[:, 0] + r[..., 1] * u[:, 1]
    across = r[..., 1] * u[:, 0] - r[..., 0] * u[:, 1]
    lo = np.full(len(length), 0.0)
    hi = length.copy()
    lo[0], hi[-1] = -np.inf, np.inf            # extend the first and last segments
    clamped = np.clip(along, lo, hi)
    dist = np.hypot(along - clamped, across)
    k = np.argmin(dist, axis=1)
    rows = np.arange(p.shape[0])
    return np.column_stack([s0[k] + along[rows, k], across[rows, k]])


def straightened(reference, points, anchor) -> np.ndarray:
    """``points`` in the road-following frame of ``reference`` (all ``(n, 2)``, one frame and
    unit, e.g. rigidly projected network metres): ``x = s - s_a + x_a``, ``y = d - d_a + y_a``
    with ``(s, d)`` from :func:`road_frame` and ``a`` the ``anchor`` point. At the anchor, and
    wherever the reference is straight and parallel to x, this frame equals the input frame; where
    the reference bends, lines parallel to it come out straight and level.
    """
    anchor = np.asarray(anchor, dtype=float).reshape(1, 2)
    sd_a = road_frame(reference, anchor)[0]
    sd = road_frame(reference, points)
    return np.column_stack([sd[:, 0] - sd_a[0] + anchor[0, 0], sd[:, 1] - sd_a[1] + anchor[0, 1]])


def lane_sides(shape, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Left and right edges ``(n, 2)`` of a lane with centre line ``shape`` ``(n, 2)`` and
    ``width`` (metres): the centre line offset by half the width along each vertex's normal
    (the mean of its segments' normals; left = counter-clockwise of the direction)."""
    c = np.asarray(shape, dtype=float)
    keep = np.r_[True, np.hypot(*np.diff(c, axis=0).T) > 1e-9]  # repeated points have no direction
    c = c[keep]
    if len(c) < 2:
        raise ValueError("a lane shape needs two distinct points")
    seg = np.diff(c, axis=0)
    seg /= np.hypot(seg[:, 0], seg[:, 1])[:, None]
    normal_seg = np.column_stack([-seg[:, 1], seg[:, 0]])
    normal = np.vstack([normal_seg[:1], normal_seg[:-1] + normal_seg[1:], normal_seg[-1:]])
    normal /= np.hypot(normal[:, 0], normal[:, 1])[:, None]
    return c + 0.5 * width * normal, c - 0.5 * width * normal


# ---------------------------------------------------------------------------------------------
# The I-80 files

I80_LINES = {
    "BOUNDARY 8": "left edge",
    "BOUNDARY 4": "lane 1 | lane 2",
    "BOUNDARY 3": "lane 2 | lane 3",
    "BOUNDARY 5": "lane 3 | lane 4",
    "BOUNDARY 6": "lane 4 | lane 5",
    "BOUNDARY 7": "lane 5 | lane 6",
    "BOUNDARY 1": "right edge of lane 6, up to the ramp join",
    "BOUNDARY 2": "ramp, left edge (the gore's right side)",
    "BOUNDARY 11": "ramp, right edge; downstream of the join the right edge of lane 6",
    "BOUNDARY 9": "off-ramp (downstream of the study area)",
    "BOUNDARY 10": "off-ramp (downstream of the study area)",
}
"""What each polyline of ``boundaries80.txt`` is, from where it lies once projected (the file
only numbers them). Lanes are NGSIM's, counted from the left."""

MAINLINE_LINES = ("BOUNDARY 8", "BOUNDARY 4", "BOUNDARY 3", "BOUNDARY 5", "BOUNDARY 6", "BOUNDARY 7")
"""The mainline's left edge and its lane lines, left to right: network y = 0, -3.66, ..., -18.30 m."""

REFERENCE_LINE = "centerline3"
"""The centre line the road-following frame is built on: lane 3's (the sample vehicle's lane);
the CAD's lane lines 1|2 to 5|6 are exact parallels of it (within 5 mm)."""


@dataclass(frozen=True)
class I80Projection:
    """The CAD lines in the network frame (metres), two ways.

    ``rigid``: through the transform fitted on the sample rows (what NGSIM's Local frame would
    hold if it were a rigid copy of the state plane). ``straight``: the same lines in the
    road-following frame of :data:`REFERENCE_LINE` (:func:`straightened`), anchored at the
    sample's mean position, where the two frames agree.
    """

    transform: Similarity2D
    anchor: np.ndarray
    rigid: dict[str, np.ndarray]
    straight: dict[str, np.ndarray]


def project_i80(raw_txt: str | Path, boundaries: str | Path, centerlines: str | Path) -> I80Projection:
    """Fit the state-plane -> local transform on the rows of ``raw_txt`` (a raw NGSIM I-80 TXT
    with both frames on every row) and project every polyline of the two CAD files."""
    raw = read_raw_txt(raw_txt)
    transform = fit_state_plane_to_local(raw)
    lines = {**read_polylines(boundaries), **read_polylines(centerlines)}
    rigid = {k: state_plane_to_network(transform, v) for k, v in lines.items()}
    sample = state_plane_to_network(transform, np.column_stack([raw["Global_X"], raw["Global_Y"]]))
    anchor = sample.mean(axis=0)
    straight = {k: straightened(rigid[REFERENCE_LINE], v, anchor) for k, v in rigid.items()}
    return I80Projection(transform, anchor, rigid, straight)


def merge_geometry(lines: dict[str, np.ndarray], step: float = 0.1) -> dict[str, float]:
    """Where the Powell Street ramp joins and its merge taper ends, from projected boundaries
    (network metres, road-following frame), all in metres of x:

    * ``join_x``: where the lane line between lane 6 and the ramp ends (the last point of
      ``BOUNDARY 2``, the ramp's left edge, which meets ``BOUNDARY 1``);
    * ``half_lane_x``: the first x past the join where the right edge (``BOUNDARY 11``) is less
      than half a lane (1.83 m) right of the mainline's right edge (y = -21.96 m): the end of an
      acceleration lane of constant width that leaves the least lateral error;
    * ``taper_end_x``: the first x past the join where it is less than 0.3 m right of it.
    """
    join = float(lines["BOUNDARY 2"][:, 0].max())
    xs = np.arange(join, join + 300.0, step)
    right = lateral_at(lines["BOUNDARY 11"], xs)
    edge = -MAINLINE_LANES * LANE_WIDTH_M
    beyond = edge - right
    return {"join_x": join,
            "half_lane_x": float(xs[np.argmax(beyond < 0.5 * LANE_WIDTH_M)]),
            "taper_end_x": float(xs[np.argmax(beyond < 0.3)])}


def network_sides(lanes) -> dict[str, np.ndarray]:
    """The edges of a network's lanes: ``lanes`` is an iterable of ``(lane_id, shape, width)``
    (network metres, e.g. from sumolib's ``lane.getID(), lane.getShape(), lane.getWidth()``);
    returns ``{"<lane_id> left": (n, 2), "<lane_id> right": (n, 2)}``. Lanes of zero length
    (SUMO's internal lanes of a junction without extent) are left out."""
    out = {}
    for lane_id, shape, width in lanes:
        c = np.asarray(shape, dtype=float)
        if np.hypot(*np.diff(c, axis=0).T).sum() < 1e-9:
            continue
        left, right = lane_sides(shape, width)
        out[f"{lane_id} left"], out[f"{lane_id} right"] = left, right
    return out


def nearest_side(line, sides: dict[str, np.ndarray], xs) -> tuple[np.ndarray, np.ndarray]:
    """For a projected CAD ``line`` at each of ``xs`` (metres): the signed lateral distance (m,
    CAD minus network) to the nearest network lane edge there, and that edge's name. NaN and
    ``""`` where the line does not reach."""
    xs = np.asarray(xs, dtype=float)
    y = lateral_at(line, xs)
    names = list(sides)
    ys = np.array([lateral_at(sides[n], xs) for n in names])
    diff = y[None, :] - ys
    best = np.argmin(np.where(np.isfinite(diff), np.abs(diff), np.inf), axis=0)
    cols = np.arange(xs.size)
    d = diff[best, cols]
    ok = np.isfinite(y) & np.isfinite(d)
    return np.where(ok, d, np.nan), np.where(ok, np.array(names)[best], "")


def lanes_across(ys) -> int:
    """Number of lanes between the lateral positions ``ys`` (metres, any order; NaN ignored) of
    one roadway's lines: each gap between neighbours counts ``round(gap / LANE_WIDTH_M)`` lanes."""
    y = np.sort(np.asarray(ys, dtype=float)[np.isfinite(ys)])
    return int(np.round(np.diff(y) / LANE_WIDTH_M).sum())


def i80_lane_counts(lines: dict[str, np.ndarray], xs) -> tuple[np.ndarray, np.ndarray]:
    """Lanes of the projected I-80 CAD at each of ``xs`` (metres): ``(mainline, ramp)``. The
    mainline runs from the left edge to ``BOUNDARY 1`` up to the join, to ``BOUNDARY 11`` after it
    (so the merge taper counts while it is at least half a lane wide); the ramp is the roadway
    between ``BOUNDARY 2`` and ``BOUNDARY 11``, beyond the gore, where both exist."""
    main, ramp = [], []
    for x in np.asarray(xs, dtype=float):
        y = {k: float(lateral_at(lines[k], x)) for k in (*MAINLINE_LINES, "BOUNDARY 1", "BOUNDARY 2", "BOUNDARY 11")}
        upstream = np.isfinite(y["BOUNDARY 1"])
        right = y["BOUNDARY 1"] if upstream else y["BOUNDARY 11"]
        main.append(lanes_across([y[k] for k in MAINLINE_LINES] + [right]))
        ramp.append(lanes_across([y["BOUNDARY 2"], y["BOUNDARY 11"]]) if upstream else 0)
    return np.array(main), np.array(ramp)
