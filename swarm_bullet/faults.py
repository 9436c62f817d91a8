"""The scenario's [faults]: what goes wrong on real robots, all off by default and all seeded.

Every option is a field with its own `rule(...)` (type and range, checked by `validation.build`);
`parse_faults` adds the checks that need more than one value (the failure and reboot lists, the
burst channel's feasibility). How each fault acts is in `swarm_bullet.faults_injector`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from .errors import InputError
from .validation import build, check_keys, rule
from .validation import number as _number


#: the shortest radio, in target spacings, a scenario accepts (faults.comm_range): robots on neighbouring
#: lattice targets must hear each other, or no hop count (7) and no vacancy report crosses the lattice. The
#: law converges at 1.0 and 1.2 x spacing, slower (docs/controller.md, "A radio shorter than r_s")
MIN_COMM_SPACINGS = 1.0


@dataclass(frozen=True)
class RobotFailure:
    t: float                          # s of simulated time since the run started
    count: int                        # robots that stop dead then (chosen by the seed among the working ones)


@dataclass(frozen=True)
class RobotReboot:
    t: float                          # s of simulated time since the run started
    count: int                        # working robots (chosen by the seed) whose controller restarts then


@dataclass(frozen=True)
class Faults:
    """Failure modes a real swarm meets; all off by default (scenario section [faults])."""

    robot_failures: tuple[RobotFailure, ...] = ()
    localisation_noise: float = rule(0.0, lo=0.0, hi=100.0, help="m, Gaussian sigma on every sensed position, per robot per cycle")
    message_loss: float = rule(0.0, lo=0.0, hi=1.0, hi_open=True,
                               help="the probability that a robot's broadcast of a cycle is lost")
    actuator_noise: float = rule(0.0, lo=0.0, hi=1.0, help="relative sigma on commanded velocities (kinematic) or wheel speeds")
    latency: float = rule(0.0, lo=0.0, help="s before a broadcast reaches the neighbours, rounded up to whole periods")
    clock_jitter: float = rule(0.0, lo=0.0, hi=0.9, hi_open=True,
                               help="each robot's control period is dt (1 + u), u ~ U(-j, j)")
    comm_range: float | None = rule(None, lo=0.0, lo_open=True,
                                    help="m, broadcasts reach only robots this close (unset: the sensing range)")
    loss_burst: float | None = rule(None, lo=1.0,
                                    help="mean length in cycles of a burst of lost broadcasts (Gilbert-Elliott)")
    localisation_bias: float = rule(0.0, lo=0.0, help="m, a constant offset per robot on its sensed position")
    robot_reboots: tuple[RobotReboot, ...] = ()

    @property
    def any(self) -> bool:
        return any(getattr(self, f.name) != f.default for f in fields(self))


_EVENT_KEYS = {"t", "count", "fraction"}


def _events(table: dict, key: str, n: int, src: str) -> list[tuple[float, int]]:
    """A list of {t = s, count = k} or {t = s, fraction = f} tables -> sorted (t, count)."""
    raw = table.get(key, [])
    if not isinstance(raw, list):
        raise InputError(f"{src}: faults.{key} must be a list of {{t = s, count = k}} or {{t = s, fraction = f}}")
    events = []
    for idx, item in enumerate(raw):
        where = f"faults.{key}[{idx}]"
        if not isinstance(item, dict):
            raise InputError(f"{src}: {where} must be a table {{t = s, count = k}}")
        check_keys(f"{where}.", item, _EVENT_KEYS, src)
        if "t" not in item or ("count" in item) == ("fraction" in item):
            raise InputError(f"{src}: {where} needs t and exactly one of count or fraction")
        t = float(_number(src, f"{where}.t", item["t"], positive=False))
        if t < 0:
            raise InputError(f"{src}: {where}.t must be >= 0, got {t}")
        if "count" in item:
            count = int(_number(src, f"{where}.count", item["count"], integer=True))
        else:
            fraction = float(_number(src, f"{where}.fraction", item["fraction"]))
            if fraction > 1:
                raise InputError(f"{src}: {where}.fraction must be <= 1, got {fraction}")
            count = max(1, int(round(fraction * n)))
        if count > n:
            raise InputError(f"{src}: {where}.count must be <= swarm.n ({n}), got {count}")
        events.append((t, count))
    return sorted(events)


def parse_faults(table: Any, n: int, src: str, *, timeout: float | None = None) -> Faults:
    """Validate a [faults] table for a swarm of n robots. `timeout`: the shortest stage timeout, s
    (a latency longer than it is refused)."""
    if not isinstance(table, dict):
        raise InputError(f"{src}: [faults] must be a table")
    failures = []
    for t, count in _events(table, "robot_failures", n, src):
        if count >= n:
            raise InputError(f"{src}: faults.robot_failures would fail {count} of {n} robots; at least one must keep working")
        failures.append(RobotFailure(t, count))
    reboots = tuple(RobotReboot(t, count) for t, count in _events(table, "robot_reboots", n, src))
    values = {k: v for k, v in table.items() if k not in ("robot_failures", "robot_reboots")}
    loss = values.get("message_loss")
    if isinstance(loss, (int, float)) and not isinstance(loss, bool) and loss >= 1:
        raise InputError(f"{src}: faults.message_loss is a probability < 1, got {loss}")
    faults = build(Faults, values, src=src, where="faults.")
    return check_faults(Faults(**{**{f.name: getattr(faults, f.name) for f in fields(faults)},
                                  "robot_failures": tuple(failures), "robot_reboots": reboots}), src, timeout)


def check_faults(faults: Faults, src: str, timeout: float | None = None) -> Faults:
    """The checks on [faults] that need more than one value; returns `faults`."""
    if timeout is not None and faults.latency > timeout:
        raise InputError(f"{src}: faults.latency must be <= the stage timeout ({timeout:g} s), got {faults.latency}")
    if faults.loss_burst is not None:
        p, burst = faults.message_loss, faults.loss_burst
        if p <= 0:
            raise InputError(f"{src}: faults.loss_burst needs faults.message_loss > 0 (the long-run loss rate)")
        if p / (burst * (1.0 - p)) > 1.0:
            raise InputError(f"{src}: faults.loss_burst must be >= message_loss / (1 - message_loss) = "
                             f"{p / (1 - p):.3g} cycles for a loss rate of {p:g}, got {burst}")
    return faults
