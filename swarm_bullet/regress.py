"""Golden physics regression suite: small bullet-world scenarios with stored reference results.

A change to the bullet world, a robot description or pybullet itself shows up here as a reviewable
diff of numbers. Each scenario produces a flat dict of named quantities; the references live in
``tests/golden/<scenario>.json`` and are compared quantity by quantity within the tolerances below.

    python -m swarm_bullet.regress              # run all, print what moved; exit 1 if anything did
    python -m swarm_bullet.regress --update     # rewrite the references, print what moved
    python -m swarm_bullet.regress --only head-on-pair,crowded-start

Scenarios:

- ``ral``: R -> A -> L, 10 TurtleBot3-like robots (the shipped ral scenario): M2 per stage,
  contacts, final poses.
- ``head-on-pair``: two robots driven at each other by wheel speeds, U5 off: contact events, poses.
- ``crowded-start``: 9 robots 2 cm apart on a grid, seeded random commands, U5 on: contact events,
  poses.
- ``drive-<profile>``: each robot profile driving straight, turning in place and on an arc, by
  wheel speeds: tracking errors (achieved / commanded - 1) and final poses.
- ``frozen-pushed``: a frozen robot pushed by another, U5 off: how far it moved, contacts, poses.
- ``border-head-on``: two paper-sim robots in pybullet clients of their own, driven at each other
  so that they meet on the border between their regions: contact events, poses.

Tolerances (the same for every scenario): positions 5 mm, headings 0.01 rad, M2 0.25 s,
tracking errors 0.005 (half a percentage point), contact events as (pair, control period) exactly
and their first-contact time within 0.02 s. The world is deterministic, so on one machine and
pybullet version a run reproduces its reference exactly; the tolerances absorb floating-point
differences between builds.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).resolve().parents[1] / "tests" / "golden"

TOLERANCE = {"pos": 5e-3, "heading": 1e-2, "m2": 0.25, "err": 5e-3, "t": 0.02}


def _kind(key: str) -> str:
    """Which tolerance a quantity uses, from its name."""
    last = key.rsplit(".", 1)[-1]
    if last in ("x", "y") or last.endswith("_m"):
        return "pos"
    if last == "heading":
        return "heading"
    if last.startswith("m2"):
        return "m2"
    if last.endswith("_err"):
        return "err"
    if last == "t":
        return "t"
    return "exact"


def _poses(world, prefix: str = "pose") -> dict:
    out = {}
    for i, (xy, h) in enumerate(zip(world.positions, world.headings)):
        out[f"{prefix}.{i}.x"] = round(float(xy[0]), 6)
        out[f"{prefix}.{i}.y"] = round(float(xy[1]), 6)
        out[f"{prefix}.{i}.heading"] = round(float(h), 6)
    return out


def _contact_events(events) -> dict:
    """Contact events as (pair, control period) counts plus the first time each pair touched."""
    out: dict = {"contacts.count": len(events)}
    first: dict = {}
    for period, c in events:
        out[f"contacts.{c.i}-{c.j}.period.{period}"] = 1
        first.setdefault((c.i, c.j), c.t)
    for (i, j), t in first.items():
        out[f"contacts.{i}-{j}.first.t"] = round(float(t), 6)
    return out


def _world(profile_name: str, **options):
    from .robots import robot_profile
    from .worlds.bullet import BulletWorld

    return BulletWorld(robot_profile(profile_name), dt=0.1, **options)


def scenario_ral() -> dict:
    from .runner import run_scenario
    from .scenario import load_scenario

    sc = replace(load_scenario("ral", seed=0), record_every=1e9)
    summary, rec = run_scenario(sc, progress=False)
    out: dict = {}
    for k, st in enumerate(summary["stages"]):
        out[f"stage.{k}.converged"] = st["converged"]
        out[f"stage.{k}.m2"] = st["convergence_time_s"]
        out[f"stage.{k}.contacts"] = st["robot_contacts"]
    final = np.asarray(rec.positions[-1])
    for i, xy in enumerate(final):
        out[f"pose.{i}.x"] = round(float(xy[0]), 6)
        out[f"pose.{i}.y"] = round(float(xy[1]), 6)
    return out


def scenario_head_on_pair() -> dict:
    from .robots import robot_profile

    prof = robot_profile("turtlebot3-burger")
    x = prof.r_body + 0.15
    w_speed = prof.v_max / prof.wheel_radius
    events = []
    with _world(prof.name, safety_limit=False) as w:
        w.reset(np.array([[-x, 0.0], [x, 0.0]]), np.array([0.0, math.pi]))
        for k in range(20):
            w.step_wheels(w_speed, w_speed)
            events += [(k, c) for c in w.contacts()]
        return {**_contact_events(events), **_poses(w)}


def scenario_crowded_start() -> dict:
    from .robots import robot_profile

    prof = robot_profile("turtlebot3-burger")
    side = 3
    pitch = 2 * prof.r_body + 0.02
    ij = np.stack(np.divmod(np.arange(side * side), side), axis=1).astype(float)
    rng = np.random.default_rng(5)
    events = []
    with _world(prof.name) as w:
        w.reset((ij - 1.0) * pitch, rng.uniform(-math.pi, math.pi, side * side))
        for k in range(30):
            ang = rng.uniform(-math.pi, math.pi, side * side)
            f = prof.v_max * np.stack([np.cos(ang), np.sin(ang)], axis=1)
            w.step(f)
            events += [(k, c) for c in w.contacts()]
        return {**_contact_events(events), **_poses(w)}


def _drive(profile_name: str) -> dict:
    from .robots import robot_profile

    prof = robot_profile(profile_name)
    r, b = prof.wheel_radius, prof.wheel_separation
    v0, om0 = 0.9 * prof.v_max, 0.5 * prof.omega_max
    cases = {"straight": (v0, 0.0), "turn": (0.0, om0), "arc": (0.5 * v0, 0.5 * v0 / (4 * prof.r_body))}
    out: dict = {}
    for name, (v, om) in cases.items():
        with _world(profile_name) as w:
            w.reset(np.zeros((1, 2)), np.zeros(1))
            wl, wr = (v - om * b / 2) / r, (v + om * b / 2) / r
            vs, oms = [], []
            for k in range(30):
                w.step_wheels(wl, wr)
                if k >= 10:                       # 1 s to reach steady state
                    a, o = w.body_velocities()
                    vs.append(a[0])
                    oms.append(o[0])
            va, oa = float(np.mean(vs)), float(np.mean(oms))
            out[f"{name}.v_err"] = round((va - v) / v if v else va / prof.v_max, 6)
            out[f"{name}.omega_err"] = round((oa - om) / om if om else oa / prof.omega_max, 6)
            out.update(_poses(w, f"{name}.pose"))
    return out


def scenario_frozen_pushed() -> dict:
    from .robots import robot_profile

    prof = robot_profile("turtlebot3-burger")
    w_speed = prof.v_max / prof.wheel_radius
    events = []
    with _world(prof.name, safety_limit=False) as w:
        w.reset(np.array([[0.0, 0.0], [-(2 * prof.r_body + 0.1), 0.0]]), np.zeros(2))
        w.freeze(np.array([True, False]))
        start = w.positions[0].copy()
        for k in range(30):
            w.step_wheels(np.array([0.0, w_speed]), np.array([0.0, w_speed]))
            events += [(k, c) for c in w.contacts()]
        pushed = float(np.linalg.norm(w.positions[0] - start))
        return {"frozen.pushed_m": round(pushed, 6), **_contact_events(events), **_poses(w)}


def scenario_border_head_on() -> dict:
    """Two paper-sim robots in pybullet clients of their own (robots_per_client = 1), driven at
    each other by wheel speeds, U5 off: they meet on the border between the two regions, so their
    contact is seen and felt through the ghosts (worlds/bullet_regions.py)."""
    from .robots import robot_profile

    prof = robot_profile("paper-sim")
    w_speed = 0.5 * prof.v_max / prof.wheel_radius
    events = []
    with _world(prof.name, safety_limit=False, robots_per_client=1) as w:
        w.reset(np.array([[0.0, -0.6], [0.0, 0.6]]), np.array([math.pi / 2, -math.pi / 2]))
        clients = len(set(w._owner.tolist()))
        for k in range(15):
            w.step_wheels(w_speed, w_speed)
            events += [(k, c) for c in w.contacts()]
        return {"clients": clients, **_contact_events(events), **_poses(w)}


SCENARIOS: dict[str, Callable[[], dict]] = {
    "ral": scenario_ral,
    "head-on-pair": scenario_head_on_pair,
    "crowded-start": scenario_crowded_start,
    "drive-turtlebot3-burger": lambda: _drive("turtlebot3-burger"),
    "drive-paper-sim": lambda: _drive("paper-sim"),
    "frozen-pushed": scenario_frozen_pushed,
    "border-head-on": scenario_border_head_on,
}


def compare(reference: dict, result: dict) -> list[tuple[str, object, object, str]]:
    """Quantities that moved: (key, reference, now, why), within the module's tolerances."""
    moved = []
    for key in sorted(set(reference) | set(result)):
        if key not in result:
            moved.append((key, reference[key], None, "gone"))
            continue
        if key not in reference:
            moved.append((key, None, result[key], "new"))
            continue
        a, b = reference[key], result[key]
        kind = _kind(key)
        if kind == "exact" or a is None or b is None or isinstance(a, bool) or isinstance(b, bool):
            if a != b:
                moved.append((key, a, b, "changed"))
            continue
        if kind == "heading":
            diff = abs((b - a + math.pi) % (2 * math.pi) - math.pi)
        else:
            diff = abs(b - a)
        if diff > TOLERANCE[kind]:
            moved.append((key, a, b, f"|diff| {diff:.3g} > {TOLERANCE[kind]:g}"))
    return moved


