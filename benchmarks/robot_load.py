"""How long loading a robot takes: deriving it from its file once, then each robot in the world.

Robots: the built-in turtlebot3-burger and turtlebot3-waffle-pi, and a robot derived from a
ROS-style description written here (a package with package.xml, xacro with a namespace
argument, package:// STL meshes for the visuals, links without <inertial>).

Figures:
- derive_ms: `load_description` (xacro, package look-up, parsing, deriving, the resolved copy and
  pybullet's load check), uncached, once per robot file;
- per_robot_ms: BulletWorld.reset with n robots, headless, divided by n (the goal: < 10 ms);
- visual_copy_ms: loadURDF of the copy with visual shapes, parsed (what --gui loads), per robot:
  what the headless copy (no visual shapes at all) saves.

    python benchmarks/robot_load.py [--quick] [--n 50] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ros_package import make_package  # benchmarks/ros_package.py
from swarm_bullet.robots import ROBOT_PROFILES, RobotTable, profile_from_table


def write_description(folder: Path) -> Path:
    """A ROS-style package folder/src/bench_description; returns its xacro file."""
    import trimesh

    pkg = make_package(folder, "bench_description")
    # visual meshes of a realistic size (tens of thousands of faces)
    trimesh.creation.icosphere(subdivisions=6, radius=100.0).export(pkg / "meshes" / "shell.stl")
    trimesh.creation.cylinder(33.0, 18.0, sections=2000).export(pkg / "meshes" / "tire.stl")
    wheels = "".join(f"""
  <joint name="${{ns}}wheel_{side}_joint" type="continuous">
    <parent link="${{ns}}base_link"/><child link="${{ns}}wheel_{side}_link"/>
    <origin xyz="0 {y} 0.023" rpy="-1.57 0 0"/><axis xyz="0 0 1"/></joint>
  <link name="${{ns}}wheel_{side}_link">
    <visual><geometry><mesh filename="package://bench_description/meshes/tire.stl" scale="0.001 0.001 0.001"/></geometry></visual>
    <collision><geometry><cylinder radius="0.033" length="0.018"/></geometry></collision>
    <inertial><mass value="0.03"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="2e-5"/></inertial>
  </link>""" for side, y in (("left", 0.08), ("right", -0.08)))
    text = f"""<?xml version="1.0"?>
<robot name="bench" xmlns:xacro="http://ros.org/wiki/xacro">
  <xacro:arg name="namespace" default=""/><xacro:property name="ns" value="$(arg namespace)"/>
  <link name="${{ns}}base_footprint"/>
  <joint name="${{ns}}base_joint" type="fixed"><parent link="${{ns}}base_footprint"/><child link="${{ns}}base_link"/>
    <origin xyz="0 0 0.01"/></joint>
  <link name="${{ns}}base_link">
    <visual><origin xyz="-0.032 0 0.07"/>
      <geometry><mesh filename="package://bench_description/meshes/shell.stl" scale="0.0007 0.0007 0.0007"/></geometry></visual>
    <collision><origin xyz="-0.032 0 0.07"/><geometry><box size="0.14 0.14 0.143"/></geometry></collision>
    <inertial><origin xyz="-0.02 0 0.04"/><mass value="0.9"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial>
  </link>{wheels}
  <joint name="${{ns}}caster_joint" type="fixed"><parent link="${{ns}}base_link"/><child link="${{ns}}caster_link"/>
    <origin xyz="-0.081 0 0"/></joint>
  <link name="${{ns}}caster_link"><collision><geometry><sphere radius="0.01"/></geometry></collision></link>
  <joint name="${{ns}}imu_joint" type="fixed"><parent link="${{ns}}base_link"/><child link="${{ns}}imu_link"/>
    <origin xyz="0 0 0.07"/></joint>
  <link name="${{ns}}imu_link"/>
