"""Names and positions of the observation's features: the 51 of the thesis' Table 4.1, in its
order, then one beyond it, the distance to the end of the vehicle's lane (``lane_end_m``).

The feature beyond Table 4.1 comes last, so ``obs[..., :51]`` (20 beams) is Table 4.1 exactly.
Without it a policy cannot know that its acceleration lane ends: the recorded drivers merge out of
it, and a policy driving every vehicle stops at its end instead (docs/ngsim.md).

:func:`feature_names` lists the entries in order; :func:`feature_index` maps every name and
every group (``"core"``, ``"beam_range"``, ``"beam_range_rate"``, ``"flags"``, ``"road"``) to its
slice of the observation, so code reads features by name: ``obs[..., FEATURE_INDEX["speed_mps"]]`` (a
length-1 slice keeps the axis) or ``obs[FEATURE_INDEX["flags"]]``.
"""

from __future__ import annotations

CORE_FEATURES = ("speed_mps", "length_m", "width_m", "lane_offset_m", "relative_heading_rad",
                 "lane_angle_rad", "left_marking_m", "right_marking_m")
FLAG_FEATURES = ("collision", "offroad", "reversing")
ROAD_FEATURES = ("lane_end_m",)
"""Beyond Table 4.1: from the front bumper along the lane to where it ends without a continuation
(m), clipped to ``[0, max_range_m]`` (the range where no lane end is near: every lane but the
on-ramp's acceleration lane)."""
FEATURE_GROUPS = ("core", "beam_range", "beam_range_rate", "flags", "road")
"""Groups of consecutive features, in observation order."""


def _groups(n_beams: int) -> dict[str, list[str]]:
    return {"core": list(CORE_FEATURES),
            "beam_range": [f"beam{k}_range_m" for k in range(n_beams)],
            "beam_range_rate": [f"beam{k}_range_rate_mps" for k in range(n_beams)],
            "flags": list(FLAG_FEATURES), "road": list(ROAD_FEATURES)}


def feature_names(n_beams: int = 20) -> list[str]:
    """Names of the observation's entries, in order (see docs/env.md for units and signs)."""
    return [name for names in _groups(n_beams).values() for name in names]


def feature_index(n_beams: int = 20) -> dict[str, slice]:
    """Slice of the observation holding each feature (by name) and each group of
    :data:`FEATURE_GROUPS`, for ``n_beams`` lidar beams."""
    index: dict[str, slice] = {}
    start = 0
    for group, names in _groups(n_beams).items():
        index[group] = slice(start, start + len(names))
        for i, name in enumerate(names, start):
            index[name] = slice(i, i + 1)
        start += len(names)
    return index


def missing_features_hint(n_obs: int, n_beams: int = 20) -> str:
    """For an error message about data or a policy with ``n_obs`` observation entries: a sentence
    when they are Table 4.1's features alone (made before ``ROAD_FEATURES`` joined the
    observation), else ``""``."""
    if n_obs != len(feature_names(n_beams)) - len(ROAD_FEATURES):
        return ""
    return (f" ({n_obs} is Table 4.1's features alone: it was made before the observation gained "
            f"{', '.join(ROAD_FEATURES)}; extract the experts, fit BC and train again)")


FEATURE_NAMES = tuple(feature_names())
"""The 52 features with 20 beams: Table 4.1's 51, then ``lane_end_m``."""

FEATURE_INDEX = feature_index()
""":func:`feature_index` for the default 20 beams."""