def run(names: list[str] | None = None, golden: Path = GOLDEN, update: bool = False,
        out=sys.stdout) -> int:
    """Run the scenarios; print what moved against the references; rewrite them if `update`.
    Returns the number of scenarios that moved (0: all within tolerance)."""
    names = names or list(SCENARIOS)
    moved_scenarios = 0
    for name in names:
        result = SCENARIOS[name]()
        path = Path(golden) / f"{name}.json"
        reference = json.loads(path.read_text()) if path.is_file() else {}
        moved = compare(reference, result)
        status = "ok" if not moved else ("updated" if update else "MOVED")
        print(f"{name}: {len(result)} quantities, {len(moved)} moved: {status}", file=out)
        for key, a, b, why in moved:
            print(f"  {key}: {a} -> {b} ({why})", file=out)
        if moved:
            moved_scenarios += 1
        if update and (moved or not path.is_file()):
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    return moved_scenarios


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m swarm_bullet.regress", description=__doc__.splitlines()[0])
    ap.add_argument("--update", action="store_true", help="rewrite the references (prints what moved)")
    ap.add_argument("--only", default="", help="comma list of scenarios: " + ", ".join(SCENARIOS))
    ap.add_argument("--golden", default=str(GOLDEN), help="folder of the reference files")
    args = ap.parse_args(argv)
    names = [s for s in args.only.split(",") if s] or None
    for s in names or []:
        if s not in SCENARIOS:
            print(f"error: --only: unknown scenario {s!r}; known: {', '.join(SCENARIOS)}", file=sys.stderr)
            return 2
    moved = run(names, Path(args.golden), update=args.update)
    return 0 if args.update or moved == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
