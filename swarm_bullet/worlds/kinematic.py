"""The kinematic world: point robots with single-integrator dynamics, eq. (1): dp_i/dt = v_i.

Integrated exactly over each control period (the command is held constant for dt, zero-order hold).
Headings are not part of eq. (1); they follow the direction of motion so plots and the bullet world's
start poses have something sensible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import Contact


@dataclass(frozen=True)
class KinematicOptions:
    """The kinematic world has no options (scenario table [kinematic], empty)."""


class KinematicWorld:
    """`actuator_noise`: each commanded velocity component is realised as v (1 + e), e ~ N(0, sigma)."""

    senses_contacts = False
    can_freeze = True
    has_gui = False

    def __init__(self, dt: float = 0.1, *, actuator_noise: float = 0.0, seed: int = 0) -> None:
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        self.dt = float(dt)
        self.actuator_noise = float(actuator_noise)
        self._rng = np.random.default_rng([seed, 0xAC7])
        self._p = np.zeros((0, 2))
        self._theta = np.zeros(0)
        self._t = 0.0
        self._frozen = np.zeros(0, bool)
        self._any_frozen = False                                            # self._frozen.any(), kept by freeze

    def reset(self, positions: np.ndarray, headings: np.ndarray | None = None) -> None:
        self._p = np.array(positions, dtype=float, copy=True)
        self._theta = np.zeros(len(self._p)) if headings is None else np.array(headings, dtype=float, copy=True)
        self._t = 0.0
        self._frozen = np.zeros(len(self._p), bool)
        self._any_frozen = False

    def step(self, velocities: np.ndarray) -> None:
        v = np.asarray(velocities, dtype=float)
        if self.actuator_noise > 0:
            v = v * (1.0 + self._rng.normal(0.0, self.actuator_noise, v.shape))
        if self._any_frozen:
            v = np.where(self._frozen[:, None], 0.0, v)
        self._p = self._p + v * self.dt                                     # eq. (1), zero-order hold
        vx, vy = v[:, 0], v[:, 1]
        np.putmask(self._theta, vx * vx + vy * vy > 1e-12, np.arctan2(vy, vx))   # only the moving robots turn
        self._t += self.dt

    @property
    def positions(self) -> np.ndarray:
        return self._p.copy()

    @property
    def headings(self) -> np.ndarray:
        return self._theta.copy()

    @property
    def time(self) -> float:
        return self._t

    def contacts(self) -> list[Contact]:
        return []

    def freeze(self, mask: np.ndarray) -> None:
        """Robots where mask is true ignore their commands from now on."""
        self._frozen = self._frozen | np.asarray(mask, dtype=bool).reshape(-1)
        self._any_frozen = bool(self._frozen.any())

    def close(self) -> None:
        pass
