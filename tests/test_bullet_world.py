"""The pybullet world: URDFs, tracking, contact sensing, determinism (swarm_bullet.worlds.bullet)."""

import json
import math
import os
import select
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from contextlib import contextmanager

import numpy as np
import pybullet as p
import pytest

from swarm_bullet.data import data_dir
from swarm_bullet.errors import InputError
from swarm_bullet.robots import ROBOT_PROFILES
from swarm_bullet.worlds.bullet import BulletSettings, BulletWorld
from swarm_bullet.worlds.bullet_engine import close_idle_clients

PROFILES = list(ROBOT_PROFILES.values())
URDFS = sorted(data_dir("urdf").glob("*.urdf"))
REQUIRED_LINKS = {"base_footprint", "base_link", "wheel_left_link", "wheel_right_link",
                  "caster_back_link"}
REQUIRED_JOINTS = {"wheel_left_joint", "wheel_right_joint"}


def profile_for(urdf_name):
    return next(pr for pr in PROFILES if pr.urdf == urdf_name)


def body_frame_command(world, v, omega):
    """Planar commands f = v h + (omega / k) h_perp, which the transform maps back to (v, omega)."""
    th = world.headings
    h = np.stack([np.cos(th), np.sin(th)], axis=1)
    hp = np.stack([-np.sin(th), np.cos(th)], axis=1)
    return v * h + (omega / world.k_omega) * hp


# ---------------------------------------------------------------- URDF files
def test_every_profile_has_its_urdf():
    names = {u.name for u in URDFS}
    assert {pr.urdf for pr in PROFILES} <= names


@pytest.mark.parametrize("urdf", URDFS, ids=lambda u: u.name)
def test_urdf_names_geometry_and_mass(urdf):
    prof = profile_for(urdf.name)
    root = ET.parse(urdf).getroot()
    links = {ln.get("name"): ln for ln in root.findall("link")}
    joints = {j.get("name"): j for j in root.findall("joint")}
    assert REQUIRED_LINKS <= set(links)
    assert REQUIRED_JOINTS <= set(joints)
    # base_footprint is the root (no joint has it as child)
    children = {j.find("child").get("link") for j in joints.values()}
    assert "base_footprint" not in children and "base_link" in children
    ys = []
    for name in ("wheel_left_joint", "wheel_right_joint"):
        j = joints[name]
        assert j.get("type") == "continuous"
        rpy = [float(x) for x in j.find("origin").get("rpy").split()]
        assert rpy == [-math.pi / 2, 0.0, 0.0]          # exact, not the rounded -1.57
        assert [float(x) for x in j.find("axis").get("xyz").split()] == [0, 0, 1]
        ys.append(float(j.find("origin").get("xyz").split()[1]))
        r = float(links[j.find("child").get("link")].find("collision/geometry/cylinder").get("radius"))
        assert r == pytest.approx(prof.wheel_radius, rel=1e-4)
    assert ys[0] - ys[1] == pytest.approx(prof.wheel_separation, rel=1e-4)
    body = links["base_link"].find("collision/geometry/cylinder")
    assert float(body.get("radius")) == pytest.approx(prof.r_body, rel=1e-6)
    mass = sum(float(ln.find("inertial/mass").get("value"))
               for ln in links.values() if ln.find("inertial") is not None)
    assert mass == pytest.approx(prof.mass, rel=0.02)


@pytest.mark.parametrize("prof", PROFILES, ids=lambda pr: pr.name)
def test_pybullet_sees_names_and_exact_wheel_axes(prof):
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(data_dir("urdf") / prof.urdf), flags=p.URDF_USE_IMPLICIT_CYLINDER,
                          physicsClientId=cid)
        info = [p.getJointInfo(body, j, physicsClientId=cid)
                for j in range(p.getNumJoints(body, physicsClientId=cid))]
        links = {i[12].decode() for i in info} | {
            p.getBodyInfo(body, physicsClientId=cid)[0].decode()}
        joints = {i[1].decode(): i[0] for i in info}
        assert REQUIRED_LINKS <= links
        assert REQUIRED_JOINTS <= set(joints)
        for name in REQUIRED_JOINTS:
            orn = p.getLinkState(body, joints[name], physicsClientId=cid)[5]
            axis = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)[:, 2]
            np.testing.assert_allclose(axis, [0, 1, 0], atol=1e-12)   # 1.57 would be 8e-4 off
    finally:
        p.disconnect(cid)


