"""``swarm-bullet robot show ROBOT`` and ``swarm-bullet robot check ROBOT``.

ROBOT is a built-in profile name, a URDF (.urdf or .urdf.xacro) file, or a scenario .toml file
(its ``robot``). `show` prints the geometry and limits derived from the file and draws the
collision footprint seen from above, with the r_body circle and the wheels. `check` loads the
robot in the bullet world, drives it 1 s straight at v_max and 1 s turning in place at
omega_max, prints commanded against achieved speeds (means over the last half of each second)
and exits 1 when one is off by more than 10%: the test to run before trusting a robot file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .errors import InputError
from .outputs import out_argument
from .robots import (
    ROBOT_PROFILES,
    RobotProfile,
    RobotTable,
    parse_robot,
    profile_from_table,
)

CHECK_TOLERANCE = 0.10        # robot check fails beyond this relative tracking error
_PHASE_STEPS = 10             # control periods of 0.1 s per phase (1 s)


def load_robot(spec: str, xacro_args: list[str] | None = None, package_dirs: list[str] | None = None,
               wheel_joints: list[str] | None = None) -> RobotProfile:
    """The profile ROBOT names: a built-in name, a URDF file, or a scenario file's robot."""
    extra = bool(xacro_args or package_dirs or wheel_joints)
    if spec in ROBOT_PROFILES:
        if extra:
            raise InputError(f"--xacro-arg, --package-dir and --wheel-joints apply to a URDF file, not to the "
                             f"built-in profile {spec!r}")
        return ROBOT_PROFILES[spec]
    path = Path(spec)
    if path.suffix == ".toml":
        from .scenario import read_toml

        resolved, data = read_toml(path)
        return parse_robot(data.get("robot", "paper-sim"), str(resolved))
    if not spec.endswith((".urdf", ".xacro")):
        raise InputError(f"robot {spec!r}: expected a profile name ({', '.join(sorted(ROBOT_PROFILES))}), a "
                         ".urdf or .urdf.xacro file, or a scenario .toml file")
    args = {}
    for item in xacro_args or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise InputError(f"--xacro-arg must be NAME=VALUE, got {item!r}")
        args[key] = value
    table = RobotTable(urdf=str(path.resolve()), xacro_args=args, package_dirs=list(package_dirs or []),
                       wheel_joints=list(wheel_joints) if wheel_joints else None)
    return profile_from_table(table, Path.cwd())


def robot_entry(spec: str) -> str | dict:
    """A scenario's `robot` for a ROBOT argument: a built-in profile name as it is, a .urdf or .urdf.xacro
    file as a [robot] table with its absolute path (so it does not depend on the scenario's folder)."""
    if spec in ROBOT_PROFILES:
        return spec
    if not spec.endswith((".urdf", ".xacro")):
        raise InputError(f"robot {spec!r}: expected a profile name ({', '.join(sorted(ROBOT_PROFILES))}) or a "
                         ".urdf or .urdf.xacro file")
    path = Path(spec).expanduser().resolve()
    if not path.is_file():
        raise InputError(f"robot {spec!r}: no such file ({path})")
    return {"urdf": str(path)}


def description_of(profile: RobotProfile):
    """The derived description of a profile (built-in profiles: derived from their shipped file)."""
    from .robot_description import load_description

    if profile.description is not None:
        return profile.description
    return load_description(profile.urdf_path(), wheel_joints=profile.wheel_joints, verbose=False)


def _tidy(x: float) -> float:
    """x to 6 decimals, without a sign on zero (-6.9e-18 prints as 0.0000, not -0.0000)."""
    return round(x, 6) + 0.0


def show_text(profile: RobotProfile) -> str:
    desc = description_of(profile)
    cx, cy, ground = _tidy(desc.axle_centre[0]), _tidy(desc.axle_centre[1]), _tidy(desc.contact_height)
    rows = [
        f"robot {profile.name}: {desc.source}",
        f"  wheel joints      {profile.wheel_joints[0]} (left), {profile.wheel_joints[1]} (right)",
        f"  wheel radius      {profile.wheel_radius:.4f} m   (file: {desc.wheel_radius:.4f} m)",
        f"  wheel separation  {profile.wheel_separation:.4f} m   (file: {desc.wheel_separation:.4f} m)",
        (f"  r_body            {profile.r_body:.4f} m   (file: {desc.r_body:.4f} m, every collision shape "
         f"about {desc.root})"),
        f"  mass              {profile.mass:.3f} kg",
        f"  v_max             {profile.v_max:.3f} m/s",
        f"  omega_max         {profile.omega_max:.3f} rad/s",
        (f"  axle centre       ({cx:+.4f}, {cy:+.4f}) m from {desc.root}; "
         f"wheels touch the ground at z = {ground:+.4f} m"),
    ]
    if desc.no_inertial:
        rows.append(f"  no <inertial>     {', '.join(desc.no_inertial)} (each given a negligible mass)")
    if desc.reversed_axes:
        rows.append(f"  reversed axes     {', '.join(desc.reversed_axes)} (so that a positive speed drives forward)")
    if desc.added_root:
        rows.append(f"  added root        {desc.root}, on the ground below the middle of the axle")
    return "\n".join(rows)


