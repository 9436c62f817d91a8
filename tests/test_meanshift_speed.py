"""The shortcuts that keep the mean-shift step cheap give the same answers as the plain computations
they stand for: the table helpers against numpy / cKDTree, nearest_holder against the "beyond doubt (not)
the nearest robot" marks, and whole runs with those marks turned off."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from swarm_bullet.controllers import meanshift as ms
from swarm_bullet.controllers import meanshift_density as dens
from swarm_bullet.controllers import meanshift_tables as tables
from swarm_bullet.controllers import meanshift_vacancy as vac
from swarm_bullet.controllers.base import Sensed
from swarm_bullet.placement import start_positions
from swarm_bullet.shapes import make_shape


def _scene(seed: int, n: int = 60, m: int = 70, ties: bool = False):
    """Robots and targets on a 6 m square; `ties`: some robots placed exactly equally far from a target."""
    rng = np.random.default_rng(seed)
    Q = rng.uniform(0, 6, (m, 2))
    P = rng.uniform(-0.5, 6.5, (n, 2))
    if ties:
        for a in range(0, 10, 2):                                           # pairs mirrored about a target
            P[a], P[a + 1] = Q[a] + [0.25, 0.1], Q[a] - [0.25, 0.1]
    return P, Q


@pytest.mark.parametrize("within", [0.6, 1.7, 2.5])
def test_nearest_target_matches_the_tree_query(within):
    p = ms.MeanShiftParams()
    for seed in range(5):
        P, Q = _scene(seed)
        tree = cKDTree(Q)
        _, ri, tk, td, _ = ms.sense(P, tree, p)
        sensed = tables.SensedTargets(ri, tk, td, p.r_s, tree)
        robots = np.arange(0, len(P), 3)
        dist, target, pair = tables.nearest_target(sensed, P, robots, len(P), within)
        others = np.setdiff1d(np.arange(len(P)), robots)                   # not asked about: none
        assert np.all(np.isinf(dist[others])) and np.all(target[others] == -1) and np.all(pair[others] == -1)
        dist, target, pair = dist[robots], target[robots], pair[robots]
        ref_d, ref_k = tree.query(P[robots])
        near = ref_d <= within
        assert np.array_equal(dist[near], ref_d[near]) and np.array_equal(target[near], ref_k[near])
        assert np.all(np.isinf(dist[~near])) and np.all(target[~near] == -1)
        found = pair >= 0
        assert np.array_equal(tk[pair[found]], target[found]) and np.array_equal(ri[pair[found]], robots[found])


@pytest.mark.parametrize("ties", [False, True])
def test_holder_marks_agree_with_nearest_holder(ties):
    p = ms.MeanShiftParams()
    for seed in range(6):
        P, Q = _scene(seed, ties=ties)
        n = len(P)
        nb, ri, tk, td, _ = ms.sense(P, cKDTree(Q), p)
        _, _, marks = dens.local_density(P, ri, tk, td, n, p, with_occupancy=False, saturate=True, with_holder=True)
        every = np.arange(len(ri))
        holder = np.array([ms.nearest_holder(nb, P, Q, ri[e:e + 1], tk[e:e + 1], td[e:e + 1], n)[0] for e in every])
        assert np.all(holder[marks == 1]) and not np.any(holder[marks == -1])   # a mark is never wrong ...
        assert (marks == 1).sum() > 0.5 * holder.sum()                      # ... and they spare most checks
        assert (marks == -1).sum() > 0.5 * (~holder).sum()
    if ties:                                                                # mirrored robots: neither is marked
        tie = (tk == 0) & np.isin(ri, [0, 1])
        assert not marks[tie].any()


def _run(shape: str, n: int, steps: int, overrides: dict) -> list[np.ndarray]:
    params = ms.make_params("paper-sim", overrides)
    targets = make_shape(shape, n, 1.0).targets
    P, _ = start_positions(targets, n, 0, "around")
    state = ms.init(n, targets, params, np.random.default_rng(0))
    out = []
    for k in range(steps):
        v, state = ms.step(Sensed(P, targets, 0.1, 0.1 * k), state, params, np.random.default_rng(0))
        out += [v, state.hop_count, state.vacancy_at, state.capturing, state.shifting]
        P = P + 0.1 * v
    return out


def test_runs_are_the_same_without_the_holder_marks(monkeypatch):
    with_marks = _run("dna", 60, 120, {})
    monkeypatch.setattr(dens, "holder_marks", lambda order, *_: np.zeros(len(order), np.int8))
    without = _run("dna", 60, 120, {})
    assert all(np.array_equal(a, b, equal_nan=a.dtype.kind == "f") for a, b in zip(with_marks, without))


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a).view(np.uint8)


def test_psi_without_its_zero_case_is_the_same_where_z_is_not_negative():
    rng = np.random.default_rng(4)
    z = np.concatenate(([0.0, 1.0, 1.0 - 2.0 ** -53, 5e-324], rng.random(2000), 3.0 * rng.random(2000)))
    assert np.array_equal(_bits(dens.weight(z)), _bits(dens.weight(z, nonnegative=True)))
    below = z[z < 1.0]
    assert np.array_equal(_bits(dens.weight(below)), _bits(dens.weight(below, below_one=True, nonnegative=True)))


def _bound_over_every_pair(v, ni, nd, offsets, dt, r_body, v_max, margin, clearance):
    """The "pairwise" bound and (18) evaluated over every neighbour pair, with no reach filter."""
    vz = v.view(complex).ravel()[ni]
    closing = (vz.real * offsets.real + vz.imag * offsets.imag) * (-1.0 / np.maximum(nd, 1e-12))
    allowed = margin * np.maximum(nd - 2.0 * r_body - clearance, 0.0) / (2.0 * dt)
    bind = (closing > allowed).nonzero()[0]
    scale = np.ones(len(v))
    np.minimum.at(scale, ni[bind], allowed[bind] / np.maximum(closing[bind], 1e-12))
    v = v * np.minimum(scale, 1.0)[:, None]
    speed = np.hypot(v[:, 0], v[:, 1])
    return v * np.where(speed > v_max, v_max / np.maximum(speed, 1e-12), 1.0)[:, None]


def test_the_bound_reach_of_each_robot_leaves_out_no_binding_pair():
    """bound_velocity only evaluates a robot's pairs within the reach of its own speed: with slow, ordinary
    and very fast robots mixed (one fast robot used to make every pair near), the result is the same as
    evaluating every pair, bit for bit."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        P = rng.uniform(0, 4, (80, 2))
        v = rng.normal(0, 1, (80, 2)) * rng.choice([0.0, 0.01, 1.0, 30.0], (80, 1))
        ni, nj, nd, offsets = ms.neighbour_pairs(P, 1.7, offsets=True)
        got = ms.bound_velocity(v, P, ni, nj, nd, 0.1, 0.15, 2.0, rule="pairwise", margin=0.95, clearance=0.02,
                                offsets=offsets)
        want = _bound_over_every_pair(v, ni, nd, offsets, 0.1, 0.15, 2.0, 0.95, 0.02)
        assert np.array_equal(_bits(got), _bits(want))


