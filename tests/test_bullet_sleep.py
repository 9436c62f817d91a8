"""Sleeping robots at rest (``[bullet] sleep_at_rest``, worlds/bullet_engine.RestSleep): a robot whose
wheel targets stay 0 sleeps and stays put, wakes on a command and then drives as an awake robot does,
a slow command never lets it sleep, and a robot driven into a sleeper gives the same contact events
as into an awake one, in one client and across two; workers give the same results bit for bit."""

import numpy as np
import pytest

from swarm_bullet.errors import InputError
from swarm_bullet.robots import robot_profile
from swarm_bullet.worlds.bullet import BulletWorld

PAPER = robot_profile("paper-sim")


def at_rest(w, periods: int):
    for _ in range(periods):
        w.step(np.zeros((w.n, 2)))


def test_robots_at_rest_fall_asleep_and_do_not_move():
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    runs = {}
    for on in (False, True):
        with BulletWorld(PAPER, sleep_at_rest=on, sleep_after=3) as w:
            w.reset(pos, np.zeros(3))
            at_rest(w, 2)
            assert not w.asleep().any()           # not before 3 periods of zero targets
            at_rest(w, 8)
            before = w._com_pos.copy()
            at_rest(w, 10)
            runs[on] = (w.asleep(), np.abs(w._com_pos - before).max())
    assert not runs[False][0].any() and runs[False][1] > 1e-4      # awake robots at rest creep
    assert runs[True][0].all() and runs[True][1] == 0.0             # sleepers stay exactly put


def drive_after_rest(on: bool, v: float = 0.5, omega: float = 0.8):
    with BulletWorld(PAPER, sleep_at_rest=on) as w:
        w.reset(np.array([[0.0, 0.0], [2.0, 0.0]]), np.zeros(2))
        at_rest(w, 10)
        slept = w.asleep()[0]
        start, head0 = w.positions[0].copy(), w.headings[0]
        track = []
        for _ in range(10):
            f = np.zeros((2, 2))
            th = w.headings[0]
            f[0] = v * np.array([np.cos(th), np.sin(th)]) + omega / w.k_omega * np.array([-np.sin(th), np.cos(th)])
            w.step(f)
            track.append(w.positions[0] - start)
        speeds = w.body_velocities()
        return slept, w.asleep(), np.array(track), w.headings[0] - head0, speeds[0][0], speeds[1][0]


def test_a_sleeper_wakes_on_command_and_drives_as_an_awake_robot_does():
    slept, asleep, track, turn, v, omega = drive_after_rest(True)
    _, _, track_awake, turn_awake, v_awake, omega_awake = drive_after_rest(False)
    assert slept and not asleep[0] and asleep[1]        # woken by its command; the other sleeps on
    assert np.linalg.norm(track[-1]) > 0.4
    # Bullet activates a woken body's colliders at the end of its first physics step: it starts one
    # step (10 ms) late, so it turns up to 1.5 steps' worth less and lags by up to 2 cm after 1 s
    assert 0.0 <= turn_awake - turn < 1.5 * 0.8 * 0.01
    assert np.abs(track - track_awake).max() < 0.02
    assert v == pytest.approx(v_awake, rel=0.01) and omega == pytest.approx(omega_awake, rel=0.01)


def slow_drive(on: bool) -> float:
    """How far one robot, at rest for 0.5 s, then commanded 5 mm/s for 4 s, drives."""
    with BulletWorld(PAPER, sleep_at_rest=on, sleep_after=1) as w:
        w.reset(np.array([[0.0, 0.0]]), np.zeros(1))
        at_rest(w, 5)
        assert w.asleep()[0] == on
        x0 = w.positions[0, 0]
        for _ in range(40):                  # 4 s at 5 mm/s, as slow as sleep_speed
            w.step(np.array([[0.005, 0.0]]))
            assert not w.asleep()[0]
        return w.positions[0, 0] - x0


def test_a_slow_command_never_lets_a_robot_sleep():
    """Bullet's own sleeping (2 s below its threshold) would stop a robot at 5 mm/s; here it drives on."""
    awake = slow_drive(False)
    assert awake > 0.015
    assert slow_drive(True) == pytest.approx(awake, rel=0.05)


def push_into(on: bool, robots_per_client: int = 0, workers: int = 1):
    """Robot 1 rests (asleep with ``on``) at x = 0.5 m; robot 0 drives into it at 0.5 m/s from
    x = -1 m (no U5); robots 2-3 rest out of reach. Contact events, final poses, and which robots
    slept before the first contact (the number of clients last)."""
    pos = np.array([[-1.0, 0.0], [0.5, 0.0], [0.0, 2.0], [0.5, 2.0]])
    with BulletWorld(PAPER, sleep_at_rest=on, safety_limit=False, robots_per_client=robots_per_client,
                     handover_margin=5.0, workers=workers) as w:
        w.reset(pos, np.zeros(4))
        events, slept = [], np.zeros(4, dtype=bool)
        for _ in range(40):
            f = np.zeros((4, 2))
            f[0, 0] = 0.5
            w.step(f)
            slept |= w.asleep() if not events else False
            events += [(c.t, c.i, c.j) for c in w.contacts()]
        return events, w.positions, slept, len(set(w._owner.tolist()))