@pytest.mark.parametrize("prof", PROFILES, ids=lambda pr: pr.name)
def test_random_wheel_commands_do_not_tip(prof):
    rng = np.random.default_rng(5)
    with BulletWorld(prof) as w:
        w.reset(np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]]), np.array([0.0, 1.0, -2.0]))
        wmax = prof.v_max / prof.wheel_radius
        tilt, path = 0.0, np.zeros(3)
        for k in range(40):  # 4 s, a new random pair of wheel speeds every 0.2 s
            if k % 2 == 0:
                wl, wr = rng.uniform(-wmax, wmax, 3), rng.uniform(-wmax, wmax, 3)
            before = w.positions
            w.step_wheels(wl, wr)
            path += np.linalg.norm(w.positions - before, axis=1)
            tilt = max(tilt, float(w.tilts().max()))
            assert np.all(np.isfinite(w.positions)) and np.all(np.isfinite(w.headings))
        assert math.degrees(tilt) < 3.0
        assert np.all(np.abs(w.heights()) < 0.005)
        assert np.all(path > 0.5 * prof.v_max)   # they did move (about v_max / 2 on average)


# ---------------------------------------------------------------- pose and tracking
@pytest.mark.parametrize("prof", PROFILES, ids=lambda pr: pr.name)
def test_reset_reports_footprint_not_com(prof):
    with BulletWorld(prof) as w:
        pos = np.array([[1.0, -2.0], [-0.5, 0.7]])
        head = np.array([0.4, -2.5])
        w.reset(pos, head)
        np.testing.assert_allclose(w.positions, pos, atol=1e-9)
        np.testing.assert_allclose(w.headings, head, atol=1e-9)
        w.step(np.zeros((2, 2)))  # settle on the ground
        np.testing.assert_allclose(w.positions, pos, atol=2e-3)
        assert w.time == pytest.approx(0.1)


CASES = {"straight": (0.9, 0.0), "turn": (0.0, 0.5), "arc": (0.5, 0.5)}


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("prof", PROFILES, ids=lambda pr: pr.name)
def test_tracking_within_5_percent(prof, case):
    fv, fw = CASES[case]
    v, omega = fv * prof.v_max, fw * prof.omega_max
    if case == "arc":
        omega = v / (3 * prof.r_body)      # a circle of radius 3 r_body
    with BulletWorld(prof) as w:
        w.reset(np.zeros((1, 2)), np.zeros(1))
        got_v, got_w, cmd = [], [], []
        start, t0 = None, None
        for k in range(25):
            w.step(body_frame_command(w, v, omega))
            if k == 9:
                start, t0, h0 = w.positions.copy(), w.time, w.headings.copy()
            if k >= 10:
                a, b = w.body_velocities()
                got_v.append(a[0])
                got_w.append(b[0])
                cmd.append(w.last_commands)
        for lv, lw in cmd:        # every period sent the commanded (v, omega): within the limits, no bound
            np.testing.assert_allclose([lv[0], lw[0]], [v, omega], atol=1e-9)
        mv, mw = np.mean(got_v), np.mean(got_w)
        if v:
            assert mv == pytest.approx(v, rel=0.05)
            dist = np.linalg.norm(w.positions - start) if not omega else None
            if dist is not None:  # straight: positions agree with the velocity read-out
                assert dist / (w.time - t0) == pytest.approx(v, rel=0.05)
        else:
            assert abs(mv) < 0.05 * prof.v_max
        if omega:
            assert mw == pytest.approx(omega, rel=0.05)
        else:
            assert abs(mw) < 0.05 * prof.omega_max
            assert abs(w.headings[0] - h0[0]) < 0.02


