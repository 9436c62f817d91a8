"""The target-flow prototypes of target_flow.py (vacancy_claims, vacancy_poison, escape_waits_closing,
explore_memory): each
stage on a hand-built case, and each field in a closed loop on the dna (the runner, kinematic world)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from swarm_bullet.controllers import meanshift as ms
from swarm_bullet.controllers import meanshift_density as dens
from swarm_bullet.controllers import target_flow as tf
from swarm_bullet.controllers.meanshift_vacancy import VacancyReports
from swarm_bullet.runner import run_scenario
from swarm_bullet.scenario import load_scenario


def _reports(hop, at, stamp):
    at = np.asarray(at, float)
    return VacancyReports(np.asarray(hop), at, np.asarray(stamp, float), at[:, 0] + 1j * at[:, 1])


def _claims_case(escaping_1: bool, report_2):
    """Robot 0 holds a report of vacancy A = (5, 0); robot 1, nearer A, broadcast last cycle that it escapes
    toward A (or not); robot 2 broadcast `report_2` (a vacancy location, or nan)."""
    p = ms.MeanShiftParams()
    P = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    Q = np.array([[5.0, 0.0], [-5.0, 0.0], [0.0, 8.0]])
    nb, *_ = ms.sense(P, cKDTree(Q), p)
    state = ms.init(3, Q, p, np.random.default_rng(0))
    at_before = np.array([[5.0, 0.0], [5.0, 0.0], report_2])
    state = ms.MeanShiftState(**{**state.__dict__, "vacancy_at": at_before, "vacancy_hop": np.array([2, 1, 1]),
                                 "vacancy_stamp": np.array([0.8, 0.9, 0.9]),
                                 "escaping": np.array([False, escaping_1, False])})
    reports = _reports([2, 1, 2], [[5.0, 0.0], [5.0, 0.0], [5.0, 0.0]], [0.9, 0.9, 0.9])
    return tf.spread_claims(reports, P, nb, state, 1.0, 3, p.vacancy_ttl, p.r_s), reports


def test_spread_claims_sends_a_robot_behind_a_claimer_to_another_reported_vacancy():
    out, _ = _claims_case(True, [-5.0, 0.0])
    assert out.at[0].tolist() == [-5.0, 0.0] and out.hop[0] == 2 and out.stamp[0] == 0.9   # robot 2's, one hop on
    assert out.at[1].tolist() == [5.0, 0.0]                                 # the claimer itself keeps A
    assert out.at[2].tolist() == [5.0, 0.0]                                 # 1 is ahead of 2 too, but 2 hears no other


def test_spread_claims_keeps_the_report_without_a_claim_or_without_an_alternative():
    for escaping_1, report_2 in ((False, [-5.0, 0.0]), (True, [np.nan, np.nan]), (True, [5.0, 0.0])):
        out, before = _claims_case(escaping_1, report_2)
        assert out.at[0].tolist() == before.at[0].tolist() and out.hop[0] == before.hop[0]


def test_wait_while_closing_holds_only_blocked_robots_whose_report_comes_nearer():
    escape = np.ones((4, 2))
    blocked = np.array([True, True, True, False])
    out = tf.wait_while_closing(escape, blocked, np.array([5, 5, 6, 4]), np.array([6, 5, 5, 6]))
    assert out[:, 0].tolist() == [0.0, 1.0, 1.0, 1.0]                      # falling: waits; flat, rising, not blocked: fly
    assert escape[0, 0] == 1.0                                              # the input is not changed


def test_remember_taken_stamps_targets_in_view_and_clears_free_ones():
    p = ms.MeanShiftParams()
    P = np.array([[0.0, 0.0], [0.0, 0.05]])                                # robot 1 sits on target 1
    Q = np.array([[1.0, 0.0], [0.0, 0.0], [9.0, 0.0]])
    _, ri, tk, td, _ = ms.sense(P, cKDTree(Q), p)
    density, _ = dens.local_density(P, ri, tk, td, 2, p, with_occupancy=False)
    live = dens.live_pairs(P, Q, ri, tk, td, density, 2, p)
    free = live.dist > p.delta_1
    mem = tf.remember_taken(np.full((2, 3), -np.inf), ri, tk, live, free, 4.0)
    assert mem[0].tolist() == [-np.inf, 4.0, -np.inf]                      # 0 sees target 1 taken, target 0 free
    assert mem[1, 1] == 4.0 and mem[1, 2] == -np.inf                       # its own target; target 2 out of view


def test_explore_unseen_heads_for_the_nearest_target_not_seen_taken_lately():
    P = np.array([[0.0, 0.0]])
    Q = np.array([[1.0, 0.0], [3.0, 0.0], [-2.0, 0.0]])
    seen = np.array([[9.0, -np.inf, -np.inf]])                            # target 0 seen taken at t = 9
    go = tf.explore_unseen(np.zeros((1, 2)), np.array([True]), np.array([False]), P, Q, seen, 10.0, 5.0, 2.0)
    assert go[0].tolist() == [-2.0, 0.0]                                    # nearest unseen: target 2, at 2 m/s
    old = tf.explore_unseen(np.zeros((1, 2)), np.array([True]), np.array([False]), P, Q, seen, 20.0, 5.0, 2.0)
    assert old[0].tolist() == [2.0, 0.0]                                    # seen 11 s ago: forgotten
    held = tf.explore_unseen(np.zeros((1, 2)), np.array([True]), np.array([True]), P, Q, seen, 10.0, 5.0, 2.0)
    assert held[0].tolist() == [0.0, 0.0]                                   # a robot with a report follows it


def _poison_case():
    """Robot 1 sits on target 0 (a filled vacancy); robots 0 and 1 heard robot 2 report it (seen free at t = 5);
    robot 2 holds a notice issued at 4 for target 2; robot 3 hears only robot 2, and target 0 is out of its
    range; robot 1 broadcast a report of target 1."""
    p = ms.MeanShiftParams()
    P = np.array([[0.9, 0.0], [0.0, 0.05], [1.6, 0.0], [3.0, 0.0]])
    Q = np.array([[0.0, 0.0], [10.0, 0.0], [-9.0, 0.0]])
    nb, ri, tk, td, _ = ms.sense(P, cKDTree(Q), p)
    density, _ = dens.local_density(P, ri, tk, td, 4, p, with_occupancy=False)
    live = dens.live_pairs(P, Q, ri, tk, td, density, 4, p)
    state = ms.init(4, Q, p, np.random.default_rng(0))
    nan = [np.nan, np.nan]
    state = ms.MeanShiftState(**{**state.__dict__,
                                 "vacancy_at": np.array([[10.0, 0.0], [10.0, 0.0], [0.0, 0.0], nan]),
                                 "vacancy_hop": np.array([4, 3, 2, 4]), "vacancy_stamp": np.array([5.1, 5.1, 5.0, -np.inf]),
                                 "taken_at": np.array([nan, nan, [-9.0, 0.0], nan]),
                                 "taken_stamp": np.array([-np.inf, -np.inf, 4.0, -np.inf])})
    return p, P, nb, live, live.dist > p.delta_1, state


def test_taken_notices_are_issued_by_robots_that_see_the_reported_vacancy_taken_and_relayed():
    p, P, nb, live, free, state = _poison_case()
    at, stamp = tf.taken_notices(P, nb, state, live, free, 6.0, 4, p.vacancy_ttl, p.r_s)
    assert at[:2].tolist() == [0j, 0j] and stamp[:2].tolist() == [6.0, 6.0]   # they see target 0 taken: new notices
    assert at[2] == -9 + 0j and stamp[2] == 4.0                             # 2 keeps its own
    assert at[3] == -9 + 0j and stamp[3] == 4.0                             # 3 relays it
    _, late = tf.taken_notices(P, nb, state, live, free, 4.0 + p.vacancy_ttl + 1.0, 4, p.vacancy_ttl, p.r_s)
    assert not np.isfinite(late[2:]).any()                                  # older than the TTL: gone


def test_poison_reports_replaces_a_report_older_than_its_notice_or_drops_it():
    p, P, nb, live, free, state = _poison_case()
    reports = _reports([3, 3, 0, 3], [[0.0, 0.0]] * 4, [5.0, 5.0, 6.0, 5.0])
    notice_at, notice_stamp = np.zeros(4, complex), np.array([5.5, 4.0, 5.5, 5.5])
    out = tf.poison_reports(reports, notice_at, notice_stamp, P, nb, state, 6.0, 4, p.vacancy_ttl, p.r_s)
    assert out.at[0].tolist() == [10.0, 0.0] and out.hop[0] == 4 and out.stamp[0] == 5.1   # 1's report, one hop on
    assert out.at[1].tolist() == [0.0, 0.0]                                 # seen free after its notice: kept
    assert out.at[2].tolist() == [0.0, 0.0]                                 # a robot that sees it itself (hop 0)
    assert np.isnan(out.at[3]).all() and out.hop[3] == 4                    # no other report heard: dropped


def test_the_prototypes_are_off_by_default_and_off_in_the_literal_reading():
    p = ms.MeanShiftParams()
    assert not (p.vacancy_claims or p.vacancy_poison) and p.escape_waits_closing == 0 and p.explore_memory == 0
    on = ms.MeanShiftParams(variant="literal", vacancy_claims=True, escape_waits_closing=5, explore_memory=5.0,
                            vacancy_poison=True)
    r = on.resolved()
    assert not (r.vacancy_claims or r.vacancy_poison) and r.escape_waits_closing == 0 and r.explore_memory == 0


@pytest.mark.parametrize("field", [{"vacancy_claims": True}, {"escape_waits_closing": 3}, {"explore_memory": 5.0},
                                   {"vacancy_poison": True}])
def test_each_prototype_converges_on_the_dna_without_contact(field):
    sc = load_scenario("fig5_dna.toml", seed=3)
    stage = replace(sc.stages[0], shape="dna", timeout=60.0)
    sc = replace(sc, n=40, stages=(stage,), params={**sc.params, **field}, record_every=1e9, name="flow")
    summary, _ = run_scenario(sc, progress=False)
    st = summary["stages"][0]
    assert st["converged"], f"not converged: M1 {st['final_m1']}"
    assert st["min_pair_distance_m"] > 2 * 0.15 + 0.02 - 1e-9