def test_yield_to_capturers_changes_only_the_escaping_rows_as_over_every_robot():
    rng = np.random.default_rng(8)
    p = ms.MeanShiftParams()
    for _ in range(20):
        P = rng.uniform(0, 4, (60, 2))
        nb = tables.NeighbourPairs(*ms.neighbour_pairs(P, 1.7, offsets=True))
        escaping = rng.random(60) < 0.3
        escape = np.where(escaping[:, None], rng.normal(0, 2, (60, 2)), 0.0)
        capturing = rng.random(60) < 0.5
        got = vac.yield_to_capturers(escape, escaping, nb, capturing, 60, p)
        press = (escaping[nb.i] & capturing[nb.j] & (nb.dist < p.r_avoid)).nonzero()[0]   # the plain form
        i, o, d = nb.i[press], nb.offset[press], -np.maximum(nb.dist[press], 1e-12)
        ux, uy = o.real / d, o.imag / d
        into = np.maximum(escape[i, 0] * ux + escape[i, 1] * uy, 0.0)
        speed = np.hypot(escape[:, 0], escape[:, 1])
        out = escape - np.stack((np.bincount(i, into * ux, 60), np.bincount(i, into * uy, 60)), axis=1)
        new_speed = np.hypot(out[:, 0], out[:, 1])
        want = out * np.where(new_speed > speed, speed / np.maximum(new_speed, 1e-12), 1.0)[:, None]
        assert np.array_equal(_bits(got), _bits(want))


def test_nearest_in_tree_answers_as_the_tree_query_ties_included():
    """The guidance (13) query by brute force for a few points: the same index as cKDTree.query, also for
    points exactly between lattice targets (there the tree is asked)."""
    rng = np.random.default_rng(9)
    for k in range(200):
        Q = np.unique(np.round(rng.uniform(0, 12, (80, 2))), axis=0) if k % 2 else rng.uniform(0, 12, (80, 2))
        tree = cKDTree(Q)
        X = rng.uniform(-4, 16, (int(rng.integers(1, 8)), 2))
        if k % 2:
            X = np.round(X * 2) / 2                                         # on half-lattice points: many ties
        assert np.array_equal(ms.nearest_in_tree(tree, X), tree.query(X)[1])