# ---------------------------------------------------------------- contact sensing
@pytest.mark.parametrize("prof", PROFILES, ids=lambda pr: pr.name)
def test_head_on_robots_register_contact(prof):
    gap = 0.3
    x = prof.r_body + gap / 2
    # the sensor test drives them into each other: the world's own collision bound (U5) is off
    with BulletWorld(prof, settings=BulletSettings(safety_limit=False)) as w:
        w.reset(np.array([[-x, 0.0], [x, 0.0]]), np.array([0.0, np.pi]))
        events, d_first, d_before = [], None, []
        for _ in range(30):
            w.step(np.array([[prof.v_max, 0.0], [-prof.v_max, 0.0]]))
            d = np.linalg.norm(w.positions[0] - w.positions[1])
            if w.contacts() and d_first is None:
                d_first = d
            if not events:
                d_before.append(d)
            events += w.contacts()
        assert events, "the contact sensor saw nothing"
        assert {(c.i, c.j) for c in events} == {(0, 1)}
        # first touch after they could have met, and only once the bodies are together
        assert events[0].t >= gap / (2 * prof.v_max) - 1e-9
        assert events[0].t < 2.0
        assert d_first < 2 * prof.r_body + 0.01
        assert min(d_before[:-1]) > 2 * prof.r_body - 0.01   # no earlier (missed) overlap


@pytest.mark.parametrize("prof", PROFILES, ids=lambda pr: pr.name)
def test_parallel_robots_register_no_contact(prof):
    sep = 2 * prof.r_body + 0.05
    with BulletWorld(prof) as w:
        w.reset(np.array([[0.0, 0.0], [0.0, sep]]), np.zeros(2))
        for _ in range(20):
            w.step(np.array([[prof.v_max, -0.0], [prof.v_max, 0.0]]))
            assert w.contacts() == []
        assert w.positions[0, 0] > 1.0 * prof.v_max       # they did drive, side by side
        assert abs(np.linalg.norm(w.positions[0] - w.positions[1]) - sep) < 0.02


def _random_run(prof, settings, n=12, steps=30, seed=3):
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    pos = np.stack(np.divmod(np.arange(n), side), axis=1) * (2 * prof.r_body + 0.1)
    events = []
    with BulletWorld(prof, settings=settings) as w:
        w.reset(pos.astype(float), rng.uniform(-np.pi, np.pi, n))
        d = rng.uniform(-np.pi, np.pi, n)
        for _ in range(steps):
            d += rng.normal(0.0, 0.4, n)
            w.step(prof.v_max * np.stack([np.cos(d), np.sin(d)], axis=1))
            events += [(c.t, c.i, c.j) for c in w.contacts()]
        return events, w.positions, w.headings


@pytest.mark.parametrize("prof", PROFILES, ids=lambda pr: pr.name)
def test_proximity_gated_polling_equals_global_polling(prof):
    fast, pos_a, _ = _random_run(prof, BulletSettings(contact_polling="physics", safety_limit=False))
    ref, pos_b, _ = _random_run(prof, BulletSettings(contact_polling="physics-global", safety_limit=False))
    coarse, _, _ = _random_run(prof, BulletSettings(contact_polling="control", safety_limit=False))
    assert len(ref) > 10                      # the scene is crowded enough to test anything
    assert fast == ref
    np.testing.assert_array_equal(pos_a, pos_b)
    assert len(coarse) <= len(ref)


