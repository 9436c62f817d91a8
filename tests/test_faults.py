"""Faults in the swarm and more targets than robots (scenario section [faults], stages.targets)."""

import tomllib
from dataclasses import replace

import numpy as np
import pytest

from swarm_bullet.errors import InputError
from swarm_bullet.runner import run_scenario
from swarm_bullet.scenario import parse_scenario

BASE = """
name = "faulty"
seed = 5
[swarm]
n = 20
[[stages]]
shape = "star"
timeout = 90
{stage_extra}
[faults]
{faults}
"""


def _scenario(faults="", stage_extra=""):
    from swarm_bullet.faults import check_faults

    sc = parse_scenario(tomllib.loads(BASE.format(faults=faults, stage_extra=stage_extra)), "faulty.toml")
    check_faults(sc.faults, sc.source, min(st.timeout for st in sc.stages))     # as the runner does first
    return sc


def _summary(sc):
    summary, rec = run_scenario(sc, progress=False)
    summary.pop("wall_time_s")
    return summary, rec


def _on_distinct_targets(positions, targets, active=None):
    from scipy.spatial import cKDTree

    d, k = cKDTree(targets).query(positions)
    if active is not None:
        d, k = d[active], k[active]
    return bool(np.all(d <= 0.05) and len(set(k)) == len(k))


def test_more_targets_than_robots_every_robot_on_a_distinct_target():
    """With m > n the law still puts every robot on a distinct target. (It does not yet keep the
    occupied targets connected, which the M2 test for m > n also asks: see README, robustness.)"""
    summary, rec = _summary(_scenario(stage_extra="targets = 26"))
    stage = summary["stages"][0]
    assert stage["targets"] == 26 and summary["n"] == 20
    assert _on_distinct_targets(rec.positions[-1], rec.targets[0])
    assert stage["final_m1"] > 0.99


def test_robot_failures_stop_robots_dead_and_others_finish_with_spare_targets():
    sc = _scenario("robot_failures = [{t = 2.0, count = 2}]", "targets = 26")
    summary, rec = _summary(sc)
    stage = summary["stages"][0]
    assert stage["failed_robots"] == 2
    # the two failed robots never move after t = 2 s
    times = np.asarray(rec.times)
    frames = np.asarray(rec.positions)
    after = frames[times >= 2.0 + 1e-9]
    still = np.all(np.abs(after - after[0]) < 1e-9, axis=(0, 2))
    assert still.sum() >= 2
    working = ~still
    assert _on_distinct_targets(rec.positions[-1], rec.targets[0], working)
    assert stage["min_pair_distance_m"] > 2 * 0.15


def test_same_seed_same_summary_under_every_fault():
    faults = ("robot_failures = [{t = 1.0, fraction = 0.1}]\nlocalisation_noise = 0.02\n"
              "message_loss = 0.2\nactuator_noise = 0.1")
    sc = _scenario(faults, "targets = 24")
    a, _ = _summary(sc)
    b, _ = _summary(sc)
    assert a == b
    assert a["faults"]["message_loss"] == 0.2 and a["stages"][0]["failed_robots"] == 2


def test_localisation_noise_changes_the_run_but_keeps_it_safe():
    clean, _ = _summary(_scenario())
    noisy, _ = _summary(_scenario("localisation_noise = 0.02"))
    assert noisy["stages"][0] != clean["stages"][0]
    assert noisy["stages"][0]["min_pair_distance_m"] > 2 * 0.15 - 0.02


