"""What several benchmarks share: run trials in a local process pool, or in this process, and end
on bad input as the CLI does.

    from pool import map_jobs          # benchmarks/pool.py (the scripts run with benchmarks/ on sys.path)
    rows = map_jobs(run_trial, jobs, workers)
    run_main(main)                     # a script's entry point
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable, Iterable


def map_jobs(fn: Callable[[Any], Any], jobs: Iterable[Any], workers: int) -> list:
    """[fn(job) for job in jobs], in a pool of `workers` processes when workers > 1; results in job order."""
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            return list(pool.map(fn, jobs))
    return [fn(j) for j in jobs]


def run_main(main: Callable[[], Any]) -> None:
    """Exit with a benchmark's ``main()`` (its int, else 0); bad input (an `InputError`: a key, a value, a file, also from a
    worker process) ends as one ``error:`` line on stderr and exit 2 instead of a traceback."""
    from swarm_bullet.errors import InputError

    try:
        code = main()
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    sys.exit(code if isinstance(code, int) else 0)


def key_values(items: list[str], option: str = "--set") -> dict:
    """KEY=VALUE strings (VALUE in JSON, or a bare string) as a dict; InputError on an item without KEY=."""
    from swarm_bullet.errors import InputError

    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise InputError(f"{option} takes KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out
