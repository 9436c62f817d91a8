"""The local density of the mean-shift law: g (5), rho_{i,k} (4), the occupancy test (6) and psi (15)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable, NamedTuple

import numpy as np

from .meanshift_tables import group_order, run_firsts, run_starts, tie_width
from .safety import as_complex

if TYPE_CHECKING:
    from .meanshift import MeanShiftParams


def weight(z: np.ndarray, below_one: bool = False, nonnegative: bool = False) -> np.ndarray:
    """psi(z), eq. (15): 1 for z <= 0, (1 + cos(pi z)) / 2 for 0 < z < 1, 0 for z >= 1 (`below_one`: every
    z is known to be < 1; `nonnegative`: every z is known to be >= 0, and then z = 0 needs no case of its
    own: (1 + cos 0) / 2 is 1 exactly)."""
    z = np.asarray(z, dtype=float)
    if nonnegative and below_one:
        return 0.5 * (1.0 + np.cos(np.pi * z))
    if nonnegative:
        out = np.zeros(z.shape)
        mid = (z < 1.0).nonzero()                                           # cos only where it is needed
    else:
        out = (z <= 0.0).astype(float)
        mid = ((z > 0.0) if below_one else (z > 0.0) & (z < 1.0)).nonzero()
    out[mid] = 0.5 * (1.0 + np.cos(np.pi * z[mid]))
    return out


def gaussian(d: np.ndarray, sigma: float) -> np.ndarray:
    """exp(-d^2 / (2 sigma^2)): g(d) of eq. (5) for d <= r_s (pairs already known to be within r_s)."""
    return np.exp((d * d) / (-2.0 * sigma * sigma))                         # = -(d d) / (2 sigma^2), bit for bit


def influence(d: np.ndarray, sigma: float, r_s: float) -> np.ndarray:
    """g(d), eq. (5): exp(-d^2 / (2 sigma^2)) for d <= r_s, else 0."""
    return np.where(d <= r_s, gaussian(d, sigma), 0.0)


def local_density(P: np.ndarray, ri: np.ndarray, tk: np.ndarray, td: np.ndarray, n: int,
             p: MeanShiftParams, with_occupancy: bool = True, saturate: bool = False, with_holder: bool = False
             ) -> tuple[np.ndarray, ...]:
    """rho_{i,k} of eq. (4) and the occupancy flag of (6) for every (robot i, target k) pair within r_s
    (the flag only `with_occupancy`; None otherwise: only blocked_rule "occupied" uses it).
    `with_holder`: a third array, per pair, whether robot i is the nearest robot to q_k: +1 beyond doubt,
    -1 beyond doubt not, 0 not known (`holder_marks`).

    A neighbour j of i contributes to rho_{i,k} only if q_k is within r_s of j (g = 0 beyond, eq. (5)),
    so every contribution is a triple (i, j, k) with both (i, k) and (j, k) in the robot-target pair
    list: the triples are all ordered pairs of entries sharing a target k, kept when ||p_i - p_j|| <= r_s.
    density_rule "closer" keeps only j nearer q_k than i (a tie-break: two robots equally near one
    free target otherwise each count the other and both see it as occupied, a silent deadlock we
    measured); "all" keeps every j. With self_in_neighbourhood, i's own term is added (literal reading).

    `saturate` (rule "closer", no occupancy flag): an entry whose nearest robot to q_k alone already
    makes psi(omega_1 rho / rho_0) zero (15) - a j in N_i strictly nearer q_k with
    omega_1 kappa_1 g / rho_0 >= 1 - is not summed: its density is returned as inf. Every term is >= 0,
    so the full sum would give psi = 0 too; with most targets held this skips ~90 % of the triples.
    """
    e_count = len(tk)
    if e_count == 0:
        return (np.zeros(0), (np.zeros(0, bool) if with_occupancy else None)) + ((np.zeros(0, np.int8),) if with_holder else ())
    # work on the entries sorted by (target, distance): within a target's group, the entries before
    # entry a are the robots at most as far from q_k as robot a
    group_size = np.bincount(tk)                                            # entries per target k
    groups = len(group_size)
    index = np.arange(e_count)
    order, key_s = group_order(tk, td, p.r_s, groups, keys=p.density_rule == "closer", index=index)
    ri_s, td_s = ri[order], td[order]
    group_start = (group_size.cumsum() - group_size).repeat(group_size)    # first entry of each one's group
    firsts = group_start == index
    if p.density_rule == "closer":
        # strictly nearer robots only: those before the first entry at the same distance (a tie: neither counts)
        key_firsts = run_firsts(key_s)                                      # all true: no tie at all
        ties = np.count_nonzero(key_firsts) < e_count
        count = (run_starts(key_s, key_firsts, index) if ties else index) - group_start
    else:
        count = index - group_start                                         # every earlier entry; mirrored below
    g = p.kappa_1 * gaussian(td_s, p.sigma)                                 # kappa_1 g(||p_j - q_k||), (5): all within r_s
    zs = as_complex(P)[ri_s]
    saturated = first_sq = None
    saturating = saturate and p.density_rule == "closer" and not with_occupancy
    if saturating or with_holder:
        to_first = zs - zs[group_start]                                     # p_i - p_j, j the robot nearest q_k
        first_sq = to_first.real * to_first.real + to_first.imag * to_first.imag
    if saturating:
        saturated = (count > 0) & (p.omega_1 * g[group_start] / p.rho_0 >= 1.0) & (first_sq <= p.r_s * p.r_s)
        np.putmask(count, saturated, 0)                                     # (count is a fresh array)
    # entry e is paired with count[e] candidates j: the entries group_start[e] .. group_start[e] + count[e] - 1,
    # laid out in one flat array, entry after entry
    a = index.repeat(count)                                                 # entry a, once per candidate j ...
    b = np.arange(len(a)) + (group_start - (count.cumsum() - count))[a]     # ... and j's entry
    if p.density_rule == "all":                                             # mirrored: every other entry
        a, b = np.concatenate((a, b)), np.concatenate((b, a))
    dz = zs[a] - zs[b]                                                      # p_i - p_j
    dx, dy = dz.real, dz.imag
    keep = dx * dx + dy * dy <= p.r_s * p.r_s                               # j in N_i
    summed = np.bincount(a, weights=g[b] * keep, minlength=e_count).astype(float, copy=False)  # (int if no triple)
    if saturated is not None:
        np.putmask(summed, saturated, np.inf)
    density = np.empty(e_count)
    density[order] = summed
    occupied = None
    if with_occupancy:                                                      # some j within delta_1 of q_k
        occupied = np.empty(e_count, bool)
        occupied[order] = np.bincount(a, weights=(td_s[b] <= p.delta_1) & keep, minlength=e_count) > 0
    if p.self_in_neighbourhood:
        density = density + p.kappa_1 * influence(td, p.sigma, p.r_s)
        if with_occupancy:
            occupied = occupied | (td <= p.delta_1)
    if with_holder:
        return density, occupied, holder_marks(order, td_s, firsts, group_start, first_sq,
                                               tie_width(groups, p.r_s, e_count), p.r_s)
    return density, occupied


def holder_marks(order: np.ndarray, td_s: np.ndarray, firsts: np.ndarray, group_start: np.ndarray,
                 first_sq: np.ndarray, ties: float, r_s: float) -> np.ndarray:
    """Per (robot i, target k) pair, in input order, what meanshift_capture.nearest_holder would answer where it
    is beyond doubt: +1 "i is the nearest robot to q_k" (every other robot farther by more than its 1e-9 m tie),
    -1 "a neighbour of i is nearer q_k by more than the tie", 0 not known (nearest_holder must be asked).
    From the (target, distance) order (`order`, distances `td_s`, group starts `firsts`, first entry of each
    one's group `group_start`, squared distance to that entry's robot `first_sq`; `ties`: tie_width, how far
    out of order the sort may put two entries):
    +1 when i's entry comes first in k's group, the next entry is farther by more than 1e-9 m + twice `ties`,
    and q_k is not within 1e-8 m of the edge of the range r_s (the pairs hold every robot within r_s of q_k,
    so a rival beyond them would be farther than r_s); -1 when the group's first robot f is nearer q_k than i
    by more than 1e-9 m (plus 1e-11 m for the rounding of the two distance formulas) and ||p_i - p_f|| is
    below r_s - 1e-9 m (so f is surely a neighbour of i, in N_i, whatever the rounding of the tree's test)."""
    sole_s = firsts & (td_s < r_s - 1e-8)
    sole_s[:-1] &= firsts[1:] | (td_s[1:] - td_s[:-1] > 1e-9 + 2.0 * ties + 1e-12)
    d_first = td_s[group_start]
    beaten_s = (td_s - d_first > 1e-9 + 1e-11) & (first_sq < (r_s - 1e-9) ** 2)
    marks = np.empty(len(order), np.int8)
    marks[order] = np.subtract(sole_s, beaten_s, dtype=np.int8)             # the two never hold together
    return marks


def holders_from_marks(marks: np.ndarray, ask: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Per candidate (robot i, target k), is i the nearest robot to q_k: a +1 / -1 mark (`holder_marks`) is
    beyond doubt; the candidates marked 0 are decided by `ask(their indices)` (meanshift_capture.nearest_holder)."""
    won = marks > 0
    doubt = (marks == 0).nonzero()[0]
    if len(doubt):
        won[doubt] = ask(doubt)
    return won


class LivePairs(NamedTuple):
    """The (robot, target) pairs whose weight can be positive, sorted by (robot, distance).

    Every weight of the law is 0 where psi of the plain density is 0 (the angle term phi >= 0 only
    raises rho*), and a pair of weight 0 adds nothing to any sum; so after the plain density only these
    pairs are kept (about a fifth of them once most targets are held). Sorted by robot, then distance,
    a robot's first pair with a property is its nearest such target (`first_where`).
    """

    robot: np.ndarray       # i
    target: np.ndarray      # k
    dist: np.ndarray        # ||q_k - p_i||
    density: np.ndarray     # rho_{i,k}, eq. (4)
    plain_weight: np.ndarray  # psi(omega_1 rho_{i,k} / rho_0), eq. (15) with phi = 0: > 0 on every live pair
    offset: np.ndarray      # q_k - p_i as complex x + iy
    holder: np.ndarray | None = None  # int8: is i the nearest robot to q_k (holder_marks: +1 / -1 beyond doubt,
    #                                   0 not known; None: no marks)


def live_pairs(P: np.ndarray, Q: np.ndarray, ri: np.ndarray, tk: np.ndarray, td: np.ndarray,
               density: np.ndarray, n: int, p: MeanShiftParams, holder: np.ndarray | None = None) -> LivePairs:
    """The pairs with psi(omega_1 rho / rho_0) > 0 (15), sorted by (robot, distance): see `LivePairs`
    (`holder`: per input pair, see holder_marks)."""
    z_local = p.omega_1 * density / p.rho_0                                 # psi(z_local): psi of the plain density
    live = (z_local < 1.0).nonzero()[0]                                     # psi(z) = 0 for z >= 1 (15) ...
    w_local = weight(z_local[live], below_one=True, nonnegative=True)   # rho >= 0
    positive = w_local > 0                                                  # ... and where cos(pi z) rounds to -1
    if np.count_nonzero(positive) < len(positive):
        kept = positive.nonzero()[0]
        live, w_local = live[kept], w_local[kept]
    order = group_order(ri[live], td[live], p.r_s, n, keys=False)[0]
    live, w_local = live[order], w_local[order]
    ri = ri[live]
    tk = tk[live]
    offset = as_complex(Q)[tk] - as_complex(P)[ri]                          # q_k - p_i over the live pairs
    return LivePairs(ri, tk, td[live], density[live], w_local, offset, None if holder is None else holder[live])


def targets_in_q(ri: np.ndarray, occupied: np.ndarray | None, n: int, p: MeanShiftParams
                 ) -> tuple[np.ndarray, np.ndarray | None]:
    """Which robots have |Q_i| != 0 (`ri`: the robot of each sensed (robot, target) pair, Q_i the targets
    within r_s), and "blocked" by test (6) when blocked_rule is "occupied" (None: "no-weight" decides it
    with the weights)."""
    has_targets = np.zeros(n, bool)
    has_targets[ri] = True                                                  # |Q_i| != 0
    blocked = None
    if p.blocked_rule == "occupied":                                        # eq. (6), over every pair of Q_i
        blocked = has_targets & (np.bincount(ri, weights=(~occupied).astype(float), minlength=n) == 0)
    return has_targets, blocked
