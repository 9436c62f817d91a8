"""Scenario files: what to run, read from TOML (stdlib tomllib) and validated before any work starts.

A scenario names the world, the robot, the controller, the swarm and one or more stages (shapes
formed in sequence, each from where the last left off). Every key but the stages' shape has a
default; every mistake raises InputError naming the file, the key and what is expected, with a
suggestion for a misspelt key. The rules are written once, as dataclass fields with `rule(...)`
bounds (ScenarioFile, Swarm, Stage here; [params] is checked against the controller's
parameter dataclass, [faults] by swarm_bullet.faults, each world's table ([bullet], [unicycle]) by the
options class of its swarm_bullet.worlds.WORLDS entry), and the size of the request is checked
against swarm_bullet.budgets before any work: robots, targets, stages, control periods per stage
(timeout / dt), recorded frames, physics steps per period, the name's length, the file's size.

    name = "star-200"
    seed = 7
    world = "kinematic"          # "kinematic" | "unicycle" | "bullet"
    robot = "paper-sim"          # robot profile (swarm_bullet.robots), or a [robot] table with a urdf
    controller = "meanshift"
    preset = "paper-sim"         # controller parameter preset
    dt = 0.1                     # control period, s
    [swarm]
    n = 200
    start = "around"             # "around" | "beside" | "grid" (swarm_bullet.placement)
    margin = 3.0                 # m around the shape's bounding box ("around")
    [params]                     # overrides of the preset, names as in MeanShiftParams
    rho_0 = 0.5
    [bullet]                     # bullet-world options
    physics_hz = 100
    [[stages]]
    shape = "star"
    spacing = 1.0
    timeout = 200                # simulated s
    tolerance = 0.05             # m, the M2 test: every robot this close to a distinct target
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from .budgets import check_budget, limit
from .controllers import CONTROLLERS
from .controllers.base import check_not_removed
from .data import data_dir
from .errors import InputError
from .faults import MIN_COMM_SPACINGS, Faults, parse_faults
from .placement import PLACEMENTS
from .robots import RobotProfile, RobotTable, avoidance_range, check_spacing, parse_robot
from .validation import Rule, build, check_value, rule
from .worlds import WORLDS as WORLD_REGISTRY
from .worlds import parse_world_options
from .worlds.bullet_engine import physics_substeps

WORLDS = tuple(WORLD_REGISTRY)


@dataclass(frozen=True)
class Stage:
    """One [[stages]] table: a shape to form, from where the last stage left off."""

    shape: str = rule(help="a built-in name, text:STRING or a shape file")
    spacing: float = rule(1.0, lo=0.0, lo_open=True, help="m, the smallest distance between two targets")
    timeout: float = rule(200.0, lo=0.0, lo_open=True, help="simulated s before the stage gives up")
    tolerance: float = rule(0.05, lo=0.0, lo_open=True, help="m, how close a robot must be to its target")
    targets: int | None = rule(None, lo=1, help="number of target locations M; default M = n")


@dataclass(frozen=True)
class Swarm:
    """The [swarm] table."""

    n: int = rule(lo=1, help="the number of robots")
    start: str = rule("around", choices=PLACEMENTS, help="where robots start (swarm_bullet.placement)")
    margin: float = rule(3.0, lo=0.0, help="m around the shape's bounding box where robots may start")


@dataclass(frozen=True)
class ScenarioFile:
    """The top-level keys of a scenario file (the tables are read by their own schemas)."""

    name: str | None = rule(None, help="default: the file name")
    seed: int = rule(0, lo=0, help="random seed of the start positions and every fault")
    world: str = rule("kinematic", choices=WORLDS)
    robot: Any = "paper-sim"                    # swarm_bullet.robots.parse_robot
    controller: str = rule("meanshift", choices=tuple(CONTROLLERS))
    preset: str = "paper-sim"                   # checked against the controller's presets
    dt: float = rule(0.1, lo=0.0, lo_open=True, help="s, the control period")
    record_every: float = rule(0.5, lo=0.0, lo_open=True, help="s of simulated time between recorded frames")
    swarm: Any = None
    stages: Any = None
    params: Any = field(default_factory=dict)
    bullet: Any = field(default_factory=dict)
    unicycle: Any = field(default_factory=dict)
    kinematic: Any = field(default_factory=dict)
    faults: Any = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    name: str
    stages: tuple[Stage, ...]
    n: int
    seed: int = 0
    world: str = "kinematic"
    robot: RobotProfile = field(default_factory=lambda: parse_robot("paper-sim", "<scenario>"))
    controller: str = "meanshift"
    preset: str = "paper-sim"
    dt: float = 0.1
    start: str = "around"
    margin: float = 3.0                # m, "around": how far beyond the shape's bounding box robots may start
    params: dict[str, Any] = field(default_factory=dict)
    bullet: dict[str, Any] = field(default_factory=dict)
    record_every: float = 0.5          # s of simulated time between recorded frames / M1 samples
    faults: Faults = field(default_factory=Faults)
    source: str = "<scenario>"
    world_options: Any = None          # the options dataclass of `world` (worlds.WORLDS[world].options)


def _stages(raw: Any, n: int, dt: float, src: str) -> tuple[Stage, ...]:
    if isinstance(raw, dict):
        raise InputError(f"{src}: [stages] is a single table; write each stage under [[stages]] (double "
                         "brackets: TOML's list of tables)")
    if not isinstance(raw, list) or not raw:
        raise InputError(f"{src}: at least one [[stages]] table with a shape is required")
    check_budget("max_stages", len(raw), f"{src}: stages")
    stages = []
    for idx, table in enumerate(raw):
        where = f"stages[{idx}]"
        if not isinstance(table, dict):
            raise InputError(f"{src}: {where} must be a table, got {table!r:.60}")
        stage = build(Stage, table, src=src, where=f"{where}.")
        targets = stage.targets or n
        check_budget("max_targets", targets, f"{src}: {where}.targets")
        if targets < n:
            raise InputError(f"{src}: {where}.targets must be >= swarm.n ({n}): every robot needs a target, "
                             f"got {stage.targets}")
        if dt > stage.timeout:
            raise InputError(f"{src}: dt ({dt:g} s) must not exceed {where}.timeout ({stage.timeout:g} s)")
        check_budget("max_steps_per_stage", math.ceil(stage.timeout / dt - 1e-9), f"{src}: {where}.timeout / dt")
        stages.append(stage)
    return tuple(stages)


def _bullet_options(options: Any, table: dict, dt: float, world: str, src: str) -> dict[str, Any]:
    """The keys the [bullet] table gives, as checked by the bullet world's options class (`options`, already
    built from `table`); in the bullet world dt must also be a whole number of physics steps, within the
    budget (bullet_engine.physics_substeps)."""
    if world == "bullet":
        physics_substeps(options.physics_hz, dt, f"{src}: bullet.physics_hz")
    return {k: getattr(options, k) for k in table}


def _check_frames(n: int, stages: tuple[Stage, ...], dt: float, record_every: float, src: str) -> None:
    frames = sum(math.ceil(st.timeout / max(dt, record_every)) + 1 for st in stages)
    check_budget("max_recorded_values", n * frames, f"{src}: swarm.n x recorded frames (timeout / record_every)")


#: the top-level keys that hold one value; written after a [table] header, TOML puts them in that table
TOP_LEVEL_VALUES = ("name", "seed", "world", "robot", "controller", "preset", "dt", "record_every")


def _table_fields(data: dict[str, Any]) -> dict[str, set[str]]:
    """The keys each table of a scenario accepts ([params]: the named controller's, if it is one)."""
    classes = {"swarm": Swarm, "stages": Stage, "faults": Faults, "robot": RobotTable,
               **{world: WORLD_REGISTRY[world].options for world in WORLDS}}
    controller = data.get("controller", "meanshift")
    if isinstance(controller, str) and controller in CONTROLLERS:
        classes["params"] = CONTROLLERS[controller].params_type
    return {table: {f.name for f in fields(cls)} for table, cls in classes.items()}


def check_not_a_sweep(data: dict[str, Any], src: str) -> None:
    """A sweep file given where a scenario is expected: say which command runs it."""
    if isinstance(data, dict) and ("grid" in data or "base" in data) and "swarm" not in data:
        raise InputError(f"{src}: this is a sweep file (it has base and [grid]), not a scenario; "
                         f"run it with `swarm-bullet sweep {src} --out DIR`")


def _check_misplaced_keys(data: dict[str, Any], src: str) -> None:
    """Refuse a top-level key written below a [table] header (TOML then reads it as that table's key),
    with the fix; a key the table itself accepts is left alone."""
    accepted = _table_fields(data)
    for table, allowed in accepted.items():
        entries = data.get(table)
        entries = entries if isinstance(entries, list) else [entries]
        for idx, entry in enumerate(entries):
            if not isinstance(entry, dict):
                continue
            for key in entry:
                if key in TOP_LEVEL_VALUES and key not in allowed:
                    where = f"stages[{idx}]" if table == "stages" else table
                    header = "[[stages]]" if table == "stages" else f"[{table}]"
                    raise InputError(
                        f"{src}: {where}.{key}: {key!r} is a top-level key, but it comes after a {header} header, "
                        f"so TOML puts it in that table; move `{key} = ...` above the first table of the file")


def parse_scenario(data: dict[str, Any], src: str = "<scenario>") -> Scenario:
    """Validate a scenario table (as from tomllib) and return a Scenario; InputError names file and key."""
    check_not_a_sweep(data, src)
    _check_misplaced_keys(data, src)
    top = build(ScenarioFile, data, src=src)
    if top.swarm is None:
        raise InputError(f"{src}: [swarm] with n (the number of robots) is required")
    swarm = build(Swarm, top.swarm, src=src, where="swarm.")
    check_budget("max_robots", swarm.n, f"{src}: swarm.n")
    stages = _stages(top.stages, swarm.n, top.dt, src)
    _check_frames(swarm.n, stages, top.dt, top.record_every, src)
    spec = CONTROLLERS[top.controller]
    preset = check_value(top.preset, str, Rule(choices=tuple(spec.presets)), "preset", src)
    name = top.name if top.name is not None else Path(src).stem
    check_budget("max_name_length", len(name), f"{src}: name")
    if not isinstance(top.params, dict):
        raise InputError(f"{src}: [params] must be a table, got {top.params!r:.60}")
    faults = parse_faults(top.faults, swarm.n, src, timeout=min(st.timeout for st in stages))
    if faults.message_loss > 0 and not spec.broadcast_fields:
        raise InputError(f"{src}: faults.message_loss needs a controller that broadcasts; "
                         f"{top.controller!r} has no broadcast state")
    # each world's table is checked by its own options class whatever the world, so a sweep over
    # `world` may carry them all
    options = {world: parse_world_options(world, getattr(top, world), src) for world in WORLDS}
    scenario = Scenario(
        name=name, stages=stages, n=swarm.n, seed=top.seed, world=top.world, robot=parse_robot(top.robot, src),
        controller=top.controller, preset=preset, dt=top.dt, start=swarm.start, margin=swarm.margin,
        params=dict(top.params), bullet=_bullet_options(options["bullet"], top.bullet, top.dt, top.world, src),
        record_every=top.record_every,
        faults=faults, source=src, world_options=options[top.world])
    check_spacing(scenario.robot, [st.spacing for st in scenario.stages], src)
    # build the controller parameters now so a bad [params] key fails before any work
    params = controller_params(scenario)
    r_s = getattr(params, "r_s", None)
    for idx, st in enumerate(scenario.stages):
        if r_s is not None and r_s < 1.5 * st.spacing:
            raise InputError(
                f"{src}: params.r_s = {r_s} m is too small for stages[{idx}].spacing = {st.spacing} m: a robot on a "
                f"target must sense its lattice neighbours (r_s >= 1.5 x spacing = {1.5 * st.spacing:g} m), else "
                "the target graph it sees is not connected; raise r_s or lower the spacing")
        comm = scenario.faults.comm_range
        if comm is not None and comm < MIN_COMM_SPACINGS * st.spacing:
            raise InputError(
                f"{src}: faults.comm_range = {comm} m is too short for stages[{idx}].spacing = {st.spacing} m: "
                f"robots on neighbouring targets must hear each other (comm_range >= {MIN_COMM_SPACINGS:g} x spacing"
                f" = {MIN_COMM_SPACINGS * st.spacing:g} m), else no hop count or vacancy report crosses the lattice;"
                " raise comm_range or lower the spacing")
    return scenario


def controller_params(scenario: Scenario):
    """The controller's parameters: preset + [params], with the robot profile's body and speed limit.

    [params] is checked against the controller's parameter dataclass (types from its annotations,
    ranges from its `rule(...)` fields, cross-checks in its __post_init__). r_body is the robot's
    (a physical fact); v_max is the smaller of the preset's and the robot's; r_avoid reaches past a
    large robot's body, up to the smallest stage spacing (robots.avoidance_range), unless [params] sets it.
    """
    spec = CONTROLLERS[scenario.controller]
    check_not_removed(scenario.params, spec.removed_params, f"{scenario.source}: ")
    _check_params_of_another_controller(scenario)
    params = build(spec.params_type, scenario.params, src=scenario.source, where="params.",
                   base=spec.presets[scenario.preset])
    _check_hold_below_tolerance(params, scenario)
    profile = scenario.robot
    changes = {}
    if "r_body" not in scenario.params:
        changes["r_body"] = profile.r_body
    if "v_max" not in scenario.params:
        changes["v_max"] = min(params.v_max, profile.v_max)
    if "r_avoid" not in scenario.params and hasattr(params, "r_avoid"):
        r_avoid = avoidance_range(params.r_avoid, changes.get("r_body", params.r_body),
                                  [st.spacing for st in scenario.stages])
        if r_avoid != params.r_avoid:
            changes["r_avoid"] = r_avoid
    try:
        return replace(params, **changes) if changes else params
    except InputError as exc:
        raise InputError(f"{scenario.source}: {exc} (with robot {profile.name!r}'s r_body and v_max)") from None


def _check_hold_below_tolerance(params: Any, scenario: Scenario) -> None:
    """A robot held this far from its target must still count as on it (M2), in every stage."""
    hold = getattr(params, "hold_radius", 0.0)
    tolerance = min(stage.tolerance for stage in scenario.stages)
    if hold >= tolerance:
        raise InputError(f"{scenario.source}: params.hold_radius must be below every stage's tolerance "
                         f"({tolerance:g} m), got {hold:g}: a robot held there would never count as on its target")


def _check_params_of_another_controller(scenario: Scenario) -> None:
    """A [params] key the scenario's controller lacks but another controller takes: name both."""
    own = {f.name for f in fields(CONTROLLERS[scenario.controller].params_type)}
    for key in scenario.params:
        if key in own:
            continue
        owners = [name for name, spec in CONTROLLERS.items() if key in {f.name for f in fields(spec.params_type)}]
        if owners:
            raise InputError(f"{scenario.source}: params.{key} is a parameter of {', '.join(owners)}, not of "
                             f"controller {scenario.controller!r} (its parameters: {', '.join(sorted(own))})")


def resolve_scenario_path(path: str | Path) -> Path:
    """A scenario path as given, or the name of a shipped scenario (with or without .toml)."""
    candidate = Path(path)
    if candidate.is_file():
        return candidate
    shipped = data_dir("scenarios")
    for name in (str(path), f"{path}.toml"):
        if (shipped / name).is_file():
            return shipped / name
    scenarios, sweeps = shipped_names()
    raise InputError(f"scenario {str(path)!r} not found (not a file, not a shipped name; shipped scenarios: "
                     f"{', '.join(scenarios)}; shipped sweeps: {', '.join(sweeps)})")


def shipped_names() -> tuple[list[str], list[str]]:
    """The names (without .toml) of the shipped scenarios and of the shipped sweeps (files with a [grid])."""
    scenarios, sweeps = [], []
    for path in sorted(data_dir("scenarios").glob("*.toml")):
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            continue
        (sweeps if "grid" in data else scenarios).append(path.stem)
    return scenarios, sweeps


def read_toml(path: str | Path) -> tuple[Path, dict[str, Any]]:
    """Resolve a scenario or sweep path (a file or a shipped name) and parse it; InputError if unreadable."""
    resolved = resolve_scenario_path(path)
    try:
        size = resolved.stat().st_size
        check_budget("max_toml_bytes", size, f"{path}: the file")
        with open(resolved, "rb") as fh:
            raw = fh.read(limit("max_toml_bytes") + 1)
        return resolved, tomllib.loads(raw.decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise InputError(f"{path}: not valid TOML: nested too deeply") from None
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise InputError(f"{path}: line {line}: not UTF-8 text ({exc.reason})") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None


def load_scenario(path: str | Path, *, seed: int | None = None, overrides: dict[str, Any] | None = None) -> Scenario:
    """Read and validate a scenario file; `seed` overrides the file's seed, `overrides` its top-level keys
    (e.g. {"robot": ...}), both checked like the file's own."""
    _, data = read_toml(path)
    data = {**data, **(overrides or {})}
    if seed is not None:
        data["seed"] = seed
    return parse_scenario(data, str(path))
