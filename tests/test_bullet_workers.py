"""The bullet world's worker processes (worlds/bullet_parallel.py, bullet_host.py): the same results
as one process, bit for bit, and no process left behind; and one process gives the same results
whatever the order of the clients' physics steps (worlds/bullet_schedule.py)."""

import os
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest

from swarm_bullet.errors import InputError
from swarm_bullet.robots import robot_profile
from swarm_bullet.worlds.bullet import BulletWorld

PAPER = robot_profile("paper-sim")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:                         # a zombie (exited, not yet reaped by its parent) is gone too
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def _crowd(workers: int, polling: str, spacing: float = 0.5):
    """40 robots in 6 clients without U5: contacts across borders, hand-overs."""
    rng = np.random.default_rng(5)
    n = 40
    with BulletWorld(PAPER, dt=0.1, robots_per_client=8, workers=workers, contact_polling=polling,
                     safety_limit=False) as w:
        w.reset(np.stack(np.divmod(np.arange(n), 7), axis=1) * spacing, rng.uniform(-3, 3, n))
        cmd = np.random.default_rng(1)
        events, trace = [], []
        for s in range(12):
            w.step(cmd.normal(0.0, 1.0, (n, 2)) + (0.5 if s < 6 else -0.5))
            events += [(c.t, c.i, c.j) for c in w.contacts()]
            trace.append(np.concatenate([w.positions.ravel(), w.headings, *w.body_velocities(), w.tilts()]))
        pids = w.worker_pids() if workers > 1 else []
        return np.array(trace), events, w._handovers, len(set(w._owner.tolist())), pids


@pytest.mark.parametrize("polling,workers,spacing", [("physics", 2, 0.5), ("control", 3, 0.5), ("physics", 2, 0.7)])
def test_workers_give_the_same_results_bit_for_bit(polling, workers, spacing, monkeypatch):
    import swarm_bullet.worlds.bullet_parallel as bullet_parallel
    from swarm_bullet.worlds.bullet_schedule import round_schedule

    rounds = []

    def counted(*args):
        rounds.append(len(out := round_schedule(*args)))
        return out

    monkeypatch.setattr(bullet_parallel, "round_schedule", counted)
    one = _crowd(1, polling, spacing)
    many = _crowd(workers, polling, spacing)
    assert max(rounds) > 1                               # ghosts across workers: poses exchanged
    if spacing > 0.5:                                    # and rounds of several steps in a row
        assert min(rounds) < 10
    assert len(many[4]) == workers and one[3] == many[3] == 6
    assert one[2] > 0 and one[1]                         # hand-overs and contacts happened
    assert np.array_equal(one[0], many[0])
    assert one[1:4] == many[1:4]
    time.sleep(0.2)
    assert not any(_alive(pid) for pid in many[4])      # closed with the world


@pytest.mark.parametrize("polling", ["physics", "physics-global"])
def test_the_step_schedule_gives_the_physics_of_round_robin_bit_for_bit(polling, monkeypatch):
    import swarm_bullet.worlds.bullet_contacts as bullet_contacts

    mine = _crowd(1, polling)

    def round_robin(clients, links, substeps):
        return [(c, k) for k in range(substeps) for c in clients]

    monkeypatch.setattr(bullet_contacts, "step_schedule", round_robin)
    theirs = _crowd(1, polling)
    assert mine[2] > 0 and len(mine[1]) > 10               # hand-overs and contacts happened
    assert np.array_equal(mine[0], theirs[0])
    assert mine[1:4] == theirs[1:4]


def test_a_worker_error_is_raised_here_and_ends_every_worker():
    bad = replace(PAPER, wheel_joints=("no_such_joint", "wheel_right_joint"))
    w = BulletWorld(bad, dt=0.1, robots_per_client=2, workers=2)
    try:
        with pytest.raises(InputError, match="no_such_joint"):
            w.reset(np.arange(12.0).reshape(6, 2), np.zeros(6))
        assert w.worker_pids() == []
    finally:
        w.close()


def test_workers_end_when_their_world_process_dies():
    code = ("import os, sys, numpy as np\n"
            "from swarm_bullet.robots import robot_profile\n"
            "from swarm_bullet.worlds.bullet import BulletWorld\n"
            "w = BulletWorld(robot_profile('paper-sim'), robots_per_client=2, workers=2)\n"
            "w.reset(np.arange(12.0).reshape(6, 2), np.zeros(6))\n"
            "print(*w.worker_pids(), flush=True)\n"
            "os._exit(0)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    pids = [int(x) for x in out.stdout.split()]
    assert len(pids) == 2, out.stderr
    deadline = time.time() + 10.0
    while any(_alive(pid) for pid in pids) and time.time() < deadline:
        time.sleep(0.1)
    assert not any(_alive(pid) for pid in pids)


def test_one_client_runs_here_and_workers_are_checked():
    with BulletWorld(PAPER, dt=0.1, workers=2) as w:       # 3 robots: one client, no worker
        w.reset(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]), np.zeros(3))
        w.step(np.ones((3, 2)))
        assert w.worker_pids() == []
    with pytest.raises(InputError, match="bullet.workers"):
        BulletWorld(PAPER, dt=0.1, workers=0)


def test_a_scenario_table_sets_workers_and_bad_values_name_the_key():
    from dataclasses import asdict

    from swarm_bullet.worlds import parse_world_options
    from swarm_bullet.worlds.bullet_parallel import ParallelBulletWorld

    options = asdict(parse_world_options("bullet", {"workers": 2}, "s.toml"))
    options.pop("gui")
    with BulletWorld(PAPER, 0.1, **options) as w:
        assert isinstance(w, ParallelBulletWorld)
    for bad in (0, 1.5, "auto"):
        with pytest.raises(InputError, match=r"s.toml: .*bullet.workers"):
            parse_world_options("bullet", {"workers": bad}, "s.toml")
