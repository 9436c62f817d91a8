"""Load another checkout's swarm_bullet beside this one, for A/B benchmarks in one process.

    pkg = load_checkout("/tmp/old")          # DIR/swarm_bullet, e.g. from `git worktree add /tmp/old COMMIT`
    old_world = importlib.import_module(pkg.__name__ + ".worlds.bullet")

Both versions then run alternately under the same machine load, so their ratio means something even
when single timings on a shared machine swing by +-30 %.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path


def load_checkout(path: str, name: str = "swarm_bullet_baseline", need: str = "__init__.py"):
    """The swarm_bullet package under `path`, imported as `name` (so it does not shadow this one)."""
    root = Path(path).resolve() / "swarm_bullet"
    if not (root / need).is_file():
        raise SystemExit(f"--baseline: no swarm_bullet/{need} under {path}")
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, root / "__init__.py",
                                                  submodule_search_locations=[str(root)])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules[name] = pkg
    spec.loader.exec_module(pkg)
    return pkg
