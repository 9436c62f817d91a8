"""Robot profiles: body size, speed limits and (for the bullet world) the URDF and wheel geometry.

A scenario's ``robot`` is the name of a built-in profile or a table that describes the user's
own differential-drive robot by its URDF (everything not given is derived from the file, see
`swarm_bullet.robot_description`):

    [robot]
    urdf = "ros_ws/src/turtlebot3/turtlebot3_description/urdf/turtlebot3_burger.urdf"
    xacro_args = {namespace = ""}     # optional; the file's declared defaults otherwise
    package_dirs = ["ros_ws/src"]     # optional; where package://NAME/ is looked up first
    v_max = 0.22                      # optional
    omega_max = 2.84                  # optional
    wheel_joints = ["wheel_left_joint", "wheel_right_joint"]   # optional, as are the next three
    wheel_radius = 0.033
    wheel_separation = 0.160
    r_body = 0.124

Paths are relative to the scenario file's folder.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .data import data_dir
from .errors import InputError
from .validation import build, rule

DEFAULT_V_MAX = 0.22          # m/s when neither the table nor the wheel joints' <limit> give one
MIN_BODY_GAP = 0.02           # m left between two bodies on neighbouring targets of a stage
# m: how far the collision-avoidance range (16) reaches beyond the body diameter 2 r_body: the
# paper's robot (Sec. IV.A) has r_avoid 0.5 m and r_body 0.15 m, so 0.5 - 2 x 0.15 = 0.2 m
AVOID_BEYOND_BODY = 0.2


@dataclass(frozen=True)
class RobotProfile:
    name: str
    r_body: float           # m, radius of the robot's footprint circle (the paper's r_body)
    v_max: float            # m/s, linear speed limit (the paper's v_max)
    omega_max: float        # rad/s, turn-rate limit (bullet world only; the kinematic world is holonomic)
    urdf: str               # file name in the shipped urdf/ folder, or the user's file (absolute)
    wheel_radius: float     # m
    wheel_separation: float # m, distance between the wheel contact points
    mass: float             # kg, whole robot
    wheel_joints: tuple[str, str] = ("wheel_left_joint", "wheel_right_joint")  # (left, right) joint names
    # what was derived from a user's URDF (None for the built-in profiles)
    description: Any = field(default=None, compare=False, repr=False)

    def urdf_path(self, gui: bool = False) -> Path:
        """The URDF file the bullet world loads (`gui`: whether visual shapes will be drawn).

        A relative `urdf` names a file in the shipped urdf/ folder; an absolute one is used as is.
        A profile derived from a user's file loads the resolved copy (see robot_description).
        """
        if self.description is not None:
            return self.description.urdf_path(gui)
        path = Path(self.urdf)
        return path if path.is_absolute() else data_dir("urdf") / path

    def link_role(self, link: str) -> str:
        """What a link of the URDF is to the bullet world: "wheel", "caster", "body" or "other".

        Wheels and casters touch only the ground; bodies touch bodies (and the ground if tipped).
        """
        if self.description is not None:
            return self.description.link_role(link)
        if link.startswith("wheel_"):
            return "wheel"
        if link.startswith("caster_"):
            return "caster"
        return "body" if link == "base_link" else "other"

    def describe(self) -> dict[str, Any]:
        """The robot for a run's summary: its file and geometry (derived or given) and limits."""
        out = {
            "name": self.name,
            "urdf": str(self.description.source if self.description is not None else self.urdf_path()),
            "r_body_m": round(self.r_body, 6),
            "wheel_radius_m": round(self.wheel_radius, 6),
            "wheel_separation_m": round(self.wheel_separation, 6),
            "wheel_joints": list(self.wheel_joints),
            "mass_kg": round(self.mass, 6),
            "v_max_mps": self.v_max,
            "omega_max_radps": round(self.omega_max, 6),
        }
        if self.description is not None:
            out["derived"] = self.description.describe()
        return out


