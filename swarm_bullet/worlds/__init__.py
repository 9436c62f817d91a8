"""Worlds: where robots move. Every world implements `swarm_bullet.worlds.base.World`.

`WORLDS` is the registry (like `controllers.CONTROLLERS`): for each world name, the dataclass of
its options (the scenario table named after the world, e.g. [bullet], checked by
`validation.build`), a factory from a scenario, and the world's class, whose class attributes say
what it can do (`senses_contacts`, `can_freeze`, `has_gui`). Worlds are imported only when asked
for: the bullet world loads pybullet.

    kinematic   point robots, eq. (1)                               worlds/kinematic.py
    unicycle    the differential-drive model without physics         worlds/unicycle.py
    bullet      wheeled robots in pybullet                          worlds/bullet.py
"""

from __future__ import annotations

import importlib
from dataclasses import asdict, dataclass
from typing import Any, Callable

from ..diff_drive import default_k_omega
from ..validation import build
from .base import Contact, World


@dataclass(frozen=True)
class WorldEntry:
    """A registered world: its options, its class (lazily imported) and a factory."""

    name: str
    load_options: Callable[[], type]       # -> the dataclass of the [name] table (imported when asked)
    module: str                            # module of the world class, relative to this package
    cls_name: str
    make: Callable[..., World]             # (cls, scenario, options, dt, gui) -> world
    #: robots with mass keep moving after the last command: at the end of a stage the runner holds
    #: a stop command for one period, as the paper's experiment does
    stop_period: bool = False

    @property
    def options(self) -> type:
        return self.load_options()

    @property
    def cls(self) -> type:
        return getattr(importlib.import_module(self.module, __name__), self.cls_name)

    def create(self, scenario: Any, *, dt: float | None = None, gui: bool = False) -> World:
        """The world for `scenario`, integrating at step `dt` (default: the control period)."""
        return self.make(self.cls, scenario, world_options(scenario), scenario.dt if dt is None else dt, gui)


def _make_kinematic(cls, scenario, options, dt, gui):
    return cls(dt, actuator_noise=scenario.faults.actuator_noise, seed=scenario.seed)


def _make_unicycle(cls, scenario, options, dt, gui):
    return cls(scenario.robot, dt, options=options, control_dt=scenario.dt,
               actuator_noise=scenario.faults.actuator_noise, seed=scenario.seed)


def _make_bullet(cls, scenario, options, dt, gui):
    kw = asdict(options)
    gui = bool(kw.pop("gui")) or gui              # popped whatever `gui` is: the class takes it once
    if kw["k_omega"] is None and dt != scenario.dt:       # the gain is tuned for the control period
        kw["k_omega"] = default_k_omega(scenario.robot.v_max, scenario.dt)
    return cls(scenario.robot, dt, gui=gui, seed=scenario.seed, actuator_noise=scenario.faults.actuator_noise, **kw)


def _kinematic_options():
    from .kinematic import KinematicOptions

    return KinematicOptions


def _unicycle_options():
    from .unicycle import UnicycleOptions

    return UnicycleOptions


def _bullet_options():
    from .bullet_engine import BulletOptions

    return BulletOptions


WORLDS: dict[str, WorldEntry] = {
    "kinematic": WorldEntry("kinematic", _kinematic_options, ".kinematic", "KinematicWorld", _make_kinematic),
    "unicycle": WorldEntry("unicycle", _unicycle_options, ".unicycle", "UnicycleWorld", _make_unicycle),
    "bullet": WorldEntry("bullet", _bullet_options, ".bullet", "BulletWorld", _make_bullet, stop_period=True),
}


def parse_world_options(world: str, table: Any, src: str) -> Any:
    """The options of `world` from its scenario table (InputError on unknown keys and bad values)."""
    return build(WORLDS[world].options, {} if table is None else table, src=src, where=f"{world}.")


def world_options(scenario: Any) -> Any:
    """The scenario's options for its world: from the [world] table the scenario carries (`Scenario.bullet`),
    so that ``dataclasses.replace(scenario, bullet={...})`` takes effect; else `scenario.world_options`,
    the table parsed when the scenario was loaded (a [unicycle] table); else the world's defaults."""
    entry = WORLDS[scenario.world]
    table = getattr(scenario, scenario.world, None)
    if table is not None:
        return parse_world_options(scenario.world, table, scenario.source)
    given = getattr(scenario, "world_options", None)
    if isinstance(given, entry.options):
        return given
    return parse_world_options(scenario.world, None, scenario.source)


def make_world(scenario: Any, *, dt: float | None = None, gui: bool = False) -> World:
    """The world a scenario names, integrating at step `dt` (default: the control period)."""
    return WORLDS[scenario.world].create(scenario, dt=dt, gui=gui)


__all__ = ["WORLDS", "WorldEntry", "World", "Contact", "make_world", "parse_world_options",
           "world_options"]
