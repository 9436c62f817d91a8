"""The paper's distributed mean-shift shape-formation law: eqs. (3)-(18) and Algorithm 1.

Symbols (paper -> code):
    p_i -> positions[i]            q_k -> targets[k]            N_i -> neighbours of i within r_s
    Q_i -> targets within r_s of i rho_{i,k} -> density         rho*_{i,k} -> improved density
    h_i -> hop_count[i]            grad h_i -> hop_gradient     phi_{i,k} -> angle_term
    psi -> weight()                v^a, v^p, v^c -> guidance, mean_shift, avoidance

Distributed semantics: everything robot i uses is (a) positions of robots within r_s of it,
(b) targets within r_s of it (and, for the guidance term (13), the target set Q it is given),
(c) what its neighbours broadcast in the previous control cycle (`MeanShiftState`: hop counts,
vacancy reports, "capturing", "escaping"), read only over the pairs `heard_pairs` returns.
The code is vectorised over all robots with sparse (robot, neighbour) and (robot, target) pair
lists from cKDTree; no Python loop runs over robots.

`step` runs named stages, each a function of its own (and tested on its own):
`sense` (N_i, Q_i) -> `heard_pairs` -> `local_density` (4)-(6) -> `hop_counts` (7) -> `live_pairs`
(pairs whose weight can be positive; `drop_covered_targets` beside failed robots, meanshift_failures.py)
-> `roles_and_weights` (7)-(10), (15) with `hop_gradient` (8) and `pair_weights` -> `mean_shift_velocity`
(14) -> `capture_and_shift`, `follow_shifts` (meanshift_capture.py), `keep_shifting` (meanshift_commit.py) ->
`guidance_velocity` (12)-(13) -> `vacancy_relay`, `vacancy_escape`, `yield_to_capturers`
(meanshift_vacancy.py), `approach_unheard` (meanshift_radio.py) -> avoidance (16) and the bound
(17)-(18) (safety.py). The density lives in meanshift_density.py, the sorted pair tables in
meanshift_tables.py; with m > n targets, `init` picks the law's own target set (meanshift_spares.py).

Two readings are implemented, selected by `MeanShiftParams.variant`:

- "literal": the equations as printed. N_i = {j : ||p_i - p_j|| <= r_s} holds i itself in (4), (6),
  (7); (8) uses the freshly updated h_i; the bound (17)-(18) is the single speed cap; a robot whose
  weights are all 0 gets v^p = 0.
- "improved" (default): the smallest changes we found necessary to converge in every trial.
  Each is its own field so it can be switched off and measured (see docs/controller.md):
  i excluded from its own N_i; blocked = "every weight is zero"; (8) uses the robot's previous
  broadcast h_i; a per-neighbour collision bound; a distance factor in the mean-shift weights;
  capture of a target within a capture radius; a time-stamped vacancy relay that leads robots that see no
  free target toward robots that do; and the "shift": a settled robot near blocked robots steps onto
  a free target along its hop gradient (8), so the vacancy walks toward them. For large robots and
  real conditions: a robot the bound would all but stop slides (`slide_below`); with m > n the
  deepest spare targets stay free (`spare_targets`); a robot reads its own last state from memory,
  not from its late broadcast (`own_memory`).
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from ..validation import check_value, rule
from .base import ControllerSpec, Sensed, make_params_for
from .meanshift_density import LivePairs, live_pairs, local_density, targets_in_q, weight
from .meanshift_commit import keep_shifting
from .meanshift_failures import drop_covered_targets
from .meanshift_radio import approach_unheard
from .meanshift_sequence import sequence_init, sequence_update, with_given_up
from .meanshift_spares import law_targets
from .meanshift_capture import (
    capture_and_shift,
    capture_gains,
    follow_shifts,
    hold_on_target,
    hold_target_range,
    nearest_holder,
    targets_past_holds,
)
from .meanshift_tables import Moves, NeighbourPairs, SensedTargets
from .meanshift_vacancy import (
    VacancyReports,
    vacancy_escape,
    vacancy_relay,
    yield_to_capturers,
)
from .safety import (
    as_complex,
    avoidance_velocity,
    bound_velocity,
    columns,
    filled,
    group_min,
    neighbour_pairs,
)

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
    speed_bound: str = "pairwise"         # "paper" = (17)-(18); "pairwise" = per-neighbour closing limit;
                                          # "slide" = pairwise after removing the excess closing part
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
    vacancy_ttl: float = 20.0             # s, age after which a relayed vacancy report is discarded ("stamped"); a
                                          # report ages one cycle per hop, so this also caps how far it travels
                                          # (3 s = 30 hops left blocked robots in mazes without any report; 10 s
                                          # left one maze robot, n = 350, 100 hops from the last vacancy)
    vacancy_skip_seen: bool = rule(True, help="a robot does not adopt a report of a vacancy inside its own range")
    # (it sees that target taken, or it would report it itself): it takes the next freshest report instead;
    # without it, loops of stuck robots relay a taken target among themselves until the TTL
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
    capture_gain: float = rule(10.0, lo=0.0, help="1/s, gain of the capture and shift moves; 0 = kappa_rho")
    # a capturing or shifting robot with no neighbour within r_avoid moves at capture_gain (q_k - p_i), bounded
    # by v_max (capture_gains); 1 / dt reaches the target in one step instead of approaching it exponentially
    shift_follow: bool = rule(True, help="a settled robot follows a neighbour that shifts deeper")
    # a settled robot that would shift also moves onto the adjacent target a neighbour is leaving by a shift
    # (last cycle's "shifting" broadcast), so a strand moves up one hop per cycle (follow_shifts)
    capture_unique: bool = rule(True, help="a robot captures only a target it is the nearest robot to")
    # ties to the lower index (nearest_holder): two robots equally near one target otherwise both capture it
    # and hold each other at the equilibrium of the pull and the avoidance (16)
    earshot_speed: float = rule(1.0, lo=0.0, help="m/s; a waiting robot moves toward its nearest target while it "
                                "cannot hear that target's holder (a radio shorter than r_s); 0 = off")
    # meanshift_radio.approach_unheard: with the radio as long as r_s every sensed robot is heard and it never acts
    localisation_margin: float = rule(0.0, lo=0.0, hi=1.0, help="m, a known bound on each robot's localisation "
                                      "error; the pairwise bound keeps 2 x this more air between bodies")
    # two fixes each off by e can show a pair 2 e farther apart than it is: the bound's clearance must cover it
    # (body_clearance); a 3 cm bias with 0 here let bodies overlap by 3.8 cm (docs/controller.md, "Localisation")
    shift_commit: bool = rule(True, help="a robot that shifted toward a free target keeps going to it while it "
                              "still sees it free, instead of capturing the target it is leaving again")
    # meanshift_commit.keep_shifting: the shift test depends on the hop gradient (8), which can flip every cycle;
    # robot and target then alternate between capture and shift, 0.2 m to and fro, for good
    capture_past_failed: bool = rule(True, help="a capturing robot is not pushed off its target by a failed "
                                     "neighbour: no avoidance (16) from it, and it does not count as crowding")
    # a robot knows a neighbour within radio range has failed when it stops broadcasting (Sensed.active); a dead
    # robot stopped between targets otherwise holds a settling robot 0.1 m off its target for good
    own_memory: bool = rule(True, help="a robot reads its own hop count and vacancy report from its memory, not "
                            "from its broadcast as the neighbours hear it (late or lost)")
    # with latency the broadcast a robot's neighbours act on is 3 cycles old; without a private copy the robot
    # itself acted on its own 3-cycle-old h_i and report (docs/controller.md, "Latency")
    hop_age: bool = rule(False, help="a robot adds to a neighbour's hop count the control cycles by which that "
                         "broadcast is older than one (its time stamp), as if it had been relayed on time")
    # eq. (7) assumes last cycle's h_j; a broadcast a cycles old (latency, lost messages) makes a vanished
    # blocked robot's hop counts count up a times slower, and settled robots keep shifting along the stale
    # gradient (8) (docs/controller.md, "Latency"); with every broadcast one cycle old it changes nothing
    spare_targets: float = rule(0.75, lo=0.0, hi=1.0, help="with m > n targets, the fraction of the m - n spare "
                                "targets the law leaves out: the deepest in the target graph; 0 = off")
    # meanshift_spares: free targets otherwise end anywhere, and cut a one-robot-wide strand in two
    # (docs/controller.md, "Failures with spare targets")
    slide_below: float = rule(0.05, lo=0.0, hi=1.0, help="a robot that the pairwise bound slows below this "
                              "fraction of its velocity slides along the neighbour instead (the \"slide\" bound); 0 = off")
    # robots pressing on one another at the bound from either side otherwise all stop for good: seen with
    # TurtleBot3 Waffle Pis (r_body 0.2377 m at spacing 0.6 m), two robots pushing toward a free target behind
    # a third that captures its own (docs/robots.md, "Large robots")
    hold_radius: float = rule(0.0, lo=0.0, hi=0.5, help="m; > 0: a settled robot this close to its own target "
                              "stops there (a goal tolerance) instead of closing the last error; 0 = off")
    # meanshift_capture.hold_on_target: a wheeled robot turns a sideways error into a spin in place and orbits its
    # target (diff_drive.unicycle_commands' spiral); below the stage tolerance, so M2 is unaffected
    hop_sequence: int = rule(0, lo=0, hi=1000, help="cycles; > 0: hop counts carry their blocked source's time "
                             "stamp; a robot that hears late and whose stamp has not advanced for this many cycles "
                             "drops the source (meanshift_sequence, DSDV-like: not counted up); 0 = off")

    def __post_init__(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in fields(self):
            if "rule" in f.metadata:
                check_value(getattr(self, f.name), hints[f.name], f.metadata["rule"], f"params.{f.name}", "meanshift")
        for name in ("r_s", "r_body", "v_max", "sigma", "rho_0", "kappa_1"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise InputError(f"params.{name} must be > 0, got {value}")
        for name in ("r_avoid", "delta_1", "omega_1", "omega_2", "kappa_a", "kappa_rho", "kappa_c",
                     "distance_bandwidth", "vacancy_speed", "vacancy_ttl", "capture_fraction",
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
        if self.speed_bound not in ("paper", "pairwise", "slide"):
            raise InputError(f"params.speed_bound must be 'paper', 'pairwise' or 'slide', got {self.speed_bound!r}")
        if self.vacancy_relay not in ("hop", "stamped"):
            raise InputError(f"params.vacancy_relay must be 'hop' or 'stamped', got {self.vacancy_relay!r}")
        if not 0 < self.bound_margin <= 1:
            raise InputError(f"params.bound_margin must be in (0, 1], got {self.bound_margin}")
        if 2 * self.r_body >= self.r_s:
            raise InputError(f"params.r_s ({self.r_s}) must exceed the robot diameter 2 r_body ({2 * self.r_body})")

    @property
    def body_clearance(self) -> float:
        """m of air the pairwise bound keeps between two bodies as sensed: bound_clearance plus the pair's
        localisation error, 2 x localisation_margin."""
        return self.bound_clearance + 2.0 * self.localisation_margin

    def resolved(self) -> MeanShiftParams:
        """The concrete readings in force: "literal" overrides every open choice with the printed one."""
        if self.variant == "improved":
            return self
        return replace(self, self_in_neighbourhood=True, blocked_rule="occupied", gradient_hop="updated",
                       speed_bound="paper", density_rule="all", distance_bandwidth=0.0, vacancy_speed=0.0, capture=False,
                       vacancy_guidance=False, vacancy_memory=False, escape_yields=False, vacancy_skip_seen=False,
                       shift_follow=False, capture_gain=0.0, capture_unique=False,
                       shift_angle=0.0, earshot_speed=0.0, capture_past_failed=False, shift_commit=False,
                       slide_below=0.0, own_memory=False, hop_age=False, spare_targets=0.0,
                       hop_sequence=0)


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
    shifting: np.ndarray       # (n,) bool, the robot was leaving its target for a deeper one (shift) last cycle
    target_tree: Any           # cKDTree over Q (the given target set; built once per stage)
    spacing: float = 1.0       # l: the smallest distance between two targets of Q (not a broadcast)
    shift_goal: np.ndarray | None = None  # (n,) int: the target the robot shifted toward last cycle (-1: none);
    #                                       its own memory (shift_commit), not a broadcast
    own_hop: np.ndarray | None = None     # (n,) int: h_i as the robot itself computed it last cycle (own_memory;
    #                                       not a broadcast, so never late or lost); None: read hop_count
    hop_stamp: np.ndarray | None = None   # (n,) time the robot computed the hop_count it broadcast (hop_age,
    #                                       hop_sequence; None: not stamped)
    own_vacancy_hop: np.ndarray | None = None    # the robot's own last vacancy report (own_memory), likewise:
    own_vacancy_at: np.ndarray | None = None     # as vacancy_hop, vacancy_at, vacancy_stamp
    own_vacancy_stamp: np.ndarray | None = None
    source_stamp: np.ndarray | None = None   # hop_sequence (broadcasts): (n,) time and (n,) robot of the blocked
    source_id: np.ndarray | None = None      # source the hop count comes from; (n, 5) the robot's own memory
    source_memory: np.ndarray | None = None  # (meanshift_sequence); None: off


def init(n: int, targets: np.ndarray, params: MeanShiftParams, rng: np.random.Generator) -> MeanShiftState:
    """Algorithm 1's initial state: h_i(t_0) = n for every robot. The target tree holds the targets the
    law runs on: Q, or with `spare_targets` and m > n the n of them meanshift_spares.law_targets keeps."""
    Q = np.asarray(targets, dtype=float)
    tree = cKDTree(Q)
    spacing = float(tree.query(Q, k=2)[0][:, 1].min()) if len(Q) > 1 else 1.0
    spare = int(np.floor(params.resolved().spare_targets * max(len(Q) - n, 0) + 1e-9))
    if spare > 0:
        tree = cKDTree(Q[law_targets(Q, n, spacing, spare)])
    return MeanShiftState(
        hop_count=np.full(n, n, dtype=np.int64),
        vacancy_hop=np.full(n, n, dtype=np.int64),
        vacancy_at=np.full((n, 2), np.nan),
        vacancy_stamp=np.full(n, -np.inf),
        escaping=np.zeros(n, bool),
        capturing=np.zeros(n, bool),
        shifting=np.zeros(n, bool),
        target_tree=tree,
        shift_goal=np.full(n, -1, dtype=np.int64),
        **(own_memory_init(n) if params.resolved().own_memory else {}),
        hop_stamp=np.full(n, -np.inf) if params.resolved().hop_age or params.resolved().hop_sequence else None,
        spacing=spacing,
        **(sequence_init(n) if params.resolved().hop_sequence > 0 else {}),
    )


def own_memory_init(n: int) -> dict:
    """The initial private copies of `own_memory`: h_i = n and no vacancy report, as the broadcasts."""
    return {"own_hop": np.full(n, n, dtype=np.int64), "own_vacancy_hop": np.full(n, n, dtype=np.int64),
            "own_vacancy_at": np.full((n, 2), np.nan), "own_vacancy_stamp": np.full(n, -np.inf)}


def own_reads(state: MeanShiftState, p: MeanShiftParams) -> tuple[np.ndarray, VacancyReports | None]:
    """What a robot reads of its own last cycle: its h_i and its vacancy report. With `own_memory`, its
    private copies; else its broadcast fields as delivered (late or lost like anyone's; report None:
    the relay reads the broadcasts)."""
    if p.own_memory and state.own_hop is not None:
        return state.own_hop, VacancyReports(state.own_vacancy_hop, state.own_vacancy_at, state.own_vacancy_stamp,
                                             as_complex(state.own_vacancy_at))
    return state.hop_count, None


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


def sense(P: np.ndarray, target_tree: Any, p: MeanShiftParams
          ) -> tuple[NeighbourPairs, np.ndarray, np.ndarray, np.ndarray, cKDTree]:
    """What each robot senses within r_s: its neighbours N_i (i excluded; the literal reading adds i back
    where it holds) and the (robot, target, distance) entries of Q_i, in no particular order; and the
    robots' k-d tree."""
    robot_tree = cKDTree(P)
    nb = NeighbourPairs(*neighbour_pairs(P, p.r_s, robot_tree, offsets=True))
    rt = robot_tree.sparse_distance_matrix(target_tree, p.r_s, output_type="ndarray")
    return nb, rt["i"], rt["j"], rt["v"], robot_tree