@pytest.mark.parametrize("faults, message", [
    ("robot_failures = [{t = 1.0}]", "exactly one of count or fraction"),
    ("robot_failures = [{t = 1.0, count = 20}]", "at least one must keep working"),
    ("message_loss = 1.5", "probability < 1"),
    ("localisation_noise = -0.1", "must be >= 0"),
    ("actuater_noise = 0.1", "did you mean 'actuator_noise'"),
    ("latency = -0.1", "faults.latency must be >= 0"),
    ("latency = 91.0", "faults.latency must be <= the stage timeout (90 s)"),
    ("clock_jitter = 0.9", "faults.clock_jitter must be >= 0 and < 0.9"),
    ("clock_jitter = -0.01", "faults.clock_jitter must be >= 0 and < 0.9"),
    ("comm_range = 0.0", "faults.comm_range must be > 0"),
    ("comm_range = -1", "faults.comm_range must be > 0"),
    ("comm_range = 0.9", "faults.comm_range = 0.9 m is too short for stages[0].spacing = 1.0 m"),
    ("message_loss = 0.2\nloss_burst = 0.5", "faults.loss_burst must be >= 1"),
    ("loss_burst = 3", "loss_burst needs faults.message_loss > 0"),
    ("message_loss = 0.8\nloss_burst = 2", "loss_burst must be >= message_loss / (1 - message_loss) = 4"),
    ("localisation_bias = -0.01", "faults.localisation_bias must be >= 0"),
    ("robot_reboots = [{t = 1.0, count = 21}]", "faults.robot_reboots[0].count must be <= swarm.n (20)"),
    ("robot_reboots = [{t = -1.0, count = 2}]", "faults.robot_reboots[0].t must be >= 0"),
    ("robot_reboot = [{t = 1.0, count = 2}]", "did you mean 'robot_reboots'"),
    ("latancy = 0.3", "did you mean 'latency'"),
    ("clock_jiter = 0.2", "did you mean 'clock_jitter'"),
    ("latency = true", "faults.latency must be a number"),
])
def test_bad_faults(faults, message):
    with pytest.raises(InputError) as err:
        _scenario(faults)
    assert message in str(err.value)


def test_targets_fewer_than_robots_is_refused():
    with pytest.raises(InputError, match="targets must be >= swarm.n"):
        _scenario(stage_extra="targets = 12")


# ---- the faults of real conditions: latency, clocks, range, bursts, bias, reboots ------------------

def _injector(faults_text, n=20, dt=0.1, controller="meanshift"):
    from swarm_bullet.controllers import CONTROLLERS
    from swarm_bullet.faults import parse_faults
    from swarm_bullet.faults_injector import FaultInjector

    faults = parse_faults(tomllib.loads(faults_text), n, "f.toml")
    return FaultInjector(faults, n, 7, dt, CONTROLLERS[controller],
                         "f.toml", controller)


def _meanshift_state(n, hop):
    from swarm_bullet.controllers import meanshift

    state = meanshift.init(n, np.array([[0.0, 0.0], [1.0, 0.0]]), meanshift.MeanShiftParams(), np.random.default_rng(0))
    return replace(state, hop_count=np.full(n, hop, dtype=np.int64))


def test_gilbert_elliott_channel_has_the_loss_rate_and_the_mean_burst():
    for text, burst in (("message_loss = 0.2\nloss_burst = 5", 5.0), ("message_loss = 0.2", 1.0 / 0.8)):
        inj = _injector(text, n=50)
        lost = np.array([inj._lost(None) for _ in range(4000)])            # cycles x robots
        assert lost.mean() == pytest.approx(0.2, abs=0.01)
        starts = (lost[1:] & ~lost[:-1]).sum()
        assert lost[1:].sum() / starts == pytest.approx(burst, rel=0.08)   # mean run of lost cycles


def test_latency_delivers_broadcasts_whole_periods_late():
    inj = _injector("latency = 0.25")                                      # -> 3 periods of 0.1 s
    assert inj.delay_steps == 3
    heard = [int(inj.heard(_meanshift_state(20, k)).hop_count[0]) for k in range(8)]
    assert heard == [0, 0, 0, 0, 1, 2, 3, 4]
    assert int(_injector("").heard(_meanshift_state(20, 5)).hop_count[0]) == 5


def test_late_fields_delay_only_the_named_broadcasts(monkeypatch):
    """The diagnostic of benchmarks/faults.py --late-fields: with latency, the named broadcast fields are
    heard late and every other one on time."""
    from swarm_bullet.faults_injector import FaultInjector

    monkeypatch.setattr(FaultInjector, "late_fields", frozenset({"hop_count"}))
    inj = _injector("latency = 0.25")
    heard = []
    for k in range(6):
        state = replace(_meanshift_state(20, k), vacancy_hop=np.full(20, 10 + k, dtype=np.int64))
        got = inj.heard(state)
        heard.append((int(got.hop_count[0]), int(got.vacancy_hop[0])))
    assert heard == [(0, 10), (0, 11), (0, 12), (0, 13), (1, 14), (2, 15)]


