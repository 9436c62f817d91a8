"""Neighbour sensing, collision avoidance (16) and the velocity bound (17)-(18), shared by every controller.

The paper's law and the baselines all move with the same avoidance and the same bound, so that a
comparison measures how targets are chosen, not how robots dodge each other.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

BOUNDS = ("paper", "pairwise")


def neighbour_pairs(positions: np.ndarray, r_s: float, tree: cKDTree | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Directed pairs (i, j), i != j, with ||p_i - p_j|| <= r_s, and their distances (`tree`: a cKDTree of positions)."""
    pairs = (cKDTree(positions) if tree is None else tree).query_pairs(r_s, output_type="ndarray")
    i = np.concatenate([pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([pairs[:, 1], pairs[:, 0]])
    x, y = positions[:, 0], positions[:, 1]
    dx, dy = x[i] - x[j], y[i] - y[j]
    return i, j, np.sqrt(dx * dx + dy * dy)


def group_min(values: np.ndarray, groups: np.ndarray, n: int, empty: float) -> np.ndarray:
    """Per-robot minimum of `values` grouped by robot index (`empty` where a robot has none)."""
    out = np.full(n, empty, dtype=float)
    np.minimum.at(out, groups, values)
    return out


def avoidance_velocity(positions: np.ndarray, ni: np.ndarray, nj: np.ndarray, nd: np.ndarray,
                       r_avoid: float, kappa_c: float, include: np.ndarray | None = None) -> np.ndarray:
    """Eq. (16): kappa_c * sum over neighbours j with d_ij <= r_avoid of (r_avoid - d_ij) / d_ij (p_i - p_j).

    `include` (one bool per pair) leaves pairs out of the sum (meanshift's capture_priority).
    """
    close = nd <= r_avoid
    if include is not None:
        close &= include
    close = np.flatnonzero(close)
    i, j, d = ni[close], nj[close], nd[close]
    gain = kappa_c * (r_avoid - d) / np.maximum(d, 1e-12)
    x, y = positions[:, 0], positions[:, 1]
    n = len(positions)
    return np.stack([np.bincount(i, weights=gain * (x[i] - x[j]), minlength=n),
                     np.bincount(i, weights=gain * (y[i] - y[j]), minlength=n)], axis=1)


def bound_velocity(v: np.ndarray, positions: np.ndarray, ni: np.ndarray, nj: np.ndarray, nd: np.ndarray,
                   dt: float, r_body: float, v_max: float, rule: str = "pairwise",
                   margin: float = 0.95, clearance: float = 0.0) -> np.ndarray:
    """The velocity bound: eqs. (17)-(18) (rule "paper") or the per-neighbour closing limit ("pairwise").

    "paper": |v_i| <= min(v_max, min_j (d_ij - 2 r_body) / dt).
    "pairwise": toward each neighbour j, robot i closes at most margin * (d_ij - 2 r_body) / 2 per
    step; j does the same, so the pair never overlaps; moving away or sideways is not limited;
    then |v_i| <= v_max (18). `clearance` (m) is taken off the gap ("pairwise" only): bodies stay that
    far apart, which a wheeled robot that creeps while it turns in place needs.
    """
    n = len(v)
    gap = nd - 2.0 * r_body
    if rule == "paper":
        v_col = group_min(gap / dt, ni, n, empty=np.inf)                       # (17)
        v_in = np.minimum(v_max, np.maximum(v_col, 0.0))
    else:
        x, y = positions[:, 0], positions[:, 1]
        inv = 1.0 / np.maximum(nd, 1e-12)
        closing = (v[:, 0][ni] * (x[nj] - x[ni]) + v[:, 1][ni] * (y[nj] - y[ni])) * inv   # v_i . (p_j - p_i) / d_ij
        allowed = margin * np.maximum(gap - clearance, 0.0) / (2.0 * dt)
        ratio = np.where(closing > allowed, allowed / np.maximum(closing, 1e-12), 1.0)
        scale = group_min(ratio, ni, n, empty=1.0)
        v = v * np.minimum(scale, 1.0)[:, None]
        v_in = np.full(n, v_max)
    speed = np.hypot(v[:, 0], v[:, 1])
    factor = np.where(speed > v_in, v_in / np.maximum(speed, 1e-12), 1.0)       # (18)
    return v * factor[:, None]