def test_end_of_period_safety_net_sees_a_robot_that_broke_the_candidate_bounds():
    """A robot that jumps (moved by pybullet behind the world's back) is no candidate pair; the
    check after the period sees it travelled too far and runs the global query."""
    prof = ROBOT_PROFILES["turtlebot3-burger"]
    with BulletWorld(prof) as w:
        w.reset(np.array([[0.0, 0.0], [3.0, 0.0]]), np.array([0.0, np.pi]))
        w.step(np.zeros((2, 2)))
        body = int(w._bodies[1])
        com, orn = p.getBasePositionAndOrientation(body, physicsClientId=w.client)
        jump = 3.0 - (2 * prof.r_body + 0.005)
        p.resetBasePositionAndOrientation(body, (com[0] - jump, com[1], com[2]), orn,
                                          physicsClientId=w.client)
        wheel = prof.v_max / prof.wheel_radius
        w.step_wheels(np.array([0.0, wheel]), np.array([0.0, wheel]))   # robot 1 drives into 0
        assert [(c.i, c.j) for c in w.contacts()] == [(0, 1)]
        w.step_wheels(np.array([0.0, wheel]), np.array([0.0, wheel]))   # now a candidate pair
        assert [(c.i, c.j) for c in w.contacts()] == [(0, 1)]
        assert w.contacts()[0].t == pytest.approx(w.time - w.dt + 1 / w.physics_hz)


@pytest.mark.parametrize("prof", PROFILES, ids=lambda pr: pr.name)
def test_safety_limit_keeps_a_crowd_from_touching(prof):
    """The same crowded random run as above, with the world's collision bound (U5) on: no contact."""
    events, pos, _ = _random_run(prof, BulletSettings())
    assert events == []
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2) + np.eye(len(pos)) * 9
    assert d.min() > 2 * prof.r_body


def test_determinism_same_inputs_same_poses():
    prof = ROBOT_PROFILES["turtlebot3-burger"]
    a = _random_run(prof, BulletSettings(), seed=7)
    b = _random_run(prof, BulletSettings(), seed=7)
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[2], b[2])
    assert a[0] == b[0]


def test_reset_twice_in_one_world_is_deterministic():
    prof = ROBOT_PROFILES["paper-sim"]
    out = []
    with BulletWorld(prof) as w:
        for _ in range(2):
            w.reset(np.array([[0.0, 0.0], [0.5, 0.1]]), np.array([0.0, 3.0]))
            for k in range(10):
                w.step(np.array([[1.0, 0.5], [-1.0, 0.2 * k]]))
            out.append((w.positions, w.headings, w.time))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])
    assert out[0][2] == out[1][2] == pytest.approx(1.0)


# ---------------------------------------------------------------- API details
def test_freeze_holds_robots_still():
    prof = ROBOT_PROFILES["turtlebot3-burger"]
    with BulletWorld(prof) as w:
        w.reset(np.array([[0.0, 0.0], [0.0, 1.0]]), np.zeros(2))
        w.freeze(np.array([True, False]))
        for _ in range(10):
            w.step(np.array([[0.2, 0.0], [0.2, 0.0]]))
        assert np.linalg.norm(w.positions[0] - [0, 0]) < 1e-3
        assert w.positions[1, 0] > 0.1
        assert w.frozen.tolist() == [True, False]
        np.testing.assert_array_equal(w.last_commands[0][:1], [0.0])


def test_bad_inputs_and_close():
    prof = ROBOT_PROFILES["turtlebot3-burger"]
    with pytest.raises(InputError):
        BulletWorld(prof, dt=0.105)                     # not a whole number of physics steps
    w = BulletWorld(prof)
    w.reset(np.zeros((2, 2)) + [[0, 0], [1, 0]], np.zeros(2))
    with pytest.raises(InputError):
        w.step(np.zeros((3, 2)))
    with pytest.raises(InputError):
        w.step(np.full((2, 2), np.nan))
    cid = w.client
    w.close()
    # a closed world's DIRECT client is emptied and kept for the next world, or disconnected
    assert p.getConnectionInfo(cid)["isConnected"] == 0 or p.getNumBodies(physicsClientId=cid) == 0
    close_idle_clients()
    assert p.getConnectionInfo(cid)["isConnected"] == 0
    with pytest.raises(RuntimeError):
        w.step(np.zeros((2, 2)))


