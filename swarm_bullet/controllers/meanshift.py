"""The paper's distributed mean-shift shape-formation law: eqs. (3)-(18) and Algorithm 1.

Symbols (paper -> code):
    p_i -> positions[i]            q_k -> targets[k]            N_i -> neighbours of i within r_s
    Q_i -> targets within r_s of i rho_{i,k} -> density         rho*_{i,k} -> improved density
    h_i -> hop_count[i]            grad h_i -> hop_gradient     phi_{i,k} -> angle_term
    psi -> weight()                v^a, v^p, v^c -> guidance, mean_shift, avoidance

Distributed semantics: everything robot i uses is (a) positions of robots within r_s of it,
(b) targets within r_s of it (and, for the guidance term (13), the target set Q it is given),
(c) the hop counts its neighbours broadcast in the previous control cycle (`state.hop_count`).
The code is vectorised over all robots with sparse (robot, neighbour) and (robot, target) pair
lists from cKDTree; no Python loop runs over robots.

Two readings are implemented, selected by `MeanShiftParams.variant`:

- "literal": the equations as printed. N_i = {j : ||p_i - p_j|| <= r_s} holds i itself in (4), (6),
  (7); (8) uses the freshly updated h_i; the bound (17)-(18) is the single speed cap; a robot whose
  weights are all 0 gets v^p = 0.
- "improved" (default): the smallest changes we found necessary to converge in every trial.
  Each is its own field so it can be switched off and measured (see docs/controller.md):
  i excluded from its own N_i; blocked = "every weight is zero"; (8) uses the robot's previous
  broadcast h_i; a per-neighbour collision bound; a distance factor in the mean-shift weights;
  capture of a target within delta_1; a time-stamped vacancy relay that leads robots that see no
  free target toward robots that do; and the "shift": a settled robot near blocked robots steps onto
  a free target along its hop gradient (8), so the vacancy walks toward them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from .base import ControllerSpec, Sensed, make_params_for
from .safety import as_complex, avoidance_velocity, bound_velocity, columns, group_min, neighbour_pairs

VARIANTS = ("literal", "improved")


@dataclass(frozen=True)
class MeanShiftParams:
    """Parameters of the mean-shift law. Defaults: the paper's simulation values (Sec. IV.A)."""

    r_s: float = 1.7          # m, sensing / communication range
    r_body: float = 0.15      # m, robot radius
    r_avoid: float = 0.5      # m, collision-avoidance range (16)
    v_max: float = 2.0        # m/s
    kappa_1: float = 1.25     # density scale (4)
    sigma: float = 0.32       # m, Gaussian bandwidth (5)
    delta_1: float = 0.3      # m, "approximately occupied" radius (6)
    omega_1: float = 1.0      # weight of the local density (9)
    omega_2: float = 0.4      # weight of the hop-count angle term (9)
    kappa_a: float = 2.0      # m/s, guidance speed (12)
    kappa_rho: float = 2.0    # 1/s, mean-shift gain (14)
    kappa_c: float = 5.0      # 1/s, collision-avoidance gain (16)
    rho_0: float = 0.5        # density limit (14); the paper gives no value (README: open choices)
    variant: str = "improved"  # "literal" | "improved"
    # --- open choices of the "improved" variant (ignored by "literal") ---
    self_in_neighbourhood: bool = False   # does N_i hold i in (4), (6), (7)?
    blocked_rule: str = "no-weight"       # "occupied" = test (6); "no-weight" = every psi is 0
    density_rule: str = "closer"          # which j in N_i count in (4): "all", or "closer" (only j nearer q_k than i)
    gradient_hop: str = "broadcast"       # h_i in (8): "updated" (this cycle) or "broadcast" (last cycle)
    speed_bound: str = "pairwise"         # "paper" = (17)-(18); "pairwise" = per-neighbour closing limit
    bound_margin: float = 0.95            # pairwise: fraction of the half-gap a robot may close per step
    bound_clearance: float = 0.02  # m; "pairwise": keep this much air between bodies (wheeled robots creep)
    distance_bandwidth: float = 0.7       # m; 0 = off (paper; deadlocks 3/60 small lattices). Weights psi(rho*/rho_0) * exp(-d^2 / 2b^2)
    capture: bool = True                  # within the capture radius of a target no nearer neighbour holds: go onto it
    capture_fraction: float = 0.6         # capture radius as a fraction of the target spacing l; 0 = delta_1.
                                          # 0.6 vs delta_1: faster, and with m > n robots no longer park between
                                          # free targets (docs/controller.md, "Capture radius")
    vacancy_speed: float = 2.0            # m/s toward the vacancy hop gradient when no weight is positive; 0 = off
    vacancy_relay: str = "stamped"        # "hop" = plain distance vector (min hop; loops keep dead vacancies alive);
                                          # "stamped" = each report carries the time it was seen; adopt the freshest,
                                          # drop it after vacancy_ttl s or when the vacancy is in one's own range
    vacancy_ttl: float = 3.0              # s, age after which a relayed vacancy report is discarded ("stamped")
    vacancy_drop_in_range: bool = False   # "stamped": a robot with no free target drops a report of a vacancy inside
                                          # its own range (it sees it as taken). Off: 5-10 % slower clean runs when on
                                          # (the robots that drop it idle), no measurable gain under failures
                                          # (docs/controller.md, "dna at n = 50")
    target_margin: float = 0.0            # m; Q_i = targets within r_s - target_margin, so every robot within delta_1
                                          # of a target in Q_i is in N_i (else a target at 1.68 m whose occupant sits
                                          # at 1.72 m looks free); 0 = the paper's Q_i
    vacancy_queue: bool = False           # a stuck robot waits while a neighbour that headed for the same vacancy
                                          # last cycle is nearer to it (one robot at a time goes for a vacancy)
    vacancy_memory: bool = True           # the robot is its own relay candidate: with no neighbour holding a report
                                          # it keeps its last one (aged one hop per cycle) instead of forgetting it
    vacancy_guidance: bool = True         # a robot that sees no target but holds a vacancy report heads for it
                                          # instead of the nearest target (13) (else it chatters on the edge of Q_i:
                                          # guidance pulls it in, it sees all targets occupied, escape pulls it out)
    escape_yields: bool = True            # an escaping robot drops the part of its escape velocity that presses on a
                                          # neighbour within r_avoid that broadcast "capturing" last cycle (it slides
                                          # round it instead of shoving it off its target via (16))
    shift_angle: float = 60.0             # deg; > 0: a settled robot with a blocked robot within reach (h_i < n) moves
                                          # onto a free target within this angle of its hop gradient (8) (away from
                                          # the blocked robots), so the vacancy walks toward them one target per
                                          # shift (the paper's intent for (8)-(10), which capture would otherwise
                                          # cancel); 0 = off
    capture_priority: bool = False        # a capturing robot ignores the avoidance push (16) of non-capturing
                                          # neighbours (the pairwise bound alone keeps the pair apart)

    def __post_init__(self) -> None:
        for name in ("r_s", "r_body", "v_max", "sigma", "rho_0", "kappa_1"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise InputError(f"params.{name} must be > 0, got {value}")
        for name in ("r_avoid", "delta_1", "omega_1", "omega_2", "kappa_a", "kappa_rho", "kappa_c",
                     "distance_bandwidth", "vacancy_speed", "vacancy_ttl", "target_margin", "capture_fraction",
                     "bound_clearance"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InputError(f"params.{name} must be >= 0, got {value}")
        if self.variant not in VARIANTS:
            raise InputError(f"params.variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.blocked_rule not in ("occupied", "no-weight"):
            raise InputError(f"params.blocked_rule must be 'occupied' or 'no-weight', got {self.blocked_rule!r}")
        if self.density_rule not in ("all", "closer"):
            raise InputError(f"params.density_rule must be 'all' or 'closer', got {self.density_rule!r}")
        if self.gradient_hop not in ("updated", "broadcast"):
            raise InputError(f"params.gradient_hop must be 'updated' or 'broadcast', got {self.gradient_hop!r}")
        if self.speed_bound not in ("paper", "pairwise"):
            raise InputError(f"params.speed_bound must be 'paper' or 'pairwise', got {self.speed_bound!r}")
        if self.vacancy_relay not in ("hop", "stamped"):
            raise InputError(f"params.vacancy_relay must be 'hop' or 'stamped', got {self.vacancy_relay!r}")
        if self.target_margin >= self.r_s:
            raise InputError(f"params.target_margin ({self.target_margin}) must be below r_s ({self.r_s})")
        if not 0 < self.bound_margin <= 1:
            raise InputError(f"params.bound_margin must be in (0, 1], got {self.bound_margin}")
        if 2 * self.r_body >= self.r_s:
            raise InputError(f"params.r_s ({self.r_s}) must exceed the robot diameter 2 r_body ({2 * self.r_body})")

    def resolved(self) -> "MeanShiftParams":
        """The concrete readings in force: "literal" overrides every open choice with the printed one."""
        if self.variant == "improved":
            return self
        return replace(self, self_in_neighbourhood=True, blocked_rule="occupied", gradient_hop="updated",
                       speed_bound="paper", density_rule="all", distance_bandwidth=0.0, vacancy_speed=0.0, capture=False,
                       target_margin=0.0, capture_priority=False, vacancy_queue=False,
                       vacancy_guidance=False, vacancy_memory=False, escape_yields=False,
                       shift_angle=0.0)


PRESETS: dict[str, MeanShiftParams] = {
    # Sec. IV.A simulation values.
    "paper-sim": MeanShiftParams(),
    # Sec. IV.B experiment: r_s 1.2 m, v_max 0.2 m/s, l 0.6 m, omega_1 0.75; TurtleBot3 body.
    # The paper's sigma, delta_1, r_avoid are for l = 1 m; the experiment only lists what changed.
    "paper-experiment": MeanShiftParams(r_s=1.2, v_max=0.2, omega_1=0.75, r_body=0.105),
}


@dataclass(frozen=True)
class MeanShiftState:
    """What each robot broadcast in the previous control cycle."""

    hop_count: np.ndarray      # (n,) int, eq. (7); starts at n
    vacancy_hop: np.ndarray    # (n,) int, hops to the nearest robot that sees a free target (improved)
    vacancy_at: np.ndarray     # (n, 2) the free target that hop chain leads to (nan: none known)
    vacancy_stamp: np.ndarray  # (n,) time the relayed vacancy was last seen free (-inf: none known)
    escaping: np.ndarray       # (n,) bool, the robot headed for vacancy_at in the previous cycle
    capturing: np.ndarray      # (n,) bool, the robot was settling onto a target it holds (capture) last cycle
    target_tree: Any           # cKDTree over Q (the given target set; built once per stage)
    spacing: float = 1.0       # l: the smallest distance between two targets of Q (not a broadcast)


def init(n: int, targets: np.ndarray, params: MeanShiftParams, rng: np.random.Generator) -> MeanShiftState:
    """Algorithm 1's initial state: h_i(t_0) = n for every robot."""
    tree = cKDTree(np.asarray(targets, dtype=float))
    return MeanShiftState(
        hop_count=np.full(n, n, dtype=np.int64),
        vacancy_hop=np.full(n, n, dtype=np.int64),
        vacancy_at=np.full((n, 2), np.nan),
        vacancy_stamp=np.full(n, -np.inf),
        escaping=np.zeros(n, bool),
        capturing=np.zeros(n, bool),
        target_tree=tree,
        spacing=float(tree.query(tree.data, k=2)[0][:, 1].min()) if len(targets) > 1 else 1.0,
    )


def weight(z: np.ndarray) -> np.ndarray:
    """psi(z), eq. (15): 1 for z <= 0, (1 + cos(pi z)) / 2 for 0 < z < 1, 0 for z >= 1."""
    z = np.asarray(z, dtype=float)
    out = (z <= 0.0).astype(float)
    mid = (z > 0.0) & (z < 1.0)                                             # cos only where it is needed
    out[mid] = 0.5 * (1.0 + np.cos(np.pi * z[mid]))
    return out


def gaussian(d: np.ndarray, sigma: float) -> np.ndarray:
    """exp(-d^2 / (2 sigma^2)): g(d) of eq. (5) for d <= r_s (pairs already known to be within r_s)."""
    return np.exp(-(d * d) / (2.0 * sigma * sigma))


def influence(d: np.ndarray, sigma: float, r_s: float) -> np.ndarray:
    """g(d), eq. (5): exp(-d^2 / (2 sigma^2)) for d <= r_s, else 0."""
    return np.where(d <= r_s, gaussian(d, sigma), 0.0)


def group_order(group: np.ndarray, dist: np.ndarray, r_s: float, groups: int) -> tuple[np.ndarray, np.ndarray]:
    """The order that sorts entries by (group, dist), for integer groups in [0, groups) and distances in [0, r_s],
    and the sorted keys (int64; equal keys are ties).

    key = group (2 r_s + 1) + dist is a float >= 0, and non-negative doubles order like their IEEE bit
    patterns read as int64. The entry index is written into the low bits of that pattern, so one
    np.sort of int64 gives the order (about 2x faster than np.argsort of the float key). Distances
    that differ by less than those low bits are a tie (about 1e-9 m at n = 350, 3e-8 m at n = 2000),
    and ties keep their input order. If that tie width would exceed 1e-7 m (several thousand robots),
    a stable np.argsort of the float key is used instead (exact ties only).
    """
    key = group * (2.0 * r_s + 1.0) + dist
    count = len(key)
    bits = max(count - 1, 1).bit_length()
    if groups * (2.0 * r_s + 1.0) * 2.0 ** (bits - 52) > 1e-7:             # the largest key's tie width: too coarse
        order = np.argsort(key, kind="stable")
        return order, key[order].view(np.int64)
    low = (1 << bits) - 1
    packed = key.view(np.int64) & ~low
    packed |= np.arange(count)
    packed.sort()
    return packed & low, packed & ~low


def run_starts(values: np.ndarray) -> np.ndarray:
    """For a sorted array, the index of the first element equal to each element."""
    count = len(values)
    change = np.empty(count, bool)
    change[:1] = True
    np.not_equal(values[1:], values[:-1], out=change[1:])
    starts = change.nonzero()[0]
    length = np.empty(len(starts), np.int64)                                # of each run
    length[:-1] = starts[1:] - starts[:-1]
    length[-1:] = count - starts[-1:]
    return np.repeat(starts, length)


def first_where(robot: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Index of each robot's first entry with `mask` set, for entries already sorted by robot (and,
    within a robot, by preference: the robot-target table is sorted by distance, so this is the nearest)."""
    idx = mask.nonzero()[0]
    g = robot[idx]
    starts = np.empty(len(g), bool)
    starts[:1] = True
    np.not_equal(g[1:], g[:-1], out=starts[1:])
    return idx[starts]


def freshest_relay(ci: np.ndarray, cj: np.ndarray, n: int, hop: np.ndarray,
                   stamp: np.ndarray | None = None) -> np.ndarray:
    """Per robot i, the relay candidate j (over the pairs (ci, cj), each j at most once per i) whose
    vacancy report wins: the freshest `stamp` (if given), then the fewest `hop`s, then the lowest j;
    -1 for a robot with no candidate. Two group extrema instead of a sort: hop (n + 1) + j orders by
    (hop, j) exactly, and its minimum names j."""
    if stamp is not None:
        s = stamp[cj]
        freshest = np.full(n, -np.inf)
        np.maximum.at(freshest, ci, s)
        alive = (s == freshest[ci]).nonzero()[0]
        ci, cj = ci[alive], cj[alive]
    key = hop[cj] * (n + 1) + cj
    none = (n + 1) ** 2                                                     # above every key: hop <= n, j < n
    best = np.full(n, none)
    np.minimum.at(best, ci, key)
    return np.where(best < none, best % (n + 1), -1)


def hop_gradient(P: np.ndarray, ni: np.ndarray, nj: np.ndarray, nd: np.ndarray,
                 h_prev: np.ndarray, h_self: np.ndarray, h_min: np.ndarray | None = None,
                 offsets: np.ndarray | None = None, h_prev_j: np.ndarray | None = None) -> np.ndarray:
    """Eq. (8): (h_i - h_i^min) * sum over j in N_i^h of (p_i - p_j) / ||p_i - p_j||.

    h_prev: the hop counts the neighbours broadcast last cycle; h_self: the h_i used in (8);
    h_min: min over j in N_i of h_prev[j] (computed here when not given); offsets: p_i - p_j per
    pair as complex numbers (safety.neighbour_pairs(..., offsets=True); computed here when not given);
    h_prev_j: h_prev[nj] (computed here when not given).
    Points away from the neighbours with the smallest hop count (i.e. away from blocked robots).
    """
    n = len(P)
    if h_prev_j is None:
        h_prev_j = h_prev[nj]
    if h_min is None:
        h_min = group_min(h_prev_j.astype(float), ni, n, empty=np.inf)
    on_min = (h_prev_j == h_min[ni]).nonzero()[0]
    i, inv = ni[on_min], 1.0 / np.maximum(nd[on_min], 1e-12)
    if offsets is None:
        z = as_complex(P)
        o = z[i] - z[nj[on_min]]
    else:
        o = offsets[on_min]
    factor = np.where(np.isfinite(h_min), h_self - h_min, 0.0)
    return columns(factor * np.bincount(i, weights=o.real * inv, minlength=n),
                   factor * np.bincount(i, weights=o.imag * inv, minlength=n))


def step(sensed: Sensed, state: MeanShiftState, params: MeanShiftParams,
         rng: np.random.Generator) -> tuple[np.ndarray, MeanShiftState]:
    """One control cycle of Algorithm 1 for every robot at once; returns v_i (11)+(18) and the broadcasts."""
    p = params.resolved()
    P = np.asarray(sensed.positions, dtype=float)
    Q = np.asarray(sensed.targets, dtype=float)
    n = len(P)
    active = np.ones(n, bool) if sensed.active is None else np.asarray(sensed.active, bool)

    # --- neighbours N_i (self excluded here; added back where the literal reading holds i) ---
    robot_tree = cKDTree(P)
    ni, nj, nd, offsets = neighbour_pairs(P, p.r_s, robot_tree, offsets=True)
    # --- targets Q_i within r_s of robot i, and every robot-target distance within r_s ---
    rt = robot_tree.sparse_distance_matrix(state.target_tree, p.r_s, output_type="ndarray")
    ri, tk, td = rt["i"], rt["j"], rt["v"]                                  # (robot, target, distance), any order

    # --- local density (4)-(5) and the occupancy test of (6), from (i, j, k) triples ---
    with_occupancy = p.blocked_rule == "occupied"
    density, occupied = _density(P, ri, tk, td, n, p, with_occupancy=with_occupancy, saturate=True)
    if p.target_margin > 0:                                                 # Q_i: targets within r_s - margin
        in_q = td <= p.r_s - p.target_margin
        ri, tk, td, density = ri[in_q], tk[in_q], td[in_q], density[in_q]
        occupied = None if occupied is None else occupied[in_q]
    has_targets = np.bincount(ri, minlength=n) > 0                          # |Q_i| != 0
    # --- hop counts (7): from the neighbours' broadcasts of the previous cycle ---
    h_prev = state.hop_count
    h_prev_j = h_prev[nj]
    h_min = group_min(h_prev_j.astype(float), ni, n, empty=np.inf)        # min over j in N_i, j != i
    if p.self_in_neighbourhood:
        h_min_eq7 = np.minimum(h_min, h_prev)
    else:
        h_min_eq7 = h_min

    # --- the blocked-robot test ---
    if p.blocked_rule == "occupied":                                        # eq. (6)
        free_count = np.bincount(ri, weights=(~occupied).astype(float), minlength=n)
        blocked = has_targets & (free_count == 0)
    else:
        blocked = None                                                      # decided after the weights

    z_local = p.omega_1 * density / p.rho_0                                 # psi(z_local): psi of the plain density
    # Every weight below is 0 where psi of the plain density is 0 (phi >= 0 only raises rho*), and a
    # pair of weight 0 adds nothing to any sum: from here on only the "live" pairs are kept (about a
    # fifth of them once most targets are held). |Q_i| and test (6) above used every pair.
    # The live pairs are then sorted by (robot, distance), so a robot's first pair with a property is its
    # nearest such target (`first_where`).
    live = (z_local < 1.0).nonzero()[0]                                     # psi(z) = 0 for z >= 1 (15) ...
    w_local = weight(z_local[live])
    keep = (w_local > 0).nonzero()[0]                                       # ... and where cos(pi z) rounds to -1
    keep = keep[group_order(ri[live[keep]], td[live[keep]], p.r_s, n)[0]]
    live, w_local = live[keep], w_local[keep]
    ri, tk, td, density = ri[live], tk[live], td[live], density[live]
    x, y = P[:, 0], P[:, 1]
    z = as_complex(P)
    oz = as_complex(Q)[tk] - z[ri]                                          # q_k - p_i over the live pairs
    ox, oy = oz.real, oz.imag

    def improved_weights(grad: np.ndarray, is_blocked: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eqs. (9)-(10) and (15): psi(rho* / rho_0) per pair, rho* = omega_1 rho + omega_2 phi, phi the
        angle between grad h_i and q_k - p_i over pi. Also returns |grad h_i| per robot and the cosine
        per pair (the shift below reuses it; 0 where it was not needed).
        Every pair here is live (plain psi > 0): the others have weight 0 whatever phi is."""
        gnorm = np.hypot(grad[:, 0], grad[:, 1])
        no_phi = gnorm == 0                                                 # phi = 0 when grad h_i = 0
        if is_blocked is not None:
            no_phi |= is_blocked
        no_phi = no_phi[ri]
        w = np.where(no_phi, w_local, 0.0)
        idx = (~no_phi).nonzero()[0]
        r = ri[idx]
        g, o = as_complex(grad)[r], oz[idx]
        # cos of the angle; a robot exactly on q_k gets cos = 0, phi = 1/2
        cos_needed = (g.real * o.real + g.imag * o.imag) / np.maximum(gnorm[r] * td[idx], 1e-12)
        phi = np.arccos(np.minimum(np.maximum(cos_needed, -1.0), 1.0)) / np.pi
        w[idx] = weight((p.omega_1 * density[idx] + p.omega_2 * phi) / p.rho_0)
        cos = np.zeros(len(ri))
        cos[idx] = cos_needed
        return w, gnorm, cos

    # h_i of this cycle for common robots, eq. (7), capped at n
    h_common = np.minimum(h_min_eq7 + 1, n)
    if p.blocked_rule == "occupied":
        h_new = np.where(blocked, 0, h_common)
        h_self = h_new if p.gradient_hop == "updated" else h_prev
        grad = hop_gradient(P, ni, nj, nd, h_prev, h_self.astype(float), h_min, offsets, h_prev_j)
        w, gnorm, cos = improved_weights(grad, blocked)
    else:
        # "no-weight": blocked iff every psi(rho*/rho_0) is zero. The gradient needs h_i first, so the
        # robot evaluates its weights with last cycle's role, then settles its role for this cycle.
        h_self = h_prev if p.gradient_hop == "broadcast" else h_common
        grad = hop_gradient(P, ni, nj, nd, h_prev, h_self.astype(float), h_min, offsets, h_prev_j)
        w, gnorm, cos = improved_weights(grad, None)
        blocked = has_targets & (np.bincount(ri, minlength=n) == 0)        # no live pair: every psi is 0
        h_new = np.where(blocked, 0, h_common)
    h_new = np.where(has_targets, h_new, h_prev).astype(np.int64)           # Algorithm 1, line 2

    # --- mean-shift velocity (14), optionally with a distance factor in the weights ---
    if p.distance_bandwidth > 0:                                            # w >= 0: only w > 0 can change
        pos = w.nonzero()[0]
        tp = td[pos]
        w[pos] *= np.exp(-(tp * tp) / (2.0 * p.distance_bandwidth ** 2))
    wsum = np.bincount(ri, weights=w, minlength=n)
    positive = wsum > 0
    denom = np.where(positive, wsum, 1.0)                                   # 0 when every weight is 0 (num is 0 too)
    mean_shift = columns(p.kappa_rho * np.bincount(ri, weights=w * ox, minlength=n) / denom,
                         p.kappa_rho * np.bincount(ri, weights=w * oy, minlength=n) / denom)

    # --- capture (improved): a robot within delta_1 of a target that no nearer neighbour holds treats it
    # as its own (the paper's "approximately occupied" radius) and settles on it: no parking between
    # two free targets, no flipping ---
    capturing = np.zeros(n, bool)
    if p.capture:
        radius = p.capture_fraction * state.spacing if p.capture_fraction > 0 else p.delta_1
        own = td <= radius                                                  # (live pairs only: psi > 0)
        if own.any():
            first = first_where(ri, own)                                    # the nearest such target
            mean_shift[ri[first]] = p.kappa_rho * oz[first].view(float).reshape(-1, 2)
            capturing[ri[first]] = True
        if p.shift_angle > 0 and p.variant == "improved":
            shifter = capturing & (h_prev < n) & (gnorm > 0)               # per robot
            cand = (w > 0) & (td > p.delta_1) & shifter[ri] & (cos >= np.cos(np.radians(p.shift_angle)))
            if cand.any():
                first = first_where(ri, cand)
                mean_shift[ri[first]] = p.kappa_rho * oz[first].view(float).reshape(-1, 2)
                capturing[ri[first]] = False

    # --- guidance velocity (12)-(13): robots that see no target head for the nearest one ---
    guidance = np.zeros((n, 2))
    outside = ~has_targets
    if outside.any():
        _, nearest = state.target_tree.query(P[outside])
        to_target = Q[nearest] - P[outside]
        guidance[outside] = p.kappa_a * to_target / np.maximum(np.hypot(to_target[:, 0], to_target[:, 1]), 1e-12)[:, None]

    # --- vacancy hop count (improved): robots with no positive weight head for a free target that a
    # chain of neighbours reported (distance-vector style: each robot relays the hop count and the
    # location of the nearest vacancy it knows of, one hop per control cycle) ---
    vacancy_hop, vacancy_at, vacancy_stamp = state.vacancy_hop, state.vacancy_at, state.vacancy_stamp
    escape = np.zeros((n, 2))
    if p.vacancy_speed > 0:
        # a robot "sees a vacancy" if a target in range has positive weight and is not the one it is on
        free = (w > 0) & (td > p.delta_1)
        first = first_where(ri, free)                                       # nearest free target first
        seer = ri[first]                                                    # the robots that see a vacancy
        hop_prev, at_prev, stamp_prev = state.vacancy_hop, state.vacancy_at, state.vacancy_stamp
        t_now = float(sensed.t)
        ci_, cj_ = ni, nj                                                   # relay candidates (i, j)
        if p.vacancy_memory:
            ci_, cj_ = np.concatenate((ni, np.arange(n))), np.concatenate((nj, np.arange(n)))
        # the candidate with the smallest broadcast vacancy hop count, ties to the lowest index ("hop"),
        # after the freshest report first ("stamped")
        relay = freshest_relay(ci_, cj_, n, hop_prev, stamp_prev if p.vacancy_relay == "stamped" else None)
        has_relay = relay >= 0
        r = np.maximum(relay, 0)                                            # the relay j (0: none, masked below)
        relay_hop = np.where(has_relay, hop_prev[r], n)
        at_r = as_complex(at_prev)[r]                                       # its report, x + iy
        at_x, at_y = at_r.real, at_r.imag
        valid = has_relay & (relay_hop < n) & np.isfinite(at_x)
        if p.vacancy_relay == "stamped":
            valid &= stamp_prev[r] >= t_now - p.vacancy_ttl - 1e-9
            if p.vacancy_drop_in_range:
                # a robot that sees no free target discards a report of a vacancy within its own range Q_i
                seen = np.hypot(at_x - x, at_y - y) <= p.r_s - p.target_margin  # nan: False
                valid &= ~seen
        # a robot that sees a vacancy reports it (hop 0, now); else the relayed report, one hop older; else none
        vacancy_hop = np.where(valid, np.minimum(relay_hop + 1, n), n).astype(np.int64, copy=False)
        vacancy_hop[seer] = 0
        at_z = np.where(valid, at_r, complex(np.nan, np.nan))
        at_z[seer] = as_complex(Q)[tk[first]]
        vacancy_at = at_z.view(float).reshape(n, 2)
        vacancy_stamp = np.where(valid, stamp_prev[r], -np.inf)
        vacancy_stamp[seer] = t_now
        stuck = (has_targets & ~positive) | (outside if p.vacancy_guidance else False)
        stuck &= np.isfinite(at_z.real)
        if p.vacancy_queue and len(ni):
            # j (a neighbour) heads for the same vacancy as i per j's last broadcast and is nearer to it
            same = state.escaping[nj] & np.all(np.abs(at_prev[nj] - vacancy_at[ni]) < 1e-9, axis=1)
            ahead = same & (np.linalg.norm(P[nj] - vacancy_at[ni], axis=1) < np.linalg.norm(P[ni] - vacancy_at[ni], axis=1))
            waiting = np.bincount(ni, weights=ahead, minlength=n) > 0
            stuck &= ~waiting
        to_vacancy = at_z[stuck] - z[stuck]
        escape[stuck] = (p.vacancy_speed * to_vacancy.view(float).reshape(-1, 2)
                         / np.maximum(np.hypot(to_vacancy.real, to_vacancy.imag), 1e-12)[:, None])

    escaping = (escape[:, 0] != 0) | (escape[:, 1] != 0)
    if p.escape_yields and escaping.any():
        press = (escaping[ni] & state.capturing[nj] & (nd < p.r_avoid)).nonzero()[0]
        if len(press):
            pi, o, d = ni[press], offsets[press], np.maximum(nd[press], 1e-12)
            ux, uy = -o.real / d, -o.imag / d                               # (p_j - p_i) / d_ij
            e = as_complex(escape)[pi]
            into = np.maximum(e.real * ux + e.imag * uy, 0.0)
            speed = np.hypot(escape[:, 0], escape[:, 1])
            escape = escape - columns(np.bincount(pi, weights=into * ux, minlength=n),
                                      np.bincount(pi, weights=into * uy, minlength=n))
            new_speed = np.hypot(escape[:, 0], escape[:, 1])
            escape *= np.where(new_speed > speed, speed / np.maximum(new_speed, 1e-12), 1.0)[:, None]
    guidance[escaping] = 0.0                                                # the report replaces (13)

    # --- collision avoidance (16): j in N_i with d_ij <= r_avoid (never i itself) ---
    include = ~(capturing[ni] & ~capturing[nj]) if p.capture_priority else None   # capturers ignore non-capturers
    avoidance = avoidance_velocity(P, ni, nj, nd, p.r_avoid, p.kappa_c, include, offsets)

    v = guidance + mean_shift + avoidance + escape                          # eq. (11)
    v = bound_velocity(v, P, ni, nj, nd, sensed.dt, p.r_body, p.v_max, rule=p.speed_bound, margin=p.bound_margin,
                       clearance=p.bound_clearance, offsets=offsets)
    v[~active] = 0.0
    return v, MeanShiftState(hop_count=h_new, vacancy_hop=vacancy_hop, vacancy_at=vacancy_at,
                             vacancy_stamp=vacancy_stamp, escaping=escaping, capturing=capturing,
                             target_tree=state.target_tree, spacing=state.spacing)


def _density(P: np.ndarray, ri: np.ndarray, tk: np.ndarray, td: np.ndarray, n: int,
             p: MeanShiftParams, with_occupancy: bool = True, saturate: bool = False
             ) -> tuple[np.ndarray, np.ndarray | None]:
    """rho_{i,k} of eq. (4) and the occupancy flag of (6) for every (robot i, target k) pair within r_s
    (the flag only `with_occupancy`; None otherwise: only blocked_rule "occupied" uses it).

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
        return np.zeros(0), (np.zeros(0, bool) if with_occupancy else None)
    # work on the entries sorted by (target, distance): within a target's group, the entries before
    # entry a are the robots at most as far from q_k as robot a
    order, key_s = group_order(tk, td, p.r_s, int(tk.max()) + 1)
    ri_s, td_s, tk_s = ri[order], td[order], tk[order]
    index = np.arange(e_count)
    group_start = run_starts(tk_s)                                          # first entry of each one's group
    if p.density_rule == "closer":
        # strictly nearer robots only: those before the first entry at the same distance (a tie: neither counts)
        count = run_starts(key_s) - group_start
    else:
        count = index - group_start                                         # every earlier entry; mirrored below
    g = p.kappa_1 * gaussian(td_s, p.sigma)                                 # kappa_1 g(||p_j - q_k||), (5): all within r_s
    zs = as_complex(P)[ri_s]
    saturated = None
    if saturate and p.density_rule == "closer" and not with_occupancy:
        to_first = zs - zs[group_start]                                     # p_i - p_j, j the robot nearest q_k
        saturated = ((count > 0) & (p.omega_1 * g[group_start] / p.rho_0 >= 1.0)
                     & (to_first.real * to_first.real + to_first.imag * to_first.imag <= p.r_s * p.r_s))
        count = np.where(saturated, 0, count)
    # entry e is paired with count[e] candidates j: the entries group_start[e] .. group_start[e] + count[e] - 1,
    # laid out in one flat array, entry after entry
    a = np.repeat(index, count)                                             # entry a, once per candidate j ...
    b = np.arange(len(a)) + (group_start - (np.cumsum(count) - count))[a]   # ... and j's entry
    if p.density_rule == "all":                                             # mirrored: every other entry
        a, b = np.concatenate((a, b)), np.concatenate((b, a))
    dz = zs[a] - zs[b]                                                      # p_i - p_j
    dx, dy = dz.real, dz.imag
    keep = dx * dx + dy * dy <= p.r_s * p.r_s                               # j in N_i
    summed = np.bincount(a, weights=g[b] * keep, minlength=e_count).astype(float, copy=False)  # (int if no triple)
    if saturated is not None:
        summed[saturated] = np.inf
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
    return density, occupied


make_params = make_params_for("meanshift", MeanShiftParams, PRESETS)

SPEC = ControllerSpec(
    name="meanshift", params_type=MeanShiftParams, presets=PRESETS, init=init, step=step, make_params=make_params,
    # every per-robot field of MeanShiftState is what the robot broadcast (message loss acts on them)
    broadcast_fields=("hop_count", "vacancy_hop", "vacancy_at", "vacancy_stamp", "escaping", "capturing"),
)