def heard_pairs(nb: NeighbourPairs, comm_range: float | None = None) -> NeighbourPairs:
    """The pairs (i, j) over which robot i hears what j broadcast last cycle (hop counts, vacancy reports,
    "capturing", "escaping"): every neighbour in N_i when the radio reaches as far as r_s (the paper's
    case, `comm_range` None), else those within `comm_range` (a shorter radio: faults.comm_range); a
    neighbour beyond it is sensed but silent. Every broadcast value the law reads is read over these
    pairs, or through `meanshift_tables.heard_value`."""
    if comm_range is None:
        return nb
    keep = nb.dist <= comm_range
    return NeighbourPairs(nb.i[keep], nb.j[keep], nb.dist[keep], nb.offset[keep])


def aged_by(hop_stamp: np.ndarray | None, heard: NeighbourPairs, sensed: Sensed, p: MeanShiftParams
            ) -> np.ndarray | None:
    """`hop_age`: per heard pair, the control cycles by which j's hop count broadcast is older than the one
    cycle (7) assumes (from the time stamp it carries; 0 for a fresh one; None: nothing to add)."""
    if not p.hop_age or hop_stamp is None or not len(heard.j):
        return None
    age = float(sensed.t) - hop_stamp[heard.j]                              # -inf stamp (never heard): h_j = n
    extra = np.floor(np.minimum(age, 1e9) / max(float(sensed.dt), 1e-9) + 0.5) - 1.0
    return np.maximum(extra, 0.0).astype(np.int64) if (extra > 0).any() else None


