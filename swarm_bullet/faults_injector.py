"""The scenario's [faults], applied between the world and the controller (every draw seeded).

- robot failures: at the given times, `count` working robots (chosen by the seed) stop dead; they
  stay in the world as obstacles (frozen by the world) and in everyone's sensing.
- robot reboots: at the given times, `count` working robots lose their controller state (hop
  counts, memories) and start again from the controller's initial state, where they are.
- localisation: every robot's sensed position is off by its own constant offset (`localisation_bias`
  m in a direction drawn once per robot: a miscalibrated marker), plus N(0, sigma^2) per axis drawn
  every cycle (`localisation_noise`: one noisy fix per robot, as from a motion-capture system),
  used for itself and by its neighbours.
- message loss: each robot's broadcast of a cycle is lost with probability p, independently; with
  `loss_burst` B, through a Gilbert-Elliott channel per robot instead: a good state (nothing lost)
  and a bad one (everything lost), bad -> good with probability 1 / B per cycle (mean burst B) and
  good -> bad with p / (B (1 - p)), so the long-run loss rate is p. Neighbours keep hearing the last
  broadcast that got through (the controller declares which state fields are broadcasts).
- latency: a broadcast is heard `ceil(latency / dt)` control periods late; every robot acts on the
  newest broadcast that has arrived.
- a failed robot is silent: neighbours still sense its body but hear nothing from it (its broadcast
  fields read as the controller's initial, never-heard-from state).
- clock jitter (`ControlClock`): each robot's control period is dt (1 + u), u ~ U(-j, j) drawn
  once per robot, with a random phase; the world integrates at dt / k and a robot computes a new
  command only at its own ticks, holding its last one in between.
- comm_range is passed to the controller in `Sensed.comm_range`: a neighbour beyond it is sensed but
  not heard.

Only the fields the controller declares as broadcasts are delayed and lost; the rest of its state is
the robots' own memory and always fresh. A controller that reads a robot's own broadcast value for
the robot itself reads it late or lost like its neighbours do, unless it keeps a private copy in a
field that is not a broadcast (the mean-shift law's `own_memory`). A broadcast field a controller
leaves None (unused under its parameters) is passed through.
Actuator noise lives in the worlds (velocity or wheel-speed factor).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import fields, replace
from typing import Any

import numpy as np

from .errors import InputError
from .faults import Faults

#: world steps per control period when clocks jitter (the resolution of the robots' ticks)
JITTER_SUBSTEPS = 5


def per_robot(value: Any, n: int) -> bool:
    """Whether a state field holds one row per robot (an array whose first axis has n entries)."""
    return isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == n


def merge_rows(old: Any, new: Any, take: np.ndarray) -> Any:
    """A state whose per-robot rows are new where `take` is true and old elsewhere; fields that
    are not per robot come from `new`."""
    n = len(take)
    changes = {}
    for f in fields(new):
        a, b = getattr(old, f.name), getattr(new, f.name)
        if per_robot(a, n) and per_robot(b, n) and a.shape == b.shape:
            changes[f.name] = np.where(take.reshape((-1,) + (1,) * (b.ndim - 1)), b, a)
    return replace(new, **changes) if changes else new


class ControlClock:
    """Each robot's own control ticks on the world's grid of dt / k (see the module docstring).

    `due(t)`: mask of the robots whose tick has come by simulated time t (None without jitter:
    everyone, every step, and then k = 1). Ticks run on the run's clock, across stages.
    """

    def __init__(self, n: int, dt: float, jitter: float, seed: int) -> None:
        self.jitter = float(jitter)
        self.substeps = JITTER_SUBSTEPS if self.jitter > 0 else 1
        self.step_dt = dt / self.substeps
        if self.jitter > 0:
            rng = np.random.default_rng([seed, 0xC10C])
            self.period = dt * (1.0 + rng.uniform(-self.jitter, self.jitter, n))
            self._next = rng.uniform(0.0, 1.0, n) * self.period
        #: the longest a robot holds one command (the controller's Delta t in its bounds)
        self.hold = dt if self.jitter == 0 else dt * (1.0 + self.jitter) + self.step_dt

    def due(self, t: float) -> np.ndarray | None:
        """Mask of the robots whose tick has come by simulated time `t` (the start of a world step);
        None without jitter (everyone, every step)."""
        if self.jitter == 0:
            return None
        t = t + 1e-9                                # a tick is served at the first world step after it
        ticking = self._next <= t
        while True:
            late = self._next <= t
            if not late.any():
                break
            self._next = np.where(late, self._next + self.period, self._next)
        return ticking


class FaultInjector:
    """The scenario's faults for one run; see the module docstring."""

    #: a diagnostic, not a fault: with latency, only these broadcast fields arrive late (the others on
    #: time); None (always, in a scenario): every one. benchmarks/faults.py --late-fields sets it to find
    #: which broadcasts the latency costs time through
    late_fields: frozenset | None = None

    def __init__(self, faults: Faults, n: int, seed: int, dt: float, spec, src: str, controller: str) -> None:
        self.faults = faults
        self.spec = spec
        self.n = n
        self.active = np.ones(n, bool)
        self.failed_at = np.full(n, np.inf)                # s: when each robot failed (inf: never)
        self._pending = list(faults.robot_failures)
        self._reboots = list(faults.robot_reboots)
        self._fail_rng = np.random.default_rng([seed, 0xFA11])
        self._noise_rng = np.random.default_rng([seed, 0x5E45])
        self._loss_rng = np.random.default_rng([seed, 0x1055])
        self._reboot_rng = np.random.default_rng([seed, 0x2B007])
        if (faults.message_loss > 0 or faults.latency > 0) and not spec.broadcast_fields:
            key = "message_loss" if faults.message_loss > 0 else "latency"
            raise InputError(f"{src}: faults.{key} needs a controller that broadcasts; "
                             f"{controller!r} has no broadcast state")
        self.bias = np.zeros((n, 2))
        if faults.localisation_bias > 0:
            angle = np.random.default_rng([seed, 0xB1A5]).uniform(-np.pi, np.pi, n)
            self.bias = faults.localisation_bias * np.c_[np.cos(angle), np.sin(angle)]
        self._bad = None
        if faults.loss_burst is not None:
            p = faults.message_loss
            self._to_good = 1.0 / faults.loss_burst
            self._to_bad = p / (faults.loss_burst * (1.0 - p))
            self._bad = self._loss_rng.random(n) < p               # the stationary distribution
        self.clock = ControlClock(n, dt, faults.clock_jitter, seed)
        self.delay_steps = int(math.ceil(faults.latency / dt - 1e-9)) * self.clock.substeps
        self._history: deque = deque(maxlen=self.delay_steps + 1)

    # ------------------------------------------------------------------ robots
    def fail_due(self, t: float, world) -> None:
        changed = False
        while self._pending and self._pending[0].t <= t + 1e-9:
            failure = self._pending.pop(0)
            working = np.flatnonzero(self.active)
            chosen = self._fail_rng.choice(working, size=min(failure.count, len(working) - 1), replace=False)
            self.active[chosen] = False
            self.failed_at[chosen] = t
            changed = True
        if changed and world.can_freeze:
            world.freeze(~self.active)

    def reboot_due(self, t: float, state: Any, initial: Any) -> Any:
        """`state` with the rows of the robots that reboot now replaced by `initial`'s."""
        restart = np.zeros(self.n, bool)
        while self._reboots and self._reboots[0].t <= t + 1e-9:
            reboot = self._reboots.pop(0)
            working = np.flatnonzero(self.active)
            restart[self._reboot_rng.choice(working, size=min(reboot.count, len(working)), replace=False)] = True
        return merge_rows(state, initial, restart) if restart.any() else state

    # ------------------------------------------------------------------ sensing
    def sense(self, positions: np.ndarray) -> np.ndarray:
        sigma = self.faults.localisation_noise
        if self.faults.localisation_bias > 0:
            positions = positions + self.bias
        if sigma <= 0:
            return positions
        return positions + self._noise_rng.normal(0.0, sigma, positions.shape)

    # ------------------------------------------------------------------ messages
    def _lost(self, ticking: np.ndarray | None) -> np.ndarray | None:
        """Which robots' broadcasts of this cycle are lost (only robots that ran can lose one)."""
        p = self.faults.message_loss
        if p <= 0:
            return None
        u = self._loss_rng.random(self.n)
        if self._bad is None:
            lost = u < p
        else:
            moved = np.where(self._bad, u >= self._to_good, u < self._to_bad)
            self._bad = moved if ticking is None else np.where(ticking, moved, self._bad)
            lost = self._bad.copy()
        return lost if ticking is None else lost & ticking

    def deliver(self, old_state, new_state, silent_state, ticking: np.ndarray | None = None):
        """The state after a cycle: lost broadcasts keep their last value; a failed robot is silent
        (its broadcast fields read as in `silent_state`, the controller's initial, never-heard-from
        state); with `ticking`, only those robots' rows change (the others did not run)."""
        state = new_state if ticking is None else merge_rows(old_state, new_state, ticking)
        if not self.spec.broadcast_fields:
            return state
        lost = self._lost(ticking)
        dead = ~self.active
        if (lost is None or not lost.any()) and not dead.any():
            return state
        if lost is None:
            lost = np.zeros(self.n, bool)
        changes = {}
        for name in self.spec.broadcast_fields:
            old, new, quiet = getattr(old_state, name), getattr(state, name), getattr(silent_state, name)
            if new is None:                                                 # a field the parameters leave unused
                continue
            shape = (-1,) + (1,) * (np.ndim(new) - 1)
            changes[name] = np.where(dead.reshape(shape), quiet, np.where(lost.reshape(shape), old, new))
        return replace(state, **changes)

    def new_stage(self) -> None:
        """Forget the broadcasts in flight: a stage starts from the controller's initial state."""
        self._history.clear()

    def heard(self, state):
        """The state the controller acts on: with latency, its broadcast fields as delivered
        `delay_steps` world steps ago (the oldest kept until then), or only those of `late_fields`
        when that is set. Call once per world step."""
        if self.delay_steps == 0:
            return state
        self._history.append({name: getattr(state, name) for name in self.spec.broadcast_fields})
        late = self._history[0]
        if self.late_fields is not None:
            late = {name: value for name, value in late.items() if name in self.late_fields}
        return replace(state, **late)