</robot>
"""
    path = pkg / "urdf" / "bench.urdf.xacro"
    path.write_text(text)
    return path


def per_robot_ms(profile, n: int, repeats: int) -> float:
    """Best of `repeats` BulletWorld.reset(n robots) wall times (headless), per robot (ms)."""
    from swarm_bullet.worlds.bullet import BulletWorld

    side = int(np.ceil(np.sqrt(n)))
    pos = np.stack(np.divmod(np.arange(n), side), axis=1) * 1.0
    best = np.inf
    with BulletWorld(profile) as world:
        for _ in range(repeats):
            t = time.perf_counter()
            world.reset(pos.astype(float), np.zeros(n))
            best = min(best, time.perf_counter() - t)
    return 1e3 * best / n


def visual_load_ms(path: Path, n: int) -> float:
    """loadURDF of a copy with its visual shapes parsed (DIRECT, what the GUI copy costs), per robot."""
    from swarm_bullet.worlds.bullet import p
    from swarm_bullet.worlds.bullet_engine import quiet_stdout

    cid = p.connect(p.DIRECT)
    try:
        flags = p.URDF_USE_IMPLICIT_CYLINDER | p.URDF_USE_INERTIA_FROM_FILE | p.URDF_MERGE_FIXED_LINKS
        t = time.perf_counter()
        with quiet_stdout():
            for k in range(n):
                p.loadURDF(str(path), basePosition=(float(k), 0.0, 0.0), flags=flags, physicsClientId=cid)
        return 1e3 * (time.perf_counter() - t) / n
    finally:
        p.disconnect(cid)


def make_parser() -> argparse.ArgumentParser:
    """The command line (tests/test_doc_commands.py parses the documented commands with it)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few robots, one repeat (seconds)")
    ap.add_argument("--n", type=int, default=50, help="robots per world reset")
    ap.add_argument("--repeats", type=int, default=3)
    return ap


def main(argv=None) -> dict:
    ap = make_parser()
    args = ap.parse_args(argv)
    n, repeats = (5, 1) if args.quick else (args.n, args.repeats)
    with tempfile.TemporaryDirectory(prefix="robot_load-") as tmp:
        os.environ["SWARM_BULLET_CACHE"] = str(Path(tmp) / "cache")
        urdf = write_description(Path(tmp) / "ws")
        from swarm_bullet.robot_description import _cached_description

        t = time.perf_counter()
        derived = profile_from_table(RobotTable(urdf=str(urdf), xacro_args={"namespace": "tb_"}), Path(tmp))
        derive_ms = 1e3 * (time.perf_counter() - t)
        _cached_description.cache_clear()
        t = time.perf_counter()
        profile_from_table(RobotTable(urdf=str(urdf), xacro_args={"namespace": "tb_"}), Path(tmp))
        derive_again_ms = 1e3 * (time.perf_counter() - t)
        rows = {}
        for name, profile in (("turtlebot3-burger", ROBOT_PROFILES["turtlebot3-burger"]),
                              ("turtlebot3-waffle-pi", ROBOT_PROFILES["turtlebot3-waffle-pi"]),
                              ("derived", derived)):
            rows[name] = {"per_robot_ms": round(per_robot_ms(profile, n, repeats), 3)}
        rows["derived"]["visual_copy_ms"] = round(visual_load_ms(derived.urdf_path(gui=True), n), 3)
    for name, row in rows.items():
        print(f"{name:<22} " + "  ".join(f"{k} {v:.2f}" for k, v in row.items()))
    print(f"derive (first, with imports) {derive_ms:.1f} ms; derive (uncached) {derive_again_ms:.1f} ms")
    result = {"n": n, "repeats": repeats, "derive_first_ms": round(derive_ms, 1),
              "derive_ms": round(derive_again_ms, 1), "robots": rows,
              "goal_per_robot_ms": 10.0,
              "goal_met": all(r["per_robot_ms"] < 10.0 for r in rows.values())}
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    from pool import run_main
    run_main(main)
