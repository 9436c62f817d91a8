"""The one interface every world implements (kinematic: eq. (1); unicycle: the differential-drive
model without physics; bullet: wheeled TurtleBot3-likes in pybullet)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Contact:
    """A robot-robot contact seen by the world's contact sensor."""

    t: float   # simulated time, s
    i: int     # robot index (i < j)
    j: int


class World(Protocol):
    """A world holds n robots; the runner drives it one control period at a time.

    - `reset(positions, headings)`: place robots ((n, 2) m, (n,) rad) and set time to 0.
    - `step(velocities)`: hold the planar velocity commands ((n, 2) m/s, the controller's v_i)
      for one control period `dt`, then return. A world that is not holonomic converts them
      itself (bullet: the nonholonomic transform, then wheel speeds).
    - `positions`, `headings`, `time`: the state after the last step, read from the world.
    - `contacts()`: robot-robot contacts registered during the last step ([] in a world that
      does not sense contacts).
    - `freeze(mask)`: robots where mask is true ignore their commands from now on (failed robots).
    - `close()`: free resources (the bullet world empties its DIRECT pybullet clients and keeps up
      to four for the next world of the process; `bullet_engine.close_idle_clients()` frees them).

    What a world can do is declared by three class attributes, so a caller asks the world, never
    which world it is:

    - `senses_contacts`: `contacts()` reports robot-robot contacts (else it is always []).
    - `can_freeze`: `freeze(mask)` holds failed robots still (else the caller stops them by
      sending them zero commands, which is the same in a world without inertia).
    - `has_gui`: the world can open a window (`gui=True` at creation).
    """

    senses_contacts: bool
    can_freeze: bool
    has_gui: bool
    dt: float

    def reset(self, positions: np.ndarray, headings: np.ndarray) -> None: ...

    def step(self, velocities: np.ndarray) -> None: ...

    @property
    def positions(self) -> np.ndarray: ...

    @property
    def headings(self) -> np.ndarray: ...

    @property
    def time(self) -> float: ...

    def contacts(self) -> list[Contact]: ...

    def freeze(self, mask: np.ndarray) -> None: ...

    def close(self) -> None: ...