def plot_footprint(profile: RobotProfile, path: Path) -> None:
    """Top view of the collision shapes (body grey, wheels black, casters light) and r_body."""
    from .plots import plt

    desc = description_of(profile)
    fig, ax = plt.subplots(figsize=(5, 5))
    colours = {"body": "0.65", "wheel": "0.1", "caster": "0.85"}
    order = {"body": 0, "caster": 1, "wheel": 2}
    for outline in sorted(desc.outlines, key=lambda o: order.get(o.role, 0)):
        pts = outline.points
        if len(pts) >= 3:
            ax.fill(pts[:, 0], pts[:, 1], color=colours.get(outline.role, "0.65"), alpha=0.8,
                    ec="0.3", lw=0.6, zorder=1 + order.get(outline.role, 0))
    a = np.linspace(0, 2 * np.pi, 361)
    ax.plot(profile.r_body * np.cos(a), profile.r_body * np.sin(a), "--", color="tab:red", lw=1.2,
            label=f"r_body = {profile.r_body:.4f} m")
    ax.annotate("", xy=(0.6 * profile.r_body, 0), xytext=(0, 0),
                arrowprops={"arrowstyle": "->", "color": "tab:blue"}, zorder=5)
    ax.plot([0], [0], "+", color="tab:blue", ms=10, zorder=5, label=f"{desc.root} (heading +x)")
    ax.set_aspect("equal")
    lim = 1.15 * profile.r_body
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{profile.name}: collision footprint from above", fontsize=10)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)                    # the suffix sets the format
    plt.close(fig)


def check_tracking(profile: RobotProfile) -> list[dict]:
    """Drive one robot 1 s straight at v_max, then 1 s turning in place at omega_max."""
    from .worlds.bullet import BulletWorld

    rows = []
    with BulletWorld(profile) as world:
        world.reset(np.zeros((1, 2)), np.zeros(1))
        for phase, (v, omega) in (("straight", (profile.v_max, 0.0)), ("turn in place", (0.0, profile.omega_max))):
            got_v, got_w, sent = [], [], None
            for k in range(_PHASE_STEPS):
                th = world.headings[0]
                f = v * np.array([np.cos(th), np.sin(th)]) + omega / world.k_omega * np.array([-np.sin(th), np.cos(th)])
                world.step(f[None, :])
                if k >= _PHASE_STEPS // 2:
                    a, b = world.body_velocities()
                    got_v.append(a[0])
                    got_w.append(b[0])
                    sent = world.last_commands
            cmd_v, cmd_w = float(sent[0][0]), float(sent[1][0])
            mv, mw = float(np.mean(got_v)), float(np.mean(got_w))
            # relative to the command; a zero command (the other phase's speed): to the limit
            err_v = abs(mv - cmd_v) / (abs(cmd_v) if abs(cmd_v) > 1e-9 else profile.v_max)
            err_w = abs(mw - cmd_w) / (abs(cmd_w) if abs(cmd_w) > 1e-9 else profile.omega_max)
            rows.append({"phase": phase, "v_cmd": cmd_v, "v": mv, "omega_cmd": cmd_w, "omega": mw,
                         "error": max(err_v, err_w)})
    return rows


def _cmd_show(args) -> None:
    from .outputs import atomic_file, check_out_file, image_formats

    if args.out is not None:
        check_out_file(args.out, args.force, image_formats())        # before the robot is loaded
    profile = load_robot(args.robot, args.xacro_arg, args.package_dir, args.wheel_joints)
    out = args.out or Path(f"{profile.name}-footprint.png")
    if args.out is None:
        check_out_file(out, args.force)
    text = show_text(profile)
    with atomic_file(out) as tmp:
        plot_footprint(profile, tmp)
    print(text)
    print(f"wrote {out}")


def _cmd_check(args) -> None:
    profile = load_robot(args.robot, args.xacro_arg, args.package_dir, args.wheel_joints)
    rows = check_tracking(profile)
    print(f"robot {profile.name}: 1 s per phase, achieved = mean over its last 0.5 s")
    print(f"  {'phase':<14} {'v cmd':>8} {'v got':>8} {'omega cmd':>10} {'omega got':>10} {'error':>7}")
    for r in rows:
        print(f"  {r['phase']:<14} {r['v_cmd']:8.3f} {r['v']:8.3f} {r['omega_cmd']:10.3f} {r['omega']:10.3f} "
              f"{100 * r['error']:6.1f}%")
    worst = max(r["error"] for r in rows)
    if worst > CHECK_TOLERANCE:
        print(f"FAIL: tracking off by {100 * worst:.1f}% (> {100 * CHECK_TOLERANCE:.0f}%): check the wheel joints, "
              "the masses and inertias, and the wheel collision shapes")
        sys.stdout.flush()
        raise SystemExit(1)
    print(f"ok: tracking within {100 * worst:.1f}%")


def _add_robot_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", metavar="ROBOT",
                   help=f"a profile ({', '.join(sorted(ROBOT_PROFILES))}), a .urdf/.urdf.xacro file or a scenario .toml")
    p.add_argument("--xacro-arg", action="append", metavar="NAME=VALUE", help="a xacro argument (repeatable)")
    p.add_argument("--package-dir", action="append", metavar="DIR", help="where package://NAME/ is looked up first")
    p.add_argument("--wheel-joints", nargs=2, metavar=("LEFT", "RIGHT"), help="the wheel joints, if not found")


def add_robot_commands(subparsers) -> None:
    """Add ``robot show`` and ``robot check`` to an argparse subparsers object."""
    robot = subparsers.add_parser("robot", help="inspect a robot: derived geometry, footprint and tracking")
    sub = robot.add_subparsers(dest="robot_command", required=True, metavar="ACTION")
    p = sub.add_parser("show", help="print the robot's geometry and limits; draw its footprint (PNG)")
    _add_robot_argument(p)
    p.add_argument("--out", type=out_argument, default=None,
                   help="the figure to write, its suffix sets the format (default NAME-footprint.png)")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(func=_cmd_show)
    p = sub.add_parser("check", help="drive the robot in the bullet world; exit 1 if tracking is off > 10%%")
    _add_robot_argument(p)
    p.set_defaults(func=_cmd_check)
