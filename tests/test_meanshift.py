"""Pins the mean-shift law (paper eqs. (4)-(18), Algorithm 1) and the improved variant's guarantees.

Small swarms only (n <= 30); the whole file runs in a few seconds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from swarm_bullet.controllers import meanshift as ms
from swarm_bullet.controllers import meanshift_density as dens
from swarm_bullet.controllers import meanshift_tables as tables
from swarm_bullet.controllers import meanshift_vacancy as vac
from swarm_bullet.controllers.base import Sensed
from swarm_bullet.controllers.safety import bound_velocity
from swarm_bullet.errors import InputError
from swarm_bullet.metrics import all_on_targets, min_pair_distance
from swarm_bullet.placement import start_positions
from swarm_bullet.worlds.kinematic import KinematicWorld


def _pairs(P, Q, r_s):
    rt = cKDTree(P).sparse_distance_matrix(cKDTree(Q), r_s, output_type="ndarray")
    return rt["i"].astype(np.int64), rt["j"].astype(np.int64), rt["v"]


def _lookup(ri, tk, values, i, k):
    hit = np.flatnonzero((ri == i) & (tk == k))
    assert len(hit) == 1
    return values[hit[0]]


# ---------------------------------------------------------------- eqs. (4)-(5)

def test_density_eq4_eq5_by_hand():
    # robots 0 at (0,0), 1 at (0.3,0), 2 at (1,0), 3 at (3,0) (out of range of 0); target q0 at (0,0)
    P = np.array([[0.0, 0.0], [0.3, 0.0], [1.0, 0.0], [3.0, 0.0]])
    Q = np.array([[0.0, 0.0]])
    ri, tk, td = _pairs(P, Q, 1.7)
    p = ms.MeanShiftParams(variant="literal").resolved()       # N_i holds i, every j counts
    rho, occ = dens.local_density(P, ri, tk, td, len(P), p)
    # by hand: 2 sigma^2 = 0.2048; g(0) = 1, g(0.3) = exp(-0.09/0.2048) = 0.644389, g(1) = exp(-1/0.2048) = 0.007577
    g0, g03, g1 = 1.0, 0.644389, 0.007577
    assert _lookup(ri, tk, rho, 0, 0) == pytest.approx(1.25 * (g0 + g03 + g1), abs=1e-5)   # 2.065
    assert _lookup(ri, tk, occ, 0, 0)                                                        # robot 0 within delta_1
    # robot 2 (1 m from q0) sees robots 0, 1 (and itself): 1.25 (1 + 0.644389 + 0.007577)
    assert _lookup(ri, tk, rho, 2, 0) == pytest.approx(1.25 * (g0 + g03 + g1), abs=1e-5)
    # improved reading, self excluded, "all" rule: robot 0 counts only 1 and 2
    p_all = ms.MeanShiftParams(density_rule="all")
    rho_all, _ = dens.local_density(P, ri, tk, td, len(P), p_all)
    assert _lookup(ri, tk, rho_all, 0, 0) == pytest.approx(1.25 * (g03 + g1), abs=1e-5)      # 0.814958
    # "closer" rule: robot 1 (0.3 m) counts only robot 0, which is nearer q0 than it is
    rho_c, occ_c = dens.local_density(P, ri, tk, td, len(P), ms.MeanShiftParams(density_rule="closer"))
    assert _lookup(ri, tk, rho_c, 1, 0) == pytest.approx(1.25 * g0, abs=1e-9)
    assert _lookup(ri, tk, rho_c, 0, 0) == 0.0 and not _lookup(ri, tk, occ_c, 0, 0)
    # robot 3 is 3 m away: not in the pair list at all (q0 not in Q_3)
    assert not np.any(ri == 3)


def _density_by_definition(P, Q, p):
    """Eq. (4) written out robot by robot, target by target (the vectorised _density must agree)."""
    rho, occupied = {}, {}
    for i in range(len(P)):
        for k in range(len(Q)):
            d_ik = np.linalg.norm(P[i] - Q[k])
            if d_ik > p.r_s:
                continue                                              # q_k not in Q_i
            total, occ = 0.0, False
            for j in range(len(P)):
                if j == i and not p.self_in_neighbourhood:
                    continue
                if np.linalg.norm(P[i] - P[j]) > p.r_s:
                    continue                                          # j not in N_i
                d_jk = np.linalg.norm(P[j] - Q[k])
                if p.density_rule == "closer" and j != i and not d_jk < d_ik:
                    continue
                if d_jk <= p.r_s:
                    total += p.kappa_1 * math.exp(-d_jk ** 2 / (2 * p.sigma ** 2))
                occ |= d_jk <= p.delta_1
            rho[i, k], occupied[i, k] = total, occ
    return rho, occupied


@pytest.mark.parametrize("rule", ["all", "closer"])
@pytest.mark.parametrize("self_in", [False, True])
def test_density_matches_its_definition_with_ties(rule, self_in):
    rng = np.random.default_rng(3)
    p = ms.MeanShiftParams(density_rule=rule, self_in_neighbourhood=self_in)
    for _ in range(15):
        Q = rng.uniform(0, 4, (int(rng.integers(1, 12)), 2))
        P = rng.uniform(0, 4, (int(rng.integers(2, 14)), 2))
        P[: len(Q) // 2] = Q[: min(len(Q) // 2, len(P))]                  # some robots exactly on targets
        P[-1] = Q[0] + [0.5, 0.0]               # two robots tied for q_0
        P[-2] = Q[0] - [0.5, 0.0]
        ri, tk, td = _pairs(P, Q, p.r_s)
        rho, occ = dens.local_density(P, ri, tk, td, len(P), p)
        want_rho, want_occ = _density_by_definition(P, Q, p)
        assert len(ri) == len(want_rho)
        for e in range(len(ri)):
            assert rho[e] == pytest.approx(want_rho[ri[e], tk[e]], abs=1e-12)
            assert occ[e] == want_occ[ri[e], tk[e]]


def test_saturated_density_is_exact_wherever_the_weight_can_be_positive():
    # `saturate` skips the sum for pairs whose nearest robot alone makes psi(omega_1 rho / rho_0) zero:
    # those come back as inf, every other density is the full sum, and psi agrees everywhere
    rng = np.random.default_rng(5)
    p = ms.MeanShiftParams()
    skipped = 0
    for _ in range(20):
        Q = rng.uniform(0, 5, (int(rng.integers(3, 20)), 2))
        P = np.concatenate((Q[: len(Q) // 2] + rng.normal(0, 0.05, (len(Q) // 2, 2)), rng.uniform(0, 5, (8, 2))))
        ri, tk, td = _pairs(P, Q, p.r_s)
        exact, _ = dens.local_density(P, ri, tk, td, len(P), p, with_occupancy=False)
        fast, _ = dens.local_density(P, ri, tk, td, len(P), p, with_occupancy=False, saturate=True)
        cut = np.isinf(fast)
        skipped += cut.sum()
        assert np.array_equal(fast[~cut], exact[~cut])                     # bit for bit
        assert np.all(dens.weight(p.omega_1 * exact[cut] / p.rho_0) == 0.0)
        assert np.array_equal(dens.weight(p.omega_1 * fast / p.rho_0), dens.weight(p.omega_1 * exact / p.rho_0))
    assert skipped > 20                                                     # the shortcut was taken

def test_influence_is_zero_beyond_r_s():
    assert dens.influence(np.array([1.71]), 0.32, 1.7)[0] == 0.0
    assert dens.influence(np.array([0.32]), 0.32, 1.7)[0] == pytest.approx(math.exp(-0.5))


# ---------------------------------------------------------------- eq. (15)

@pytest.mark.parametrize("z, expected", [(-1.0, 1.0), (0.0, 1.0), (0.25, 0.5 * (1 + math.cos(math.pi / 4))),
                                         (0.5, 0.5), (0.75, 0.5 * (1 + math.cos(3 * math.pi / 4))),
                                         (1.0, 0.0), (2.0, 0.0)])
def test_weight_eq15(z, expected):
    assert dens.weight(np.array([z]))[0] == pytest.approx(expected, abs=1e-12)


# ---------------------------------------------------------------- eq. (7): one hop per cycle

def test_hop_counts_spread_one_hop_per_cycle():
    # chain of 6 robots 1.5 m apart (only consecutive robots are neighbours, r_s = 1.7)
    k = np.arange(6)
    P = np.c_[1.5 * k, np.zeros(6)]
    # a target under every robot, plus a free target 1 m above every robot but the first:
    # robot 0 sees only occupied targets (blocked, test (6)), every other robot sees a free one
    Q = np.vstack([P, np.c_[1.5 * k[1:], np.ones(5)]])
    params = ms.MeanShiftParams(variant="literal")
    n = len(P)
    state = ms.init(n, Q, params, np.random.default_rng(0))
    assert np.all(state.hop_count == n)
    for cycle in range(1, 8):
        _, state = ms.step(Sensed(P, Q, 0.1, 0.1 * cycle), state, params, np.random.default_rng(0))
        expected = np.where(k <= cycle - 1, k, n)
        np.testing.assert_array_equal(state.hop_count, expected, err_msg=f"cycle {cycle}")


# ---------------------------------------------------------------- eq. (8)

def test_hop_gradient_points_away_from_min_hop_neighbours():
    # robot 0 at origin (h = 3); robot 1 at +x with h = 2 (the minimum); robot 2 at -y with h = 5
    P = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, -1.0]])
    ni, nj = np.array([0, 0, 1, 2]), np.array([1, 2, 0, 0])
    nd = np.linalg.norm(P[ni] - P[nj], axis=1)
    h_prev = np.array([3, 2, 5])
    grad = ms.hop_gradient(P, ni, nj, nd, h_prev, h_prev.astype(float))
    np.testing.assert_allclose(grad[0], [-1.0, 0.0])          # (3 - 2) * unit(p_0 - p_1)
    # with h_i equal to the minimum the gradient vanishes
    grad = ms.hop_gradient(P, ni, nj, nd, h_prev, np.array([2.0, 2.0, 5.0]))
    np.testing.assert_allclose(grad[0], [0.0, 0.0])
    # magnitude scales with h_i - h_min
    grad = ms.hop_gradient(P, ni, nj, nd, h_prev, np.array([6.0, 2.0, 5.0]))
    np.testing.assert_allclose(grad[0], [-4.0, 0.0])


# ---------------------------------------------------------------- eqs. (17)-(18)

def _bound_for(v, P, params, dt=0.1):
    tree = cKDTree(P)
    pairs = tree.query_pairs(params.r_s, output_type="ndarray")
    ni = np.r_[pairs[:, 0], pairs[:, 1]]
    nj = np.r_[pairs[:, 1], pairs[:, 0]]
    nd = np.linalg.norm(P[ni] - P[nj], axis=1)
    p = params.resolved()
    return bound_velocity(np.array(v, float), P, ni, nj, nd, dt, p.r_body, p.v_max, rule=p.speed_bound,
                          margin=p.bound_margin)


def test_paper_bound_caps_speed():
    lit = ms.MeanShiftParams(variant="literal")
    # alone: capped at v_max
    out = _bound_for([[10.0, 0.0], [0.0, 0.0]], np.array([[0.0, 0.0], [5.0, 0.0]]), lit)
    assert np.linalg.norm(out[0]) == pytest.approx(2.0)
    # neighbour at 0.4 m: |v| <= (0.4 - 0.3) / 0.1 = 1.0 m/s in every direction (eq. 17)
    out = _bound_for([[0.0, 10.0], [0.0, 0.0]], np.array([[0.0, 0.0], [0.4, 0.0]]), lit)
    assert np.linalg.norm(out[0]) == pytest.approx(1.0)
    np.testing.assert_allclose(out[0] / np.linalg.norm(out[0]), [0.0, 1.0])   # direction kept
    # slow commands untouched
    out = _bound_for([[0.5, 0.0], [0.0, 0.0]], np.array([[0.0, 0.0], [0.4, 0.0]]), lit)
    np.testing.assert_allclose(out[0], [0.5, 0.0])


def test_pairwise_bound_limits_closing_only():
    imp = ms.MeanShiftParams()
    P = np.array([[0.0, 0.0], [0.4, 0.0]])
    out = _bound_for([[10.0, 0.0], [-10.0, 0.0]], P, imp)
    allowed = 0.95 * (0.4 - 0.3) / 2 / 0.1
    assert out[0, 0] == pytest.approx(allowed) and out[1, 0] == pytest.approx(-allowed)
    assert (out[1, 0] - out[0, 0]) * 0.1 + 0.4 > 0.3                          # no overlap next step
    out = _bound_for([[-10.0, 0.0], [0.0, 0.0]], P, imp)                      # moving away: only v_max
    assert np.linalg.norm(out[0]) == pytest.approx(2.0)


def test_slide_bound_keeps_the_sideways_part_at_the_bound_and_never_closes_faster():
    slide, pairwise = ms.MeanShiftParams(speed_bound="slide"), ms.MeanShiftParams()
    P = np.array([[0.0, 0.0], [0.3, 0.0], [5.0, 5.0]])                       # robot 0 at the bound of 1
    v = [[1.0, 1.0], [0.0, 0.0], [0.0, 0.0]]                                 # half toward 1, half sideways
    assert np.linalg.norm(_bound_for(v, P, pairwise)[0]) == pytest.approx(0.0)   # pairwise: stopped dead
    np.testing.assert_allclose(_bound_for(v, P, slide)[0], [0.0, 1.0], atol=1e-12)  # slide: along it
    rng = np.random.default_rng(3)
    for _ in range(50):                                                      # the pairwise guarantee holds
        P = rng.uniform(0, 1.5, (12, 2))
        P = P[[i for i in range(12) if all(np.linalg.norm(P[i] - P[j]) > 0.31 for j in range(i))]]
        v = rng.normal(0, 3, (len(P), 2))
        out = _bound_for(v, P, slide)
        for i in range(len(P)):
            for j in range(len(P)):
                if i != j:
                    d = np.linalg.norm(P[j] - P[i])
                    closing = out[i] @ (P[j] - P[i]) / d
                    assert closing <= 0.95 * (d - 0.3) / 2 / 0.1 + 1e-9
        assert (np.linalg.norm(out, axis=1) <= 2.0 + 1e-9).all()


# ---------------------------------------------------------------- the sorting and selection helpers

def test_group_order_sorts_by_group_then_distance_and_marks_ties():
    rng = np.random.default_rng(7)
    for size in (1, 5, 300, 4000):
        group = rng.integers(0, 40, size)
        dist = rng.uniform(0, 1.7, size)
        dist[: size // 4] = np.round(dist[: size // 4], 1)                  # many exact ties
        order, key = tables.group_order(group, dist, 1.7, 40)
        want = np.lexsort((np.arange(size), dist, group))                  # ties: input order
        assert np.array_equal(order, want)
        same = (group[order][1:] == group[order][:-1]) & (dist[order][1:] == dist[order][:-1])
        assert np.array_equal(key[1:] == key[:-1], same)
    # keys too large for the packed sort fall back to a stable argsort: same answer
    group, dist = rng.integers(0, 10**7, 50), rng.uniform(0, 1.7, 50)
    order, _ = tables.group_order(group, dist, 1.7, 10**7)
    assert np.array_equal(order, np.lexsort((dist, group)))


def test_run_starts_and_first_where():
    values = np.array([0, 0, 1, 3, 3, 3, 7])
    assert tables.run_starts(values).tolist() == [0, 0, 2, 3, 3, 3, 6]
    robot = np.array([0, 0, 0, 2, 2, 5])
    mask = np.array([False, True, True, False, False, True])
    assert tables.first_where(robot, mask).tolist() == [1, 5]                  # robot 2 has no masked entry


def _relay_rank(j: int, n: int, hop: np.ndarray, stamp: np.ndarray, with_stamp: bool) -> tuple:
    """How freshest_relay orders candidate j: freshest stamp, fewest hops, lowest index (the own report
    n + i ranks as i)."""
    index = j - n if j >= n else j
    return (-stamp[j], hop[j], index) if with_stamp else (hop[j], index)


def test_freshest_relay_matches_brute_force():
    rng = np.random.default_rng(11)
    for _ in range(30):
        n = int(rng.integers(2, 25))
        pairs = {(int(i), int(j)) for i, j in rng.integers(0, n, (3 * n, 2)) if i != j}
        ci, cj = (np.array(x, dtype=np.int64) for x in zip(*sorted(pairs)))
        hop = rng.integers(0, n + 1, 2 * n)                                 # broadcasts, then the robots' own
        stamp = np.where(rng.random(2 * n) < 0.2, -np.inf, rng.integers(0, 4, 2 * n) * 0.1)
        own_seen = rng.random(n) < 0.3                                      # own report inside one's range
        for with_stamp, memory in ((False, False), (True, False), (False, True), (True, True)):
            own = (hop[n:], stamp[n:]) if memory else None
            got = vac.freshest_relay(ci, cj, n, hop[:n], stamp[:n] if with_stamp else None, own,
                                     own_seen=own_seen if memory else None)
            for i in range(n):
                cands = [j for a, j in zip(ci, cj) if a == i] + ([n + i] if memory and not own_seen[i] else [])
                if not cands:
                    assert got[i] == -1
                    continue
                assert got[i] == min(cands, key=lambda j, n=n, h=hop, s=stamp, t=with_stamp: _relay_rank(j, n, h, s, t))


# ---------------------------------------------------------------- variants, params

def test_literal_overrides_every_open_choice():
    tweaked = ms.MeanShiftParams(variant="literal", self_in_neighbourhood=False, blocked_rule="no-weight",
                                 density_rule="closer", gradient_hop="broadcast", speed_bound="pairwise",
                                 distance_bandwidth=0.7, capture=True, vacancy_speed=1.0, vacancy_guidance=True,
                                 vacancy_memory=True)
    r = tweaked.resolved()
    assert (r.self_in_neighbourhood, r.blocked_rule, r.density_rule, r.gradient_hop, r.speed_bound) == \
        (True, "occupied", "all", "updated", "paper")
    assert (r.distance_bandwidth, r.capture, r.vacancy_speed) == (0.0, False, 0.0)
    assert not (r.vacancy_guidance or r.vacancy_memory)
    # and the two readings really differ in behaviour on the same input
    P = np.array([[0.0, 0.0], [0.6, 0.0]])
    Q = np.array([[0.0, 0.0], [1.0, 0.0]])
    rng = np.random.default_rng(0)
    v_lit, _ = ms.step(Sensed(P, Q, 0.1), ms.init(2, Q, tweaked, rng), tweaked, rng)
    imp = ms.MeanShiftParams()
    v_imp, _ = ms.step(Sensed(P, Q, 0.1), ms.init(2, Q, imp, rng), imp, rng)
    assert not np.allclose(v_lit, v_imp)


@pytest.mark.parametrize("overrides", [{"sigma": -1.0}, {"rho_0": 0.0}, {"variant": "wrong"},
                                       {"vacancy_relay": "x"}, {"bound_margin": 1.5}, {"r_s": 0.2},
                                       {"no_such_param": 1}, {"kappa_c": float("nan")}])
def test_bad_params_raise_input_error(overrides):
    with pytest.raises(InputError):
        ms.make_params("paper-sim", overrides)


def test_unknown_preset_raises():
    with pytest.raises(InputError):
        ms.make_params("nope")


# ---------------------------------------------------------------- closed loop

def _lattice(rows, cols):
    y, x = np.mgrid[0:rows, 0:cols]
    return np.c_[x.ravel(), y.ravel()].astype(float)


def _run(Q, seed, params, t_max, start="around"):
    n = len(Q)
    P0, H0 = start_positions(Q, n, seed, start)
    world = KinematicWorld(0.1)
    world.reset(P0, H0)
    rng = np.random.default_rng(seed)
    state = ms.init(n, Q, params, rng)
    traj, closest = [world.positions], min_pair_distance(world.positions)
    while world.time < t_max - 1e-9 and not all_on_targets(world.positions, Q, 0.05):
        v, state = ms.step(Sensed(world.positions, Q, world.dt, world.time), state, params, rng)
        world.step(v)
        traj.append(world.positions)
        closest = min(closest, min_pair_distance(world.positions))
    return np.array(traj), all_on_targets(world.positions, Q, 0.05), world.time, closest


@pytest.mark.parametrize("rows, cols, seed", [(4, 4, 0), (4, 5, 1), (3, 6, 2)])
def test_small_lattice_converges_without_contact(rows, cols, seed):
    Q = _lattice(rows, cols)
    _, converged, t, closest = _run(Q, seed, ms.MeanShiftParams(), t_max=60.0)
    assert converged, f"not converged in {t:.1f} s"
    assert closest > 0.3                                    # 2 r_body, every step


def test_same_seed_same_trajectory():
    Q = _lattice(4, 4)
    a = _run(Q, 3, ms.MeanShiftParams(), t_max=8.0)[0]
    b = _run(Q, 3, ms.MeanShiftParams(), t_max=8.0)[0]
    assert a.shape == b.shape and np.array_equal(a, b)


def test_inactive_robots_do_not_move():
    Q = _lattice(3, 3)
    P = Q + np.array([5.0, 0.0])
    params = ms.MeanShiftParams()
    rng = np.random.default_rng(0)
    active = np.ones(9, bool)
    active[4] = False
    v, _ = ms.step(Sensed(P, Q, 0.1, 0.0, active), ms.init(9, Q, params, rng), params, rng)
    assert np.all(v[4] == 0) and np.any(v[active] != 0)


@pytest.mark.parametrize("memory", [True, False])
def test_robots_with_no_neighbour_still_head_for_the_shape(memory):
    # every robot alone (no relay candidate at all without vacancy_memory): no crash, guidance (13)
    Q = _lattice(2, 2)
    P = np.array([[-20.0, 0.0], [20.0, 0.0], [0.0, 30.0]])
    params = ms.MeanShiftParams(vacancy_memory=memory)
    rng = np.random.default_rng(0)
    v, state = ms.step(Sensed(P, Q, 0.1, 0.0), ms.init(3, Q, params, rng), params, rng)
    toward = np.einsum("ij,ij->i", v, Q.mean(axis=0) - P)
    assert np.all(toward > 0)                                               # each moves toward the targets
    assert np.all(state.vacancy_hop == 3) and np.isnan(state.vacancy_at).all()