ROBOT_PROFILES: dict[str, RobotProfile] = {
    # ROBOTIS TurtleBot3 Burger: 0.22 m/s, 2.84 rad/s, wheel r 0.033 m, separation 0.160 m. Footprint
    # radius 0.1237 m: the farthest corner (-0.102, +-0.070) of its 0.140 m collision box, centred
    # 0.032 m behind the axle, from base_footprint (ROBOTIS's own navigation radius is 0.105 m).
    "turtlebot3-burger": RobotProfile(
        name="turtlebot3-burger", r_body=0.1237, v_max=0.22, omega_max=2.84,
        urdf="turtlebot3_burger_like.urdf", wheel_radius=0.033, wheel_separation=0.160, mass=1.0,
    ),
    # ROBOTIS TurtleBot3 Waffle Pi: 0.26 m/s, 1.82 rad/s, wheel r 0.033 m, separation 0.288 m.
    # Footprint radius 0.2377 m: the corner (-0.197, +-0.133) of its 0.266 m box, centred 0.064 m
    # behind the axle.
    "turtlebot3-waffle-pi": RobotProfile(
        name="turtlebot3-waffle-pi", r_body=0.2377, v_max=0.26, omega_max=1.82,
        urdf="turtlebot3_waffle_pi_like.urdf", wheel_radius=0.033, wheel_separation=0.288, mass=1.8,
    ),
    # The paper's simulated robot (Sec. IV.A): r_body 0.15 m, v_max 2 m/s; a Burger scaled by 0.15/0.105.
    "paper-sim": RobotProfile(
        name="paper-sim", r_body=0.15, v_max=2.0, omega_max=2.84 * 2.0 / 0.22 * (0.105 / 0.15),
        urdf="paper_sim_robot.urdf", wheel_radius=0.033 * 0.15 / 0.105,
        wheel_separation=0.160 * 0.15 / 0.105, mass=1.0 * (0.15 / 0.105) ** 3,
    ),
}


def robot_profile(name: str) -> RobotProfile:
    try:
        return ROBOT_PROFILES[name]
    except KeyError:
        raise InputError(
            f"robot must be one of {sorted(ROBOT_PROFILES)}, got {name!r}"
        ) from None


@dataclass(frozen=True)
class RobotTable:
    """The scenario's ``[robot]`` table: a user's URDF, and what to take from it."""

    urdf: str = rule("", help="the robot's .urdf or .urdf.xacro file, relative to the scenario file")
    name: str | None = rule(None, help="the robot's name in the summary (default: the file's)")
    xacro_args: Any = field(default_factory=dict)           # {name = value} for <xacro:arg>s
    package_dirs: Any = field(default_factory=list)         # folders searched first for package://NAME
    wheel_joints: Any = None                                # [left, right] joint names
    v_max: float | None = rule(None, lo=0.0, lo_open=True, hi=100.0, help="m/s, linear speed limit")
    omega_max: float | None = rule(None, lo=0.0, lo_open=True, hi=1000.0, help="rad/s, turn-rate limit")
    wheel_radius: float | None = rule(None, lo=0.0, lo_open=True, hi=10.0, help="m")
    wheel_separation: float | None = rule(None, lo=0.0, lo_open=True, hi=100.0, help="m, between the wheels")
    r_body: float | None = rule(None, lo=0.0, lo_open=True, hi=100.0, help="m, footprint circle radius")
    # how the drive wheels touch the ground in the loaded copy: "sphere" (one sphere of the wheel
    # radius on each axle; measured: the official Burger's turn-in-place drift 0.023 -> 0.001 m/s)
    # or "file" (the file's own wheel shapes)
    wheel_shape: str = rule("sphere", choices=("sphere", "file"), help="the wheels' contact shape")

    def __post_init__(self) -> None:
        if not self.urdf:
            raise InputError("robot.urdf is required (the robot's .urdf or .urdf.xacro file)")
        if not isinstance(self.xacro_args, dict) or not all(
                isinstance(v, (str, int, float, bool)) for v in self.xacro_args.values()):
            raise InputError(f"robot.xacro_args must be a table of names to strings or numbers, "
                             f"got {self.xacro_args!r}")
        if not isinstance(self.package_dirs, list) or not all(isinstance(d, str) for d in self.package_dirs):
            raise InputError(f"robot.package_dirs must be a list of folder paths, got {self.package_dirs!r}")
        if self.wheel_joints is not None and not (
                isinstance(self.wheel_joints, list) and len(self.wheel_joints) == 2
                and all(isinstance(j, str) and j for j in self.wheel_joints)):
            raise InputError(f"robot.wheel_joints must be two joint names [LEFT, RIGHT], got {self.wheel_joints!r}")


def _xacro_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def table_path(text: str, folder: Path) -> Path:
    """A path written in a [robot] table: ``~`` expanded, a relative one taken from `folder`."""
    path = Path(text).expanduser()
    return path if path.is_absolute() else folder / path


