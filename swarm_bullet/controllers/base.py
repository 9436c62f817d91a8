"""What every controller gets and gives: one signature for the paper's law and every baseline.

A controller is a pure function of what the robots sense, what they broadcast in the previous
control cycle (its `state`), and its parameters:

    velocities, new_state = controller.step(sensed, state, params, rng)

`sensed.positions[i]` is what robot i knows of itself; robot i may use `sensed.positions[j]` only for
neighbours within its sensing range r_s (controllers find them with scipy's cKDTree), and their
broadcasts only within `sensed.comm_range` when that is set. `state` holds per-robot broadcast
values (for `meanshift`, the hop counts of the last cycle).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any, Callable, Protocol

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Sensed:
    positions: np.ndarray      # (n, 2) m, as sensed (noise, if any, already applied)
    targets: np.ndarray        # (m, 2) m, the target set Q (known to every robot: Algorithm 1's input)
    dt: float                  # s, control period (the paper's Delta t in (17))
    t: float = 0.0             # s, time since the stage started
    active: np.ndarray | None = None  # (n,) bool; inactive robots are failed: they do not move
    # m, broadcasts reach only robots this close (None: every robot in sensing range is heard); a
    # neighbour beyond it is still sensed, but its broadcast fields read as never heard from
    comm_range: float | None = None


class Controller(Protocol):
    name: str
    params_type: type
    presets: dict[str, Any]

    def init(self, n: int, targets: np.ndarray, params: Any, rng: np.random.Generator) -> Any: ...

    def step(self, sensed: Sensed, state: Any, params: Any,
             rng: np.random.Generator) -> tuple[np.ndarray, Any]: ...


@dataclass(frozen=True)
class ControllerSpec:
    """A registered controller: its functions and its parameter presets."""

    name: str
    params_type: type
    presets: dict[str, Any]
    init: Callable[..., Any]
    step: Callable[..., tuple[np.ndarray, Any]]
    make_params: Callable[..., Any] | None = None  # (preset, overrides) -> params; InputError on bad keys
    broadcast_fields: tuple[str, ...] = ()    # per-robot state fields that neighbours receive (message loss)
    # (name, last commit that has it) of each parameter removed from params_type (check_not_removed)
    removed_params: tuple[tuple[str, str], ...] = ()


def check_not_removed(keys: Any, removed: tuple[tuple[str, str], ...], where: str = "") -> None:
    """Refuse a parameter that was an experimental prototype and is removed, naming the last commit that has it
    (a did-you-mean hint would point at an unrelated parameter); `where`: the message's prefix, e.g. "FILE: "."""
    last = dict(removed)
    for key in keys:
        if key in last:
            raise InputError(f"{where}params.{key} was an experimental prototype, removed (last in commit "
                             f"{last[key]}; docs/controller.md)")


def make_params_for(name: str, cls: type, presets: dict[str, Any], removed: tuple[tuple[str, str], ...] = ()):
    """A make_params(preset, overrides) for a parameter dataclass; InputError on unknown keys (and on the
    `removed` ones, check_not_removed)."""

    def make_params(preset: str = "paper-sim", overrides: dict[str, Any] | None = None):
        if preset not in presets:
            raise InputError(f"{name} preset must be one of {sorted(presets)}, got {preset!r}")
        overrides = dict(overrides or {})
        check_not_removed(overrides, removed)
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise InputError(f"unknown {name} parameter(s) {unknown}; accepted: {sorted(names)}")
        try:
            return replace(presets[preset], **overrides)
        except TypeError as exc:
            raise InputError(f"bad {name} parameter: {exc}") from None

    return make_params