def test_gui_without_display_is_a_clear_error(monkeypatch):
    import sys
    if not sys.platform.startswith("linux"):
        pytest.skip("DISPLAY check is Linux-only")
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(InputError, match="display"):
        BulletWorld(ROBOT_PROFILES["turtlebot3-burger"], gui=True)


# ---------------------------------------------------------------- GUI (needs an X display)
_GUI_RUN = r"""
import json, time
import numpy as np, pybullet as p
from swarm_bullet.robots import ROBOT_PROFILES
from swarm_bullet.worlds.bullet import BulletWorld

prof = ROBOT_PROFILES["paper-sim"]
pos = np.array([[0.0, 0.0], [0.8, 0.1], [3.0, 2.0]])
head = np.array([0.0, 2.0, -1.0])
cmd = np.array([[1.0, 0.2], [-0.5, 0.3], [0.0, -1.0]])
out = {}
for gui in (True, False):
    with BulletWorld(prof, gui=gui) as w:
        w.reset(pos, head)
        if gui:
            # the GUI thread applies resetDebugVisualizerCamera asynchronously: give it up to 5 s
            for _ in range(250):
                cam = p.getDebugVisualizerCamera(physicsClientId=w.client)
                if abs(cam[9] + 89.0) < 0.5:
                    break
                time.sleep(0.02)
            out["camera"] = {"pitch": cam[9], "distance": cam[10], "target": list(cam[11])}
            out["method"] = p.getConnectionInfo(w.client)["connectionMethod"]
        events = []
        for _ in range(8):
            w.step(cmd)
            events += [[c.t, c.i, c.j] for c in w.contacts()]
        out["gui" if gui else "direct"] = [w.positions.tolist(), w.headings.tolist(), events]
from swarm_bullet.runner import make_world
from swarm_bullet.scenario import load_scenario
with make_world(load_scenario("ral"), gui=True) as w:        # the factory path of the CLI's --gui
    out["factory_method"] = p.getConnectionInfo(w.client)["connectionMethod"]
print("RESULT " + json.dumps(out))
"""