def profile_from_table(table: RobotTable, folder: Path) -> RobotProfile:
    """A profile derived from the table's URDF (paths relative to `folder`); given keys win."""
    from .robot_description import load_description

    urdf = table_path(table.urdf, folder).resolve()
    desc = load_description(urdf, {k: _xacro_value(v) for k, v in table.xacro_args.items()},
                            tuple(table_path(d, folder) for d in table.package_dirs),
                            tuple(table.wheel_joints) if table.wheel_joints else None,
                            wheel_shape=table.wheel_shape)
    radius = table.wheel_radius or desc.wheel_radius
    separation = table.wheel_separation or desc.wheel_separation
    if table.v_max is not None:
        v_max = table.v_max
    elif desc.wheel_speed_limit is not None:
        v_max = desc.wheel_speed_limit * radius
    else:
        v_max = DEFAULT_V_MAX
    # turning in place at the wheels' speed limit: omega = 2 v_max / separation
    omega_max = table.omega_max if table.omega_max is not None else 2.0 * v_max / separation
    return RobotProfile(
        name=table.name or desc.robot_name, r_body=table.r_body or desc.r_body, v_max=float(v_max),
        omega_max=float(omega_max), urdf=str(urdf), wheel_radius=float(radius),
        wheel_separation=float(separation), mass=desc.mass, wheel_joints=desc.wheel_joints,
        description=desc,
    )


def parse_robot(value: Any, src: str) -> RobotProfile:
    """The scenario's `robot`: the name of a profile in ROBOT_PROFILES, or a [robot] table with a URDF."""
    if isinstance(value, dict):
        if "urdf" not in value:
            raise InputError(f"{src}: robot.urdf is required in a [robot] table (the robot's .urdf or "
                             f".urdf.xacro file), or give robot a profile name, one of {sorted(ROBOT_PROFILES)}")
        table = build(RobotTable, value, src=src, where="robot.")
        urdf = table_path(table.urdf, Path(src).parent)
        if not urdf.is_file():
            raise InputError(f"{src}: robot.urdf = {table.urdf!r}: no such file ({urdf.resolve()}); a relative "
                             "path is taken from the scenario file's folder")
        return profile_from_table(table, Path(src).parent)
    if not isinstance(value, str):
        raise InputError(f"{src}: robot must be a profile name, one of {sorted(ROBOT_PROFILES)}, or a "
                         f"[robot] table with a urdf, got {value!r}")
    if value not in ROBOT_PROFILES:
        raise InputError(f"{src}: robot must be one of {sorted(ROBOT_PROFILES)} or a [robot] table with a "
                         f"urdf, got {value!r}")
    return ROBOT_PROFILES[value]


def avoidance_range(r_avoid: float, r_body: float, spacings: list[float]) -> float:
    """The avoidance range (16) for a robot of radius `r_body` on stages of these target `spacings`.

    The presets' r_avoid (0.5 m) is the paper's, for its 0.15 m robot. For a larger body the range
    must reach past the bound distance 2 r_body (+ the pairwise clearance): else (16) only acts once
    two robots already stand at the bound, and the bound stops them dead. Measured with the official
    TurtleBot3 Waffle Pi (r_body 0.2377 m, bound distance 0.495 m) on R -> A -> L at spacing 0.6 m,
    seeds 0-9, stages done in under 40 s: kinematic world, r_avoid 0.5 -> 6 of 30, 0.55 -> 18,
    0.6 -> 28; bullet world, 0.5 -> 10, 0.6 -> 29 (benchmarks/official_ral.py; the last stall went
    with the law's `slide_below`: 30 of 30, and 60 of 60 on seeds 0-19). A range beyond the
    spacing makes robots on neighbouring targets push each other off (0.73: 0 of 30).

    So: r_avoid is raised to 2 r_body + AVOID_BEYOND_BODY (the paper's own margin), but never past
    the smallest target spacing; it is never lowered (the Burger and the paper's robot keep 0.5 m).
    """
    wanted = 2.0 * r_body + AVOID_BEYOND_BODY
    if spacings:
        wanted = min(wanted, min(spacings))
    return max(float(r_avoid), float(wanted))


def check_spacing(profile: RobotProfile, spacings: list[float], src: str) -> None:
    """Refuse stages whose target spacing leaves less than MIN_BODY_GAP between two bodies."""
    for idx, spacing in enumerate(spacings):
        gap = spacing - 2.0 * profile.r_body
        if gap < MIN_BODY_GAP - 1e-12:
            origin = f" (derived from {profile.description.source})" if profile.description is not None else ""
            raise InputError(
                f"{src}: stages[{idx}].spacing = {spacing:g} m leaves {100 * gap:.1f} cm between the bodies of "
                f"robot {profile.name!r} (r_body = {profile.r_body:.4f} m{origin}); at least "
                f"{100 * MIN_BODY_GAP:g} cm is needed: spacing >= {2 * profile.r_body + MIN_BODY_GAP:.3f} m")

