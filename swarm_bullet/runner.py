"""The headless scenario runner: scenario -> world <-> controller -> recorder -> metrics/plots.

One control cycle: every robot senses (positions from the world), the controller computes the
commands from that and last cycle's broadcasts, the world holds them for dt. A stage ends as in the
paper's experiment: as soon as every robot is within `tolerance` of a distinct target (M2), all
robots get a stop command and the next stage starts from where they are.

The runner asks the world only what it can do (`senses_contacts`, `can_freeze`, through the fault
injector), never which world it is; the world comes from the registry `worlds.WORLDS`. With clock
jitter the world integrates at a finer step and each robot updates its command at its own ticks
(`faults_injector.ControlClock`).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from .controllers import CONTROLLERS, Sensed
from .errors import InputError
from .faults import check_faults
from .faults_injector import FaultInjector
from .metrics import bottleneck_time, convergence_rate, formation_complete, matching_cost, min_pair_distance
from .placement import start_positions
from .recording import Recording, write_outputs
from .scenario import Scenario, controller_params
from .shapes import make_shape
from .worlds import WORLDS

__all__ = ["run_scenario", "write_outputs", "Recording", "make_world"]


def make_world(scenario: Scenario, gui: bool = False, dt: float | None = None):
    """The world a scenario names, from the registry (`dt`: its integration step; default the
    control period). `gui` needs a world that has one."""
    entry = WORLDS[scenario.world]
    if gui and not entry.cls.has_gui:
        raise InputError(f"{scenario.source}: --gui needs a world with a window; the {scenario.world} world has none")
    return entry.create(scenario, dt=dt, gui=gui)


@dataclass
class _Run:
    """What every stage of one run shares."""

    scenario: Scenario
    spec: Any                   # the ControllerSpec
    params: Any                 # the controller's parameters
    faults: FaultInjector
    rec: Recording
    stop_period: bool           # hold a stop command for one period after M2 (robots with mass)
    step_dt: float              # the world's integration step (dt, or dt / k with clock jitter)
    record_steps: int           # world steps between recorded frames


@dataclass
class _Stage:
    """One stage in progress."""

    index: int
    targets: np.ndarray
    tree: cKDTree
    initial_cost: float
    lower_bound: float
    state: Any
    initial: Any                # the controller's initial state (reboots start from it)
    silent: Any                 # a robot never heard from
    rng: np.random.Generator
    t0: float
    min_dist: float
    contacts: int | None


def _progress(total: float, desc: str, enabled: bool):
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, desc=desc, unit="sim s", disable=not enabled, leave=False,
                bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} sim s (timeout) [{elapsed}<{remaining}{postfix}]")


def run_scenario(scenario: Scenario, *, progress: bool | None = None, gui: bool = False) -> tuple[dict, Recording]:
    """Run every stage of a scenario; return the summary (as written to summary.json) and the recording."""
    if progress is None:
        progress = sys.stderr.isatty()
    run = _prepare(scenario)
    shapes = [make_shape(st.shape, st.targets or scenario.n, st.spacing) for st in scenario.stages]  # validates first
    wall_start = time.perf_counter()
    world = make_world(scenario, gui=gui, dt=run.step_dt)
    stage_summaries = []
    try:
        for s_idx, (stage, shape) in enumerate(zip(scenario.stages, shapes)):
            st = _start_stage(run, world, s_idx, shape)
            converged_at, final = _control_loop(run, world, st, stage, progress)
            run.rec.failed.append(~run.faults.active)
            if converged_at is not None and run.stop_period:
                world.step(np.zeros((scenario.n, 2)))                      # the stop command
            stage_summaries.append(_stage_summary(run, world, st, stage, converged_at, final))
        run.rec.failed_at = run.faults.failed_at.copy()
    finally:
        world.close()
    return _summary(run, stage_summaries, time.perf_counter() - wall_start), run.rec


def _prepare(scenario: Scenario) -> _Run:
    """The controller, its parameters, the faults and the world's step: everything checked before
    any world is made."""
    spec = CONTROLLERS[scenario.controller]
    params = controller_params(scenario)
    check_faults(scenario.faults, scenario.source, min(st.timeout for st in scenario.stages))
    faults = FaultInjector(scenario.faults, scenario.n, scenario.seed, scenario.dt, spec, scenario.source,
                           scenario.controller)
    step_dt = faults.clock.step_dt
    return _Run(scenario=scenario, spec=spec, params=params, faults=faults, rec=Recording(),
                stop_period=WORLDS[scenario.world].stop_period, step_dt=step_dt,
                record_steps=max(1, round(scenario.record_every / step_dt)))


def _start_stage(run: _Run, world, s_idx: int, shape) -> _Stage:
    """Targets, the start (placed at the first stage), M1's reference and the bound, fresh state."""
    sc, n = run.scenario, run.scenario.n
    targets = shape.targets
    run.rec.targets.append(targets)
    run.rec.outlines.append(shape.outline)
    if s_idx == 0:
        p0, h0 = start_positions(targets, n, sc.seed, sc.start, margin=sc.margin)
        world.reset(p0, h0)
    rng = np.random.default_rng([sc.seed, s_idx])
    start = world.positions
    initial = run.spec.init(n, targets, run.params, rng)
    return _Stage(
        index=s_idx, targets=targets, tree=cKDTree(targets), initial_cost=matching_cost(start, targets),
        lower_bound=bottleneck_time(start, targets, run.params.v_max, sc.stages[s_idx].tolerance),
        state=initial, initial=initial,
        silent=run.spec.init(n, targets, run.params, np.random.default_rng(0)),
        rng=rng, t0=world.time, min_dist=min_pair_distance(start),
        contacts=0 if world.senses_contacts else None)