@pytest.mark.parametrize("robots_per_client", [0, 2])
def test_a_robot_driven_into_a_sleeper_gives_the_same_contact_events(robots_per_client):
    events, pos, slept, clients = push_into(True, robots_per_client)
    events_awake, pos_awake, _, _ = push_into(False, robots_per_client)
    assert not slept[0] and slept[1:].all()
    assert clients == (1 if robots_per_client == 0 else 2)
    assert len(events) >= 3 and events == events_awake
    assert pos[1, 0] > 0.55                                 # the sleeper was pushed away
    assert np.abs(pos - pos_awake).max() < 0.005


def test_sleeping_is_deterministic_and_the_same_with_workers():
    one = push_into(True, 2)
    again = push_into(True, 2)
    workers = push_into(True, 2, workers=2)
    for other in (again, workers):
        assert other[0] == one[0]
        assert np.array_equal(other[1], one[1])


def test_a_crowd_with_sleepers_is_the_same_with_workers_bit_for_bit():
    """40 robots in 6 clients: half rest (they fall asleep), half drive through them across borders
    (hand-overs, ghosts, wake-ups by commands and by contacts)."""
    n = 40
    out = []
    for workers in (1, 2):
        rng, cmd = np.random.default_rng(5), np.random.default_rng(1)
        with BulletWorld(PAPER, robots_per_client=8, workers=workers, safety_limit=False, sleep_at_rest=True,
                         sleep_after=1) as w:
            w.reset(np.stack(np.divmod(np.arange(n), 7), axis=1) * 0.8, rng.uniform(-3, 3, n))
            moving = np.arange(n) % 2 == 0
            trace, events, slept = [], [], 0
            for s in range(24):
                f = cmd.normal(0.0, 0.5, (n, 2)) + 1.0 if s >= 4 else np.zeros((n, 2))
                f[~moving] = 0.0
                w.step(f)
                slept += int(w.asleep().sum())
                events += [(c.t, c.i, c.j) for c in w.contacts()]
                trace.append(np.concatenate([w.positions.ravel(), w.headings]))
            out.append((np.array(trace), events, slept, w._handovers))
    assert out[0][2] > 100 and out[0][3] > 0 and len(out[0][1]) > 0
    assert np.array_equal(out[0][0], out[1][0]) and out[0][1:] == out[1][1:]


@pytest.mark.parametrize("key,value", [("sleep_after", 0), ("sleep_speed", 0.0), ("sleep_at_rest", 1)])
def test_bad_sleep_options_name_their_key(key, value):
    with pytest.raises(InputError, match=f"bullet.{key}"):
        BulletWorld(PAPER, **{key: value})


def test_a_scenario_with_hold_radius_and_sleeping_converges_and_repeats_exactly(tmp_path):
    """Through the runner: `[params] hold_radius` and `[bullet] sleep_at_rest`, the same summary twice,
    robots asleep on their targets, and the scenario file's keys checked."""
    import tomllib

    from swarm_bullet.runner import run_scenario
    from swarm_bullet.scenario import parse_scenario
    from swarm_bullet.worlds import bullet_engine

    csv = tmp_path / "targets.csv"
    csv.write_text("x,y\n" + "\n".join(f"{x},{y}" for x, y in [(0.0, 0.0), (0.6, 0.0), (1.2, 0.0), (0.6, 0.6)]) + "\n")
    text = f"""
name = "sleepers"
seed = 1
world = "bullet"
robot = "turtlebot3-burger"
preset = "paper-experiment"
[params]
hold_radius = 0.02
[bullet]
sleep_at_rest = true
[swarm]
n = 4
margin = 1.0
[[stages]]
shape = "{csv}"
spacing = 0.6
timeout = 60
"""
    slept = []
    update = bullet_engine.RestSleep.update

    def counted(self, *args):
        out = update(self, *args)
        slept.append(int(self.asleep.sum()))
        return out

    bullet_engine.RestSleep.update = counted
    try:
        sc = parse_scenario(tomllib.loads(text), "sleepers.toml")
        runs = [run_scenario(sc, progress=False)[0] for _ in range(2)]
    finally:
        bullet_engine.RestSleep.update = update
    for summary in runs:
        summary.pop("wall_time_s", None)
        for stage in summary["stages"]:
            stage.pop("wall_time_s", None)
    assert runs[0] == runs[1]
    stage = runs[0]["stages"][0]
    assert stage["converged"] and stage["robot_contacts"] == 0
    assert max(slept) >= 1
    with pytest.raises(InputError, match="sleepers.toml: bullet.sleep_after"):
        parse_scenario(tomllib.loads(text.replace("sleep_at_rest = true", "sleep_after = 0")), "sleepers.toml")