@contextmanager
def _x_display():
    """An X display for a subprocess: our own Xvfb if it is installed, else $DISPLAY."""
    if not sys.platform.startswith("linux"):
        pytest.skip("the GUI test runs on Linux only")
    why = "Xvfb is not installed (Debian: apt-get install xvfb)"
    xvfb = shutil.which("Xvfb")
    if xvfb:
        read_fd, write_fd = os.pipe()
        proc = subprocess.Popen(
            [xvfb, "-displayfd", str(write_fd), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
            pass_fds=(write_fd,), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        os.close(write_fd)
        number = b""
        try:
            while not number.endswith(b"\n") and select.select([read_fd], [], [], 20.0)[0]:
                chunk = os.read(read_fd, 16)      # Xvfb writes its display number once ready
                if not chunk:
                    break
                number += chunk
        finally:
            os.close(read_fd)
        if number.strip().isdigit():
            try:
                yield ":" + number.strip().decode()
            finally:
                proc.terminate()
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
            return
        proc.kill()
        err = proc.communicate()[1].decode(errors="replace").strip().splitlines()
        why = f"Xvfb did not start ({err[-1] if err else 'no display number'})"
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    pytest.skip(f"no X display: DISPLAY is not set and {why}")


def test_gui_world_runs_and_matches_headless():
    """The GUI path (p.GUI): no crash, the camera looks down on the robots, the same poses and
    contacts as a DIRECT world."""
    with _x_display() as display:
        env = dict(os.environ, DISPLAY=display)
        run = subprocess.run([sys.executable, "-c", _GUI_RUN], env=env, capture_output=True,
                             text=True, timeout=300)
    lines = [ln for ln in run.stdout.splitlines() if ln.startswith("RESULT ")]
    assert run.returncode == 0 and lines, (display, run.returncode, run.stdout[-2000:], run.stderr[-2000:])
    out = json.loads(lines[-1][len("RESULT "):])
    assert out["method"] == p.GUI and out["factory_method"] == p.GUI
    assert out["gui"] == out["direct"]                     # positions, headings, contacts
    cam = out["camera"]
    assert cam["pitch"] == pytest.approx(-89.0, abs=0.5)
    np.testing.assert_allclose(cam["target"][:2], [1.5, 1.0], atol=1e-3)   # the box's centre
    assert 1.0 < cam["distance"] < 5.0                    # the 3.6 m x 2.6 m box, not the default


@pytest.mark.parametrize("options, key", [
    ({"physics_hz": 0.0}, "bullet.physics_hz"),
    ({"physics_hz": 20_000.0}, "bullet.physics_hz"),        # 2000 steps per 0.1 s period: over budget
    ({"solver_iterations": 0}, "bullet.solver_iterations"),
    ({"solver_batch": 0}, "bullet.solver_batch"),
    ({"island_size": -1}, "bullet.island_size"),
    ({"contact_polling": "sometimes"}, "bullet.contact_polling"),
    ({"wheel_torque": -1.0}, "bullet.wheel_torque"),
    ({"contact_breaking_threshold": 5.0}, "bullet.contact_breaking_threshold"),
    ({"solver_iteratons": 5}, "solver_iterations"),          # misspelt: did you mean
    ({"island_size": 1.5}, "bullet.island_size"),
    ({"robots_per_client": -1}, "bullet.robots_per_client"),
    ({"robots_per_client": 2.5}, "bullet.robots_per_client"),
    ({"handover_margin": -0.1}, "bullet.handover_margin"),
    ({"handover_margin": float("nan")}, "bullet.handover_margin"),
])
def test_out_of_range_options_name_their_key(options, key):
    with pytest.raises(InputError, match=key.replace(".", r"\.")):
        BulletWorld(ROBOT_PROFILES["turtlebot3-burger"], dt=0.1, **options)


def test_physics_steps_per_period_budget_is_the_shared_limit(monkeypatch):
    monkeypatch.setenv("SWARM_BULLET_MAX_PHYSICS_STEPS_PER_PERIOD", "5")
    with pytest.raises(InputError, match="max_physics_steps_per_period"):
        BulletWorld(ROBOT_PROFILES["turtlebot3-burger"], dt=0.1, physics_hz=100.0)
    with BulletWorld(ROBOT_PROFILES["turtlebot3-burger"], dt=0.1, physics_hz=50.0) as w:
        assert w.substeps == 5


def test_world_declares_its_capabilities():
    assert BulletWorld.senses_contacts and BulletWorld.can_freeze and BulletWorld.has_gui


@pytest.mark.parametrize("prof", PROFILES, ids=lambda pr: pr.name)
def test_island_anchors_leave_tracking_and_sensing_alone(prof):
    """The anchors change the solver's islands (and so its row order), not what a robot feels:
    two robots far apart track an arc the same with and without them, and nothing is sensed."""
    r, b = prof.wheel_radius, prof.wheel_separation
    v = 0.45 * prof.v_max
    om = v / (4 * prof.r_body)
    wl, wr = (v - om * b / 2) / r, (v + om * b / 2) / r
    achieved = []
    for size in (1024, 0):
        with BulletWorld(prof, island_size=size) as w:
            w.reset(np.array([[0.0, 0.0], [20.0, 0.0]]), np.zeros(2))
            samples = []
            for k in range(25):
                w.step_wheels(wl, wr)
                assert w.contacts() == []
                if k >= 10:
                    samples.append(np.concatenate(w.body_velocities()))
            achieved.append(np.mean(samples, axis=0))
    np.testing.assert_allclose(achieved[0], achieved[1], rtol=2e-3, atol=1e-4)