def _control_loop(run: _Run, world, st: _Stage, stage, progress: bool) -> tuple[float | None, np.ndarray]:
    """Run one stage until M2 or its timeout; returns (M2 in s or None, positions at the end)."""
    sc, faults, h = run.scenario, run.faults, run.step_dt
    max_steps = int(math.ceil(stage.timeout / h - 1e-9))
    sensed_dt = faults.clock.hold
    commands = np.zeros((sc.n, 2))
    faults.new_stage()
    bar = _progress(stage.timeout, f"{sc.name} stage {st.index + 1}/{len(sc.stages)} {stage.shape}", progress)
    converged_at = None
    for k in range(max_steps + 1):
        faults.fail_due(world.time, world)
        st.state = faults.reboot_due(world.time, st.state, st.initial)
        positions = world.positions
        done = formation_complete(positions, st.targets, stage.tolerance, stage.spacing, faults.active, st.tree)
        if k % run.record_steps == 0 or done or k == max_steps:
            run.rec.frame(world.time, st.index, positions, world.headings, st.targets, st.tree, st.initial_cost,
                          st.min_dist, stage.tolerance)
            if bar is not None:                                             # the timeout is the bar's end: say how far
                row = run.rec.rows[-1]                                      # the formation is (M2 needs all n on)
                bar.set_postfix_str(f"{row['on_target']}/{sc.n} on targets, M1 {100 * row['m1']:.1f} %", refresh=False)
        if done:
            converged_at = k * h
            break
        if k == max_steps:
            break
        heard = faults.heard(st.state)
        ticking = faults.clock.due(world.time)
        if ticking is None or ticking.any():
            sensed = Sensed(faults.sense(positions), st.targets, sensed_dt, k * h, faults.active.copy(),
                            sc.faults.comm_range)
            velocities, new_state = run.spec.step(sensed, heard, run.params, st.rng)
            st.state = faults.deliver(st.state, new_state, st.silent, ticking)
            commands = velocities if ticking is None else np.where(ticking[:, None], velocities, commands)
        world.step(np.where(faults.active[:, None], commands, 0.0))          # failed robots stop dead
        _sense_contacts(run, world, st)
        if bar is not None:
            bar.update(h)
    if bar is not None:
        bar.close()
    return converged_at, positions                                           # at M2 (or the timeout)


def _sense_contacts(run: _Run, world, st: _Stage) -> None:
    """Count and record the contacts of the last step, and the smallest distance so far."""
    new_contacts = world.contacts()
    if new_contacts:
        st.contacts += len(new_contacts)
        run.rec.contacts.extend((c.t, st.index, c.i, c.j) for c in new_contacts)
    st.min_dist = min(st.min_dist, min_pair_distance(world.positions))


def _stage_summary(run: _Run, world, st: _Stage, stage, converged_at: float | None, final: np.ndarray) -> dict:
    return {
        "shape": stage.shape,
        "spacing": stage.spacing,
        "converged": converged_at is not None,
        "convergence_time_s": None if converged_at is None else round(converged_at, 6),
        "final_m1": round(convergence_rate(final, st.targets, st.initial_cost), 6),
        "min_pair_distance_m": round(st.min_dist, 6),
        "robot_contacts": st.contacts,
        "lower_bound_s": round(st.lower_bound, 6),
        "m2_over_bound": None if converged_at is None or st.lower_bound <= 0 else round(converged_at / st.lower_bound, 4),
        "sim_time_s": round(world.time - st.t0, 6),
        "targets": len(st.targets),
        "failed_robots": int((~run.faults.active).sum()),
    }


def _summary(run: _Run, stages: list[dict], wall_time: float) -> dict:
    sc = run.scenario
    return {
        "name": sc.name,
        "seed": sc.seed,
        "world": sc.world,
        "robot": sc.robot.name,
        "robot_profile": sc.robot.describe(),
        "controller": sc.controller,
        "preset": sc.preset,
        "n": sc.n,
        "dt": sc.dt,
        "start": sc.start,
        "converged": all(s["converged"] for s in stages),
        "sim_time_s": round(sum(s["sim_time_s"] for s in stages), 6),
        "wall_time_s": round(wall_time, 3),
        "params": asdict(run.params),
        "faults": asdict(sc.faults),
        "stages": stages,
    }
