"""The R -> A -> L demo (scenarios/ral.toml, bullet world) with a user's own robot description.

    python benchmarks/official_ral.py ws/src/turtlebot3/turtlebot3_description/urdf/turtlebot3_waffle_pi.urdf
    python benchmarks/official_ral.py ROBOT.urdf [ROBOT2.urdf.xacro ...] --builtin --seeds 10
    python benchmarks/official_ral.py ROBOT.urdf --r-avoid preset      # the preset's r_avoid (0.5 m)
    python benchmarks/official_ral.py ROBOT.urdf --param capture_gain=0      # any controller parameter
    python benchmarks/official_ral.py --quick                          # a description written here, 1 seed

ROBOT is a .urdf or .urdf.xacro file (as a scenario's [robot] urdf, with --xacro-arg and
--package-dir) or a built-in profile name; --builtin adds every built-in TurtleBot3 profile.
Per robot: the derived geometry, `robot check` tracking, then the demo over seeds S..S+N-1
(`--first-seed S`, default 0; `--seeds N`), and per
stage the largest M2 over the seeds, how many seeds converged in under 40 s, the robot-robot
contacts and the smallest pair distance against 2 r_body. Goal: every stage of every seed under
40 s, 0 contacts, min distance > 2 r_body.

`--r-avoid auto` (default) runs the avoidance range `swarm_bullet.robots.avoidance_range` gives for
the robot (raised past 2 r_body for a large body, capped at the spacing); `preset` runs the
preset's r_avoid; a number runs that value. The last line is JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ros_package import make_package  # benchmarks/ros_package.py
from swarm_bullet.controllers import CONTROLLERS
from swarm_bullet.robot_cli import check_tracking, load_robot
from swarm_bullet.robots import ROBOT_PROFILES, avoidance_range
from swarm_bullet.runner import run_scenario
from swarm_bullet.scenario import parse_scenario, resolve_scenario_path

GOAL_S = 40.0
TURTLEBOTS = ("turtlebot3-burger", "turtlebot3-waffle-pi")


def write_description(folder: Path) -> Path:
    """A ROS-style package with a Waffle-sized robot (an off-centre box, two rear skids, wheels as
    cylinders, a package:// STL visual, links without <inertial>); returns its URDF."""
    import trimesh

    pkg = make_package(folder, "quick_description")
    trimesh.creation.box((260.0, 260.0, 90.0)).export(pkg / "meshes" / "body.stl")
    inertia = '<inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="2e-5"/>'
    parts = []
    for side, y in (("left", 0.14), ("right", -0.14)):
        parts.append(f"""
  <joint name="wheel_{side}_joint" type="continuous"><parent link="base_link"/><child link="wheel_{side}_link"/>
    <origin xyz="0 {y} 0.023" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/></joint>
  <link name="wheel_{side}_link">
    <collision><geometry><cylinder radius="0.033" length="0.018"/></geometry></collision>
    <inertial><mass value="0.03"/>{inertia}</inertial></link>""")
    for side, y in (("left", 0.06), ("right", -0.06)):
        parts.append(f"""
  <joint name="skid_{side}_joint" type="fixed"><parent link="base_link"/><child link="skid_{side}_link"/>
    <origin xyz="-0.17 {y} -0.004"/></joint>
  <link name="skid_{side}_link"><collision><geometry><box size="0.03 0.02 0.009"/></geometry></collision>
    <inertial><mass value="0.005"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>""")
    text = f"""<?xml version="1.0"?>
<robot name="quick_waffle">
  <link name="base_footprint"/>
  <joint name="base_joint" type="fixed"><parent link="base_footprint"/><child link="base_link"/>
    <origin xyz="0 0 0.01"/></joint>
  <link name="base_link">
    <visual><origin xyz="-0.06 0 0.045"/>
      <geometry><mesh filename="package://quick_description/meshes/body.stl" scale="0.001 0.001 0.001"/></geometry>
    </visual>
    <collision><origin xyz="-0.06 0 0.045"/><geometry><box size="0.26 0.26 0.09"/></geometry></collision>
    <inertial><mass value="1.4"/><inertia ixx="0.009" ixy="0" ixz="0" iyy="0.009" iyz="0" izz="0.015"/></inertial>
  </link>{"".join(parts)}
  <joint name="imu_joint" type="fixed"><parent link="base_link"/><child link="imu_link"/>
    <origin xyz="0 0 0.07"/></joint>
  <link name="imu_link"/>
</robot>
"""
    path = pkg / "urdf" / "quick_waffle.urdf"
    path.write_text(text)
    return path


def param_value(text: str):
    """A --param value: a number, true/false, or the string itself."""
    if text in ("true", "false"):
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text


def demo_scenario(robot, seed: int, r_avoid: str, timeout: float | None, stages: int | None,
                  profile, extra: dict) -> tuple:
    """The shipped ral.toml with this robot (a profile name or a [robot] table) and seed; returns
    (scenario, the r_avoid it runs)."""
    data = tomllib.loads(resolve_scenario_path("ral").read_text(encoding="utf-8"))
    data["seed"] = seed
    data["robot"] = robot
    if stages is not None:
        data["stages"] = data["stages"][:stages]
    if timeout is not None:
        for st in data["stages"]:
            st["timeout"] = timeout
    preset = CONTROLLERS[data["controller"]].presets[data["preset"]]
    spacings = [st["spacing"] for st in data["stages"]]
    if r_avoid == "auto":
        value = avoidance_range(preset.r_avoid, profile.r_body, spacings)
    elif r_avoid == "preset":
        value = preset.r_avoid
    else:
        value = float(r_avoid)
    data["params"] = {**data.get("params", {}), **extra, "r_avoid": value}
    return parse_scenario(data, src=str(ROOT / "scenarios" / "ral.toml")), value


def run_robot(label: str, robot, profile, args) -> dict:
    """Tracking, then the demo over the seeds, for one robot; prints and returns its row."""
    tracking = max(r["error"] for r in check_tracking(profile))
    desc = profile.describe()
    print(f"== {label}: r_body {profile.r_body:.4f} m, wheels r {profile.wheel_radius:.4f} m sep "
          f"{profile.wheel_separation:.4f} m, mass {profile.mass:.3f} kg, v_max {profile.v_max:.3f} m/s, "
          f"omega_max {profile.omega_max:.2f} rad/s; robot check: worst tracking error {100 * tracking:.1f}%",
          flush=True)
    per_seed, r_avoid_used, named, r_avoid_in_summary = [], None, None, None
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        sc, r_avoid_used = demo_scenario(robot, seed, args.r_avoid, args.timeout, args.stages, profile,
                                         args.extra)
        summary, _ = run_scenario(sc, progress=False)
        named = summary["robot_profile"]
        r_avoid_in_summary = summary["params"].get("r_avoid")
        stages = summary["stages"]
        per_seed.append(stages)
        m2 = " ".join("  -  " if s["convergence_time_s"] is None else f"{s['convergence_time_s']:5.1f}"
                      for s in stages)
        print(f"  seed {seed}: M2 {m2} s  contacts {[s['robot_contacts'] for s in stages]}  min distance "
              f"{min(s['min_pair_distance_m'] for s in stages):.3f} m", flush=True)
    n_stages = len(per_seed[0])
    table = []
    for k in range(n_stages):
        times = [seed[k]["convergence_time_s"] for seed in per_seed]
        ok = sum(t is not None and t < GOAL_S for t in times)
        done = [t for t in times if t is not None]
        table.append({
            "shape": per_seed[0][k]["shape"],
            "max_m2_s": max(done) if len(done) == len(times) else None,
            "under_goal": ok,
            "contacts": sum(seed[k]["robot_contacts"] or 0 for seed in per_seed),
            "min_pair_distance_m": min(seed[k]["min_pair_distance_m"] for seed in per_seed),
        })
    for row in table:
        mx = "not all converged" if row["max_m2_s"] is None else f"{row['max_m2_s']:.1f} s"
        print(f"  stage {row['shape']}: max M2 {mx}; under {GOAL_S:.0f} s {row['under_goal']}/{args.seeds}; "
              f"contacts {row['contacts']}; min distance {row['min_pair_distance_m']:.3f} m "
              f"(2 r_body {2 * profile.r_body:.3f} m)")
    met = all(r["under_goal"] == args.seeds and r["contacts"] == 0
              and r["min_pair_distance_m"] > 2 * profile.r_body for r in table)
    print(f"  r_avoid {r_avoid_used:.3f} m; goal {'met' if met else 'MISSED'}", flush=True)
    return {"robot": label, "urdf": desc["urdf"], "r_body_m": desc["r_body_m"], "r_avoid_m": r_avoid_used,
            "tracking_error": round(tracking, 4), "stages": table, "goal_met": met,
            "summary_robot": named, "summary_r_avoid_m": r_avoid_in_summary}


def make_parser() -> argparse.ArgumentParser:
    """The command line (tests/test_doc_commands.py parses the documented commands with it)."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("robots", nargs="*", help="a .urdf/.urdf.xacro file or a built-in profile name")
    ap.add_argument("--builtin", action="store_true", help="also run the built-in TurtleBot3 profiles")
    ap.add_argument("--xacro-arg", action="append", metavar="NAME=VALUE", help="for every file given")
    ap.add_argument("--package-dir", action="append", metavar="DIR", help="where package://NAME/ is looked up first")
    ap.add_argument("--seeds", type=int, default=10, help="how many seeds")
    ap.add_argument("--first-seed", type=int, default=0, help="the first seed (default 0)")
    ap.add_argument("--r-avoid", default="auto", help="auto (default), preset, or a value in m")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="a controller parameter for every run (a number, true/false or a string)")
    ap.add_argument("--quick", action="store_true", help="a description written here, one seed, one 5 s stage")
    return ap


def main(argv=None) -> int:
    ap = make_parser()
    args = ap.parse_args(argv)
    args.timeout = args.stages = None
    args.extra = {}
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep or not name:
            ap.error(f"--param must be NAME=VALUE, got {item!r}")
        args.extra[name] = param_value(value)
    with tempfile.TemporaryDirectory(prefix="official_ral-") as tmp:
        specs = list(args.robots)
        if args.quick:
            os.environ.setdefault("SWARM_BULLET_CACHE", str(Path(tmp) / "cache"))
            specs = [str(write_description(Path(tmp) / "ws"))]
            args.seeds, args.timeout, args.stages = 1, 5.0, 1
        if args.builtin:
            specs += [name for name in TURTLEBOTS if name not in specs]
        if not specs:
            ap.error("give a robot description (or --builtin, or --quick)")
        rows = []
        for spec in specs:
            profile = load_robot(spec, args.xacro_arg, args.package_dir) if spec not in ROBOT_PROFILES \
                else ROBOT_PROFILES[spec]
            if spec in ROBOT_PROFILES:
                robot = spec
            else:
                robot = {"urdf": str(Path(spec).resolve())}
                if args.xacro_arg:
                    robot["xacro_args"] = dict(item.partition("=")[::2] for item in args.xacro_arg)
                if args.package_dir:
                    robot["package_dirs"] = [str(Path(d).resolve()) for d in args.package_dir]
            rows.append(run_robot(Path(spec).name if spec not in ROBOT_PROFILES else spec, robot, profile, args))
    print(json.dumps({"benchmark": "official_ral", "seeds": args.seeds, "first_seed": args.first_seed, "r_avoid": args.r_avoid,
                      "params": args.extra, "robots": rows}))
    return 0


if __name__ == "__main__":
    from pool import run_main
    run_main(main)
