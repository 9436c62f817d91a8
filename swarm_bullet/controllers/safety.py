"""Neighbour sensing, collision avoidance (16) and the velocity bound (17)-(18), shared by every controller.

The paper's law and the baselines all move with the same avoidance and the same bound, so that a
comparison measures how targets are chosen, not how robots dodge each other.

Pair geometry can be passed around as `offsets`: one complex number per pair, p_i - p_j written
x + iy (`as_complex`), so one gather moves both coordinates; the arithmetic on its .real and .imag
parts is the same as on separate x and y arrays.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

BOUNDS = ("paper", "pairwise", "slide")


def as_complex(positions: np.ndarray) -> np.ndarray:
    """(n, 2) points as n complex numbers x + iy (a view when `positions` is a C-contiguous float array)."""
    return np.ascontiguousarray(positions, dtype=float).view(complex).ravel()


def filled(n: int, value, dtype=float) -> np.ndarray:
    """np.full(n, value, dtype) with less overhead (empty, then fill)."""
    out = np.empty(n, dtype)
    out.fill(value)
    return out


def neighbour_pairs(positions: np.ndarray, r_s: float, tree: cKDTree | None = None, offsets: bool = False
                    ) -> tuple[np.ndarray, ...]:
    """Directed pairs (i, j), i != j, with ||p_i - p_j|| <= r_s, and their distances (`tree`: a cKDTree of positions).

    With `offsets`, a fourth array: p_i - p_j per pair as a complex number (see the module docstring).
    Each unordered pair is measured once; its reverse is the negated offset and the same distance.
    """
    pairs = (cKDTree(positions) if tree is None else tree).query_pairs(r_s, output_type="ndarray")
    a, b = pairs[:, 0], pairs[:, 1]
    z = as_complex(positions)
    half = z[a] - z[b]
    dx, dy = half.real, half.imag
    d = np.sqrt(dx * dx + dy * dy)
    i, j, d = np.concatenate((a, b)), np.concatenate((b, a)), np.concatenate((d, d))
    if offsets:
        return i, j, d, np.concatenate((half, -half))
    return i, j, d


def group_min(values: np.ndarray, groups: np.ndarray, n: int, empty: float) -> np.ndarray:
    """Per-robot minimum of `values` grouped by robot index (`empty` where a robot has none)."""
    out = filled(n, empty)
    np.minimum.at(out, groups, values)
    return out


def columns(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Two length-n arrays as an (n, 2) array (np.stack(..., axis=1) with less overhead)."""
    out = np.empty((len(x), 2))
    out[:, 0], out[:, 1] = x, y
    return out


def _offsets_of(pairs: np.ndarray, positions: np.ndarray, ni: np.ndarray, nj: np.ndarray,
                offsets: np.ndarray | None) -> np.ndarray:
    """p_i - p_j (complex) for the selected pair indices: from `offsets` if given, else from `positions`."""
    if offsets is not None:
        return offsets[pairs]
    z = as_complex(positions)
    return z[ni[pairs]] - z[nj[pairs]]


def avoidance_velocity(positions: np.ndarray, ni: np.ndarray, nj: np.ndarray, nd: np.ndarray,
                       r_avoid: float, kappa_c: float, include: np.ndarray | None = None,
                       offsets: np.ndarray | None = None) -> np.ndarray:
    """Eq. (16): kappa_c * sum over neighbours j with d_ij <= r_avoid of (r_avoid - d_ij) / d_ij (p_i - p_j).

    `include` (one bool per pair) leaves pairs out of the sum (meanshift's capture_past_failed);
    `offsets`: p_i - p_j per pair (neighbour_pairs(..., offsets=True)), else computed from `positions`.
    """
    close = nd <= r_avoid
    if include is not None:
        close &= include
    close = close.nonzero()[0]
    i, d = ni[close], nd[close]
    o = _offsets_of(close, positions, ni, nj, offsets)
    gain = kappa_c * (r_avoid - d) / np.maximum(d, 1e-12)
    n = len(positions)
    return columns(np.bincount(i, weights=gain * o.real, minlength=n),
                    np.bincount(i, weights=gain * o.imag, minlength=n))


def slide_off(v: np.ndarray, positions: np.ndarray, ni: np.ndarray, nj: np.ndarray, nd: np.ndarray,
              dt: float, r_body: float, margin: float, clearance: float, offsets: np.ndarray | None) -> np.ndarray:
    """v_i less, for each neighbour j it closes on faster than the pairwise bound allows, that excess
    along (p_j - p_i) / d_ij (one pass over the pairs; bound_velocity's scaling makes it safe)."""
    o = _offsets_of(np.arange(len(ni)), positions, ni, nj, offsets)
    inv = 1.0 / np.maximum(nd, 1e-12)
    vz = as_complex(v)[ni]
    closing = -(vz.real * o.real + vz.imag * o.imag) * inv
    allowed = margin * np.maximum(nd - 2.0 * r_body - clearance, 0.0) / (2.0 * dt)
    over = (closing > allowed).nonzero()[0]
    if not len(over):
        return v
    excess = (closing[over] - allowed[over]) * inv[over]                 # v_i += excess (p_i - p_j)
    return v + columns(np.bincount(ni[over], weights=excess * o[over].real, minlength=len(v)),
                       np.bincount(ni[over], weights=excess * o[over].imag, minlength=len(v)))