def test_localisation_bias_is_a_constant_offset_of_the_given_length_per_robot():
    inj = _injector("localisation_bias = 0.03")
    p = np.zeros((20, 2))
    a, b = inj.sense(p), inj.sense(p)
    assert np.array_equal(a, b)
    np.testing.assert_allclose(np.linalg.norm(a, axis=1), 0.03)
    assert np.ptp(np.arctan2(a[:, 1], a[:, 0])) > 1.0                    # directions differ per robot


def test_reboot_restarts_chosen_working_robots_from_the_initial_state():
    inj = _injector("robot_reboots = [{t = 2.0, count = 5}]\nrobot_failures = [{t = 1.0, count = 3}]")
    world = type("W", (), {"can_freeze": False})()
    inj.fail_due(1.0, world)
    state, initial = _meanshift_state(20, 3), _meanshift_state(20, 20)
    assert inj.reboot_due(1.9, state, initial) is state
    after = inj.reboot_due(2.0, state, initial)
    rebooted = after.hop_count == 20
    assert rebooted.sum() == 5 and not (rebooted & ~inj.active).any()
    assert inj.reboot_due(3.0, after, initial) is after                    # once


def test_clock_jitter_gives_each_robot_its_own_period():
    from swarm_bullet.faults_injector import JITTER_SUBSTEPS, ControlClock

    assert ControlClock(10, 0.1, 0.0, 1).due(0.0) is None
    clock = ControlClock(200, 0.1, 0.2, 1)
    assert clock.step_dt == pytest.approx(0.1 / JITTER_SUBSTEPS)
    steps = 50 * JITTER_SUBSTEPS                                           # 50 periods of 0.1 s
    ticks = np.sum([clock.due(k * clock.step_dt) for k in range(steps)], axis=0)
    expected = steps * clock.step_dt / clock.period
    assert np.all(np.abs(ticks - expected) <= 1.5)                         # phase and the step grid
    assert ticks.min() < 45 and ticks.max() > 55                           # periods spread by +-20 %


def test_comm_range_reaches_the_controller(monkeypatch):
    from swarm_bullet import controllers
    from swarm_bullet.controllers.base import ControllerSpec

    seen = []
    real = controllers.CONTROLLERS["meanshift"]

    def spy(sensed, state, params, rng):
        seen.append(sensed.comm_range)
        return real.step(sensed, state, params, rng)

    monkeypatch.setitem(controllers.CONTROLLERS, "meanshift", replace(real, step=spy))
    assert isinstance(controllers.CONTROLLERS["meanshift"], ControllerSpec)
    sc = _scenario("comm_range = 1.6")
    run_scenario(replace(sc, stages=(replace(sc.stages[0], timeout=1.0),)), progress=False)
    assert seen and set(seen) == {1.6}


def test_task_swap_hears_goals_only_within_the_radio_range():
    """Two robots 1.2 m apart with the same goal: within radio range one gives it up; out of it neither does."""
    from swarm_bullet.controllers import CONTROLLERS, Sensed

    spec = CONTROLLERS["task-swap"]
    params = spec.make_params("paper-sim", {})
    P = np.array([[0.0, 0.0], [1.2, 0.0]])
    Q = np.array([[0.6, 3.0], [5.0, 5.0], [-5.0, 5.0]])
    state = spec.init(2, Q, params, np.random.default_rng(0))
    state = replace(state, goal=np.array([0, 0]), known=np.zeros((2, 3), bool))
    goals = {}
    for comm in (None, 1.0):
        _, new = spec.step(Sensed(P, Q, 0.1, comm_range=comm), state, params, np.random.default_rng(0))
        goals[comm] = tuple(new.goal)
    assert len(set(goals[None])) == 2          # heard: the duplicate is resolved
    assert goals[1.0] == (0, 0)                # unheard: each still believes the goal is its own