def hop_counts(heard: NeighbourPairs, h_prev: np.ndarray, n: int, p: MeanShiftParams,
               aged: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (7) for a robot that is not blocked: h_i = min over j in N_i of h_j (last cycle's broadcasts) + 1,
    capped at n. `aged` (hop_age): cycles added to each heard pair's h_j. Returns (h_j per heard pair, as
    floats, h_i^min over j != i (inf: no neighbour), that h_i)."""
    h_prev_j = h_prev[heard.j] if aged is None else np.minimum(h_prev[heard.j] + aged, n)
    h_prev_j = h_prev_j.astype(float)                                       # (exact: h <= n)
    h_min = group_min(h_prev_j, heard.i, n, empty=np.inf)                  # min over j in N_i, j != i
    h_min_eq7 = np.minimum(h_min, h_prev) if p.self_in_neighbourhood else h_min
    return h_prev_j, h_min, np.minimum(h_min_eq7 + 1, n)


def hop_inputs(heard: NeighbourPairs, state: MeanShiftState, sensed: Sensed, n: int, p: MeanShiftParams
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (7) over the heard pairs (`hop_counts`), with late broadcasts aged (`hop_age`) and given-up
    sources read as h_j = n (`hop_sequence`). Returns (h_j per heard pair, h_i^min, h_i)."""
    aged = aged_by(state.hop_stamp, heard, sensed, p)
    if p.hop_sequence > 0:                                                  # given-up sources read h_j = n
        aged = with_given_up(aged, heard, state, n)
    return hop_counts(heard, state.hop_count, n, p, aged)


def pair_weights(live: LivePairs, grad: np.ndarray, is_blocked: np.ndarray | None, p: MeanShiftParams
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eqs. (9)-(10) and (15): psi(rho* / rho_0) per live pair, rho* = omega_1 rho + omega_2 phi, phi the
    angle between grad h_i and q_k - p_i over pi (phi = 0 where grad h_i = 0 or the robot `is_blocked`).
    Also returns |grad h_i| per robot and the cosine per pair (the shift reuses it; 0 where it was not
    needed). Every pair here is live (plain psi > 0): the others have weight 0 whatever phi is."""
    ri = live.robot
    gnorm = np.hypot(grad[:, 0], grad[:, 1])
    with_phi = gnorm != 0                                                   # phi = 0 when grad h_i = 0
    if is_blocked is not None:
        with_phi &= ~is_blocked
    idx = with_phi[ri].nonzero()[0]
    w = live.plain_weight.copy()                                            # phi = 0: the plain weight
    r = ri[idx]
    g, o = as_complex(grad)[r], live.offset[idx]
    # cos of the angle; a robot exactly on q_k gets cos = 0, phi = 1/2
    cos_needed = (g.real * o.real + g.imag * o.imag) / np.maximum(gnorm[r] * live.dist[idx], 1e-12)
    phi = np.arccos(np.minimum(np.maximum(cos_needed, -1.0), 1.0)) / np.pi
    w[idx] = weight((p.omega_1 * live.density[idx] + p.omega_2 * phi) / p.rho_0, nonnegative=True)  # rho, phi >= 0
    cos = np.zeros(len(ri))
    cos[idx] = cos_needed
    return w, gnorm, cos


def roles_and_weights(P: np.ndarray, heard: NeighbourPairs, h_prev: np.ndarray, h_prev_j: np.ndarray,
                      h_min: np.ndarray, h_common: np.ndarray, live: LivePairs, blocked: np.ndarray | None,
                      has_targets: np.ndarray, n: int, p: MeanShiftParams
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each robot's hop count h_i of this cycle (7) and its weights (9)-(10), (15), which depend on each
    other through the gradient (8). Returns (h_i, weight per live pair, grad h_i, |grad h_i|, cosine per pair).

    blocked_rule "occupied": `blocked` is test (6), so h_i is known first and (8) may use it ("updated").
    "no-weight": blocked iff every psi(rho*/rho_0) is zero; the gradient needs h_i first, so the robot
    evaluates its weights with last cycle's role, then settles its role for this cycle. A robot that
    sees no target keeps its h_i (Algorithm 1, line 2)."""
    if p.blocked_rule == "occupied":
        h_new = np.where(blocked, 0, h_common)
        h_self = h_new if p.gradient_hop == "updated" else h_prev
        grad = hop_gradient(P, heard.i, heard.j, heard.dist, h_prev, h_self.astype(float), h_min, heard.offset,
                            h_prev_j)
        w, gnorm, cos = pair_weights(live, grad, blocked, p)
    else:
        h_self = h_prev if p.gradient_hop == "broadcast" else h_common
        grad = hop_gradient(P, heard.i, heard.j, heard.dist, h_prev, h_self.astype(float), h_min, heard.offset,
                            h_prev_j)
        w, gnorm, cos = pair_weights(live, grad, None, p)
        some_live = np.zeros(n, bool)
        some_live[live.robot] = True
        h_new = np.where(some_live, h_common, 0)                            # no live pair: blocked, every psi is 0
    return np.where(has_targets, h_new, h_prev).astype(np.int64), w, grad, gnorm, cos


def mean_shift_velocity(live: LivePairs, w: np.ndarray, n: int, p: MeanShiftParams
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (14): v^p_i = kappa_rho sum_k w_ik (q_k - p_i) / sum_k w_ik, with the weights w_ik times
    exp(-d^2 / 2 b^2) when distance_bandwidth b > 0 (`w` is scaled in place). Returns (v^p, "some weight
    is positive" per robot, the weights used); v^p = 0 when every weight is 0."""
    if p.distance_bandwidth > 0:                                            # w >= 0, and 0 x a factor in (0, 1] is 0
        d = live.dist
        w *= np.exp((d * d) / (-2.0 * p.distance_bandwidth ** 2))          # = -(d d) / (2 b^2), bit for bit
    ri, ox, oy = live.robot, live.offset.real, live.offset.imag
    wsum = np.bincount(ri, weights=w, minlength=n)
    positive = wsum > 0
    denom = np.where(positive, wsum, 1.0)                                   # 0 when every weight is 0 (num is 0 too)
    mean_shift = columns(p.kappa_rho * np.bincount(ri, weights=w * ox, minlength=n) / denom,
                         p.kappa_rho * np.bincount(ri, weights=w * oy, minlength=n) / denom)
    return mean_shift, positive, w


def guidance_velocity(P: np.ndarray, Q: np.ndarray, outside: np.ndarray, target_tree: Any, p: MeanShiftParams
                      ) -> np.ndarray:
    """Eqs. (12)-(13): a robot that sees no target (`outside`) heads for the nearest one of Q at kappa_a."""
    guidance = np.zeros((len(P), 2))
    if np.count_nonzero(outside):                                           # (count_nonzero: a cheaper any())
        outside = outside.nonzero()[0]
        P_out = P[outside]
        to_target = Q[nearest_in_tree(target_tree, P_out)] - P_out
        rows = p.kappa_a * to_target / np.maximum(np.hypot(to_target[:, 0], to_target[:, 1]), 1e-12)[:, None]
        as_complex(guidance)[outside] = rows.view(complex).ravel()         # (a 1-d write: cheaper)
    return guidance


def nearest_in_tree(tree: Any, X: np.ndarray) -> np.ndarray:
    """tree.query(X)[1], the index of each point's nearest tree point. For a few points, by brute force over
    the tree's points: the tree's answer wherever the nearest is nearer than the second by more than a
    relative 1e-9 of the squared distance (far beyond the rounding of either); the tree is asked only about
    the other points (near-ties, which its own order decides)."""
    data = tree.data
    if len(data) < 2 or len(X) * len(data) > 4096:
        return tree.query(X)[1]
    to = as_complex(data)[None, :] - as_complex(X)[:, None]
    d2 = to.real * to.real + to.imag * to.imag
    nearest = d2.argmin(axis=1)
    near = d2 <= np.minimum.reduce(d2, axis=1)[:, None] * (1.0 + 1e-9)        # nan: no point is near
    tie = (np.add.reduce(near, axis=1) != 1).nonzero()[0]
    if len(tie):
        nearest[tie] = tree.query(X[tie])[1]
    return nearest


def step(sensed: Sensed, state: MeanShiftState, params: MeanShiftParams,
         rng: np.random.Generator) -> tuple[np.ndarray, MeanShiftState]:
    """One control cycle of Algorithm 1 for every robot at once; returns v_i (11)+(18) and the broadcasts."""
    p = params.resolved()
    P = np.asarray(sensed.positions, dtype=float)
    Q = np.asarray(sensed.targets, dtype=float)
    if len(state.target_tree.data) != len(Q):                              # spare_targets: the law's own Q
        Q = state.target_tree.data
    n = len(P)
    active = None if sensed.active is None else np.asarray(sensed.active, bool)   # None: every robot works
    failed = p.capture_past_failed and active is not None and np.count_nonzero(active) < n   # a neighbour may be dead

    nb, ri, tk, td, _ = sense(P, state.target_tree, p)                        # N_i and Q_i
    p_targets = p                                                           # r_s: the range targets are seen in
    if p.hold_radius > 0 and p.capture:                                     # Q_i within r_s - hold_radius (a hold
        ri, tk, td = targets_past_holds(ri, tk, td, p.r_s, p.hold_radius)   # needs capture: not "literal")
        p_targets = hold_target_range(p)
    heard = heard_pairs(nb, sensed.comm_range)
    density, occupied, *holder = local_density(P, ri, tk, td, n, p, with_occupancy=p.blocked_rule == "occupied",
                                               saturate=True, with_holder=p.capture_unique)   # (4)-(6)
    holder = holder[0] if holder else None                                  # is i the nearest robot to q_k?
    sensed_targets = SensedTargets(ri, tk, td, p_targets.r_s, state.target_tree, holder)
    has_targets, blocked = targets_in_q(ri, occupied, n, p)
    h_prev, (h_own, own_report) = state.hop_count, own_reads(state, p)    # the neighbours' h_j; i's own h_i
    h_prev_j, h_min, h_common = hop_inputs(heard, state, sensed, n, p)   # (7)
    live = live_pairs(P, Q, ri, tk, td, density, n, p, holder)
    if failed:                                                              # a failed body's target is taken
        live = drop_covered_targets(live, P, Q, active, p.r_s, 2 * p.r_body + p.body_clearance)
    h_new, w, grad, gnorm, cos = roles_and_weights(P, heard, h_own, h_prev_j, h_min, h_common, live, blocked,
                                             has_targets, n, p)             # (7)-(10), (15)
    sequence = {}
    if p.hop_sequence > 0 and state.source_memory is not None:             # a vanished source is dropped
        h_new, sequence = sequence_update(h_new, has_targets, heard, h_prev_j, h_min, state, float(sensed.t),
                                          float(sensed.dt), n, p.hop_sequence)
    mean_shift, positive, w = mean_shift_velocity(live, w, n, p)           # (14)
    free = (w > 0) & (live.dist > p.delta_1)                                # a free target in view (not one's own)
    gain = capture_gains(nb, n, p, active if failed else None)
    goal = filled(n, -1, np.int64) if p.shift_commit else None
    moves = Moves(n)                                                        # straight onto a target
    movable = (h_own < n) & (gnorm > 0) if p.shift_angle > 0 else None     # a blocked robot within reach
    capturing, shifting = capture_and_shift(live, w, gnorm, cos, moves, h_own, state.spacing, n, p,
                                            P, Q, nb, goal, free, movable)
    if p.shift_follow and p.shift_angle > 0 and p.capture:
        follow_shifts(P, Q, heard, nb, sensed_targets, state.shifting, grad, gnorm, capturing, shifting,
                      moves, h_prev, state.spacing, n, p, goal, h_own, movable)
    if goal is not None and state.shift_goal is not None:
        keep_shifting(live, w, state.shift_goal, goal, capturing, shifting, moves,
                      lambda r, k, d: nearest_holder(nb, P, Q, r, k, d, n))
    if p.hold_radius > 0:
        hold_on_target(moves, capturing, shifting, p.hold_radius)
    moves.apply(mean_shift, gain)                                           # at the capture gain
    outside = ~has_targets                                                  # (12)-(13); None: v^a = 0 for all
    guidance = guidance_velocity(P, Q, outside, state.target_tree, p) if np.count_nonzero(outside) else None
    reports, escape = relay_and_escape(P, Q, live, w, free, state, heard, nb, sensed, has_targets, positive,
                                       own_report, n, p_targets)
    escaping = as_complex(escape) != 0                                      # either component != 0
    if np.count_nonzero(escaping):
        if p.escape_yields:
            escape = yield_to_capturers(escape, escaping, heard, state.capturing, n, p)
        if guidance is not None:
            guidance[escaping] = 0.0                                        # the report replaces (13)

    # collision avoidance (16) over j in N_i with d_ij <= r_avoid (never i itself), then the bound
    avoidance = avoidance_velocity(P, nb.i, nb.j, nb.dist, p.r_avoid, p.kappa_c, avoided_pairs(nb, capturing, active, p, failed),
                                   nb.offset)
    # eq. (11) (v^a = 0 for all: 0 + v^p only turns a -0 into 0, as adding the avoidance, never -0, does)
    v = (mean_shift if guidance is None else guidance + mean_shift) + avoidance + escape
    v = bound_velocity(v, P, nb.i, nb.j, nb.dist, sensed.dt, p.r_body, p.v_max, rule=p.speed_bound,
                       margin=p.bound_margin, clearance=p.body_clearance, offsets=nb.offset,
                       slide_below=p.slide_below)                            # (17)-(18)
    if active is not None:
        v[~active] = 0.0                                                    # failed robots do not move
    return v, MeanShiftState(hop_count=h_new, vacancy_hop=reports.hop, vacancy_at=reports.at,
                             vacancy_stamp=reports.stamp, escaping=escaping, capturing=capturing, shifting=shifting,
                             target_tree=state.target_tree, spacing=state.spacing, **sequence,
                             shift_goal=None if goal is None else np.where(shifting, goal, -1),
                             hop_stamp=np.full(n, float(sensed.t)) if p.hop_age or p.hop_sequence else None,
                             **(own_memory_of(h_new, reports) if p.own_memory else {}))


def relay_and_escape(P: np.ndarray, Q: np.ndarray, live: LivePairs, w: np.ndarray, free: np.ndarray,
                     state: MeanShiftState, heard: NeighbourPairs, nb: NeighbourPairs, sensed: Sensed,
                     has_targets: np.ndarray, positive: np.ndarray, own_report: VacancyReports | None, n: int,
                     p: MeanShiftParams) -> tuple[VacancyReports, np.ndarray]:
    """This cycle's vacancy reports and the escape velocity (meanshift_vacancy; with vacancy_speed 0, the
    reports as broadcast and no escape): a stuck robot (no positive weight, or with vacancy_guidance no
    target in view) heads for the vacancy its report names, and (earshot_speed, a radio shorter than r_s)
    a waiting robot moves toward its nearest target while it cannot hear that target's holder."""
    if p.vacancy_speed <= 0:
        return VacancyReports(state.vacancy_hop, state.vacancy_at, state.vacancy_stamp, None), np.zeros((n, 2))
    reports = vacancy_relay(P, Q, live, w, state, heard, float(sensed.t), n, p, own_report, free)
    # no positive weight, or (vacancy_guidance) no target in view: (T & ~W) | ~T is ~(T & W)
    stuck = ~(has_targets & positive) if p.vacancy_guidance else has_targets & ~positive
    escape = vacancy_escape(P, reports, stuck, n, p)
    if p.earshot_speed > 0 and sensed.comm_range is not None:
        waiting = has_targets & ~positive & ~np.isfinite(reports.at_z.real)
        escape += approach_unheard(P, Q, waiting, nb, sensed.comm_range, state.target_tree, p.earshot_speed)
    return reports, escape


def avoided_pairs(nb: NeighbourPairs, capturing: np.ndarray, active: np.ndarray, p: MeanShiftParams,
                  failed: bool | None = None) -> np.ndarray | None:
    """Which neighbour pairs the avoidance (16) sums over (None: every pair within r_avoid):
    `capture_past_failed` leaves out a capturing robot's failed neighbours (`failed`: whether that applies,
    if already known)."""
    if (p.capture_past_failed and not active.all()) if failed is None else failed:
        return ~(capturing[nb.i] & ~active[nb.j])
    return None


def own_memory_of(h_new: np.ndarray, reports: VacancyReports) -> dict:
    """The private copies `own_memory` keeps of this cycle's h_i and vacancy report. They are the broadcast
    arrays themselves: nothing writes into a state's arrays (each cycle and the fault layer build new ones),
    so what the fault layer delays, keeps or silences stays apart from them."""
    return {"own_hop": h_new, "own_vacancy_hop": reports.hop, "own_vacancy_at": reports.at,
            "own_vacancy_stamp": reports.stamp}


#: prototypes of the improved variant that lost their ablations (docs/controller.md) and were removed, with the
#: last commit that has them: an old scenario that sets one is refused with that commit
REMOVED_PARAMS = tuple((name, "5b656a4") for name in (
    "target_margin", "vacancy_queue", "vacancy_drop_in_range", "capture_priority", "vacancy_claims",
    "escape_waits_closing", "explore_memory", "vacancy_poison", "explore_unheard", "unheard_sources",
    "unheard_cut_hops", "unheard_cut_paths"))

make_params = make_params_for("meanshift", MeanShiftParams, PRESETS, REMOVED_PARAMS)

SPEC = ControllerSpec(
    name="meanshift", params_type=MeanShiftParams, presets=PRESETS, init=init, step=step, make_params=make_params,
    # every per-robot field of MeanShiftState is what the robot broadcast (message loss acts on them)
    broadcast_fields=("hop_count", "hop_stamp", "vacancy_hop", "vacancy_at", "vacancy_stamp", "escaping", "capturing", "shifting",
                      "source_stamp", "source_id"),
    removed_params=REMOVED_PARAMS,
)