def bound_velocity(v: np.ndarray, positions: np.ndarray, ni: np.ndarray, nj: np.ndarray, nd: np.ndarray,
                   dt: float, r_body: float, v_max: float, rule: str = "pairwise",
                   margin: float = 0.95, clearance: float = 0.0, offsets: np.ndarray | None = None,
                   slide_below: float = 0.0) -> np.ndarray:
    """The velocity bound: eqs. (17)-(18) (rule "paper") or the per-neighbour closing limit ("pairwise").

    "paper": |v_i| <= min(v_max, min_j (d_ij - 2 r_body) / dt).
    "pairwise": toward each neighbour j, robot i closes at most margin * (d_ij - 2 r_body) / 2 per
    step; j does the same, so the pair never overlaps; moving away or sideways is not limited;
    then |v_i| <= v_max (18). `clearance` (m) is taken off the gap ("pairwise" only): bodies stay that
    far apart, which a wheeled robot that creeps while it turns in place needs.
    "slide": "pairwise" on v_i less the part of its closing speed toward each neighbour beyond what
    that neighbour allows (`slide_off`): the robot slides along the neighbour instead of stopping;
    the "pairwise" scaling then runs on the result, so every pair keeps the same guarantee.
    `slide_below` ("pairwise" only): a robot whose velocity "pairwise" scales below this fraction gets
    the "slide" result instead (it would all but stop); each robot's result keeps the pairwise guarantee
    on its own, so mixing them per robot keeps it for every pair.
    `offsets`: p_i - p_j per pair (neighbour_pairs(..., offsets=True)), else computed from `positions`.
    """
    n = len(v)
    if rule == "paper":
        v_col = group_min((nd - 2.0 * r_body) / dt, ni, n, empty=np.inf)      # (17)
        v_in = np.minimum(v_max, np.maximum(v_col, 0.0))
        speed = np.hypot(v[:, 0], v[:, 1])
    else:
        v = np.asarray(v, dtype=float)
        if rule == "slide":
            v = slide_off(v, positions, ni, nj, nd, dt, r_body, margin, clearance, offsets)
        # a pair can only bind if its allowed closing speed is below |v_i| (closing <= |v_i|): only the pairs
        # of robot i nearer than the distance at which the allowed speed reaches its own |v_i| (with a margin
        # for rounding) are evaluated; the others have ratio 1, as a robot with no neighbour
        speed = np.hypot(v[:, 0], v[:, 1])                                  # |v_i| (kept while v is)
        if margin > 0 and dt > 0:                                           # (a nan |v_i|: no pair, and none binds)
            reach = (2.0 * r_body + clearance) * (1.0 + 1e-9) + 1e-12 + (2.0 * dt / margin * (1.0 + 1e-9) ** 2) * speed
            near = (nd < reach[ni]).nonzero()[0]
        else:
            near = np.arange(len(nd))
        i, d = ni[near], nd[near]
        o = _offsets_of(near, positions, ni, nj, offsets)
        vz = as_complex(v)[i]
        # v_i . (p_j - p_i) / d_ij
        closing = (vz.real * o.real + vz.imag * o.imag) * (-1.0 / np.maximum(d, 1e-12))   # = -(.) (1 / d)
        allowed = margin * np.maximum(d - 2.0 * r_body - clearance, 0.0) / (2.0 * dt)
        bind = (closing > allowed).nonzero()[0]
        if len(bind):
            # every ratio is < 1 (closing > allowed >= 0), so the scale is at most 1
            scale = group_min(allowed[bind] / np.maximum(closing[bind], 1e-12), i[bind], n, empty=1.0)
            v_scaled = v * scale[:, None]
            stalled = scale < slide_below if rule == "pairwise" and slide_below > 0 else None
            if stalled is not None and np.count_nonzero(stalled):
                v_scaled = slide_stalled(v, v_scaled, stalled, positions, ni, nj, nd, dt, r_body,
                                         v_max, margin, clearance, offsets)
            v = v_scaled
            speed = np.hypot(v[:, 0], v[:, 1])
        v_in = v_max
    factor = np.where(speed > v_in, v_in / np.maximum(speed, 1e-12), 1.0)       # (18)
    return v * factor[:, None]


def slide_stalled(v: np.ndarray, v_scaled: np.ndarray, stalled: np.ndarray, positions: np.ndarray, ni: np.ndarray,
                  nj: np.ndarray, nd: np.ndarray, dt: float, r_body: float, v_max: float, margin: float,
                  clearance: float, offsets: np.ndarray | None) -> np.ndarray:
    """`v_scaled` (the "pairwise" result) with the rows of the `stalled` robots replaced by the "slide"
    bound of their velocity `v`, over their own pairs only."""
    sel = stalled[ni].nonzero()[0]
    slid = bound_velocity(v, positions, ni[sel], nj[sel], nd[sel], dt, r_body, v_max, rule="slide", margin=margin,
                          clearance=clearance, offsets=None if offsets is None else offsets[sel])
    out = v_scaled.copy()
    out[stalled] = slid[stalled]
    return out