@pytest.mark.parametrize("world", ["kinematic", "unicycle", "bullet"])
def test_every_new_fault_together_same_seed_same_summary(world):
    """All faults at once, in every world: the run is deterministic, safe, and makes progress."""
    faults = ("latency = 0.2\nclock_jitter = 0.2\ncomm_range = 1.6\nmessage_loss = 0.1\nloss_burst = 3\n"
              "localisation_bias = 0.01\nlocalisation_noise = 0.005\nrobot_reboots = [{t = 1.0, count = 3}]\n"
              "robot_failures = [{t = 2.0, count = 1}]")
    sc = _scenario(faults, "targets = 24")
    n = 8 if world == "bullet" else 20
    sc = replace(sc, world=world, n=n, stages=(replace(sc.stages[0], timeout=8.0 if world == "bullet" else 20.0,
                                                         targets=n + 2),))
    a, _ = _summary(sc)
    b, _ = _summary(sc)
    assert a == b
    stage = a["stages"][0]
    assert stage["failed_robots"] == 1 and a["faults"]["clock_jitter"] == 0.2
    assert stage["min_pair_distance_m"] > 2 * 0.15 - 0.02
    assert stage["final_m1"] > (0.5 if world == "bullet" else 0.9)


def test_jittered_clocks_keep_ticking_into_the_next_stage():
    """Robots tick on the run's clock: a second stage starts moving at once (not after as long as
    the first stage took)."""
    from swarm_bullet.scenario import Stage

    sc = _scenario("clock_jitter = 0.2\nlatency = 0.2")
    sc = replace(sc, n=10, record_every=0.1, stages=(Stage("text:R", 0.6, 60.0), Stage("text:L", 0.6, 60.0)))
    summary, rec = _summary(sc)
    assert [s["converged"] for s in summary["stages"]] == [True, True]
    assert summary["stages"][0]["convergence_time_s"] > 2.0
    stages, frames = np.asarray(rec.stages), np.asarray(rec.positions)
    first = int(np.argmax(stages == 1))
    moved = np.linalg.norm(frames[first + 5] - frames[first], axis=1).max()     # within 0.5 s
    assert moved > 0.05


def test_meanshift_hears_broadcasts_only_within_the_radio_range():
    """heard_pairs keeps the sensed pairs within comm_range: a farther neighbour is sensed but silent."""
    from swarm_bullet.controllers.meanshift import heard_pairs
    from swarm_bullet.controllers.meanshift_tables import NeighbourPairs

    nb = NeighbourPairs(np.array([0, 1, 0, 2]), np.array([1, 0, 2, 0]), np.array([1.0, 1.0, 1.6, 1.6]),
                        np.array([1 + 0j, -1 + 0j, 1.6j, -1.6j]))
    assert heard_pairs(nb) is nb
    heard = heard_pairs(nb, 1.5)
    assert list(zip(heard.i, heard.j)) == [(0, 1), (1, 0)] and np.all(heard.dist <= 1.5)


def test_the_faults_benchmark_runs_a_baseline_without_the_message_faults_it_cannot_take():
    """benchmarks/faults.py --controller: task-swap declares no broadcast state, so latency and loss (which
    would raise InputError for it) are left out of its conditions; the law keeps them."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import faults as bench

    assert bench.message_faults_left_out("task-swap") == bench.MESSAGE_FAULTS
    assert bench.message_faults_left_out("meanshift") == ()
    no_messages = bench.CONDITIONS["all with radio 1.2 m without latency or loss"]
    assert no_messages["comm_range"] == 1.2 and not set(no_messages) & set(bench.MESSAGE_FAULTS)
    assert all("," not in c for c in bench.CONDITIONS)                 # --conditions is comma-separated
    row = bench._trial(("star", "all with radio 1.2 m", "kinematic", 12, 0, 2.0, {}, None, "task-swap"))
    assert row["condition"] == "all with radio 1.2 m" and row["min_dist"] > 0     # ran, where latency would raise
