"""Every example in the documentation is one a user can copy: a TOML scenario validates, a sweep's
whole grid validates, a [robot] table has only keys the robot table accepts, and a Python block runs
as written (in a fresh folder)."""

import re
import tomllib
from pathlib import Path

import pytest

from swarm_bullet.robots import RobotTable
from swarm_bullet.scenario import parse_scenario
from swarm_bullet.sweep import load_sweep
from swarm_bullet.validation import build

ROOT = Path(__file__).resolve().parents[1]
DOC_FILES = sorted((ROOT / "docs").glob("*.md"))
BLOCK = re.compile(r"^```(toml|python)\n(.*?)^```", re.S | re.M)


def _examples():
    for path in DOC_FILES:
        for k, match in enumerate(BLOCK.finditer(path.read_text(encoding="utf-8"))):
            yield pytest.param(match.group(1), match.group(2), id=f"{path.name}-{k}-{match.group(1)}")


def check_example(text: str, folder: Path) -> None:
    """Validate one TOML example as what it is: a sweep, a scenario, or a [robot] table."""
    data = tomllib.loads(text)
    if "grid" in data:
        (folder / "sweep.toml").write_text(text, encoding="utf-8")
        assert load_sweep(folder / "sweep.toml").trials()
    elif "swarm" in data:
        parse_scenario(data, str(folder / "scenario.toml"))
    else:
        assert set(data) == {"robot"}, f"an example that is neither a scenario nor a sweep: {sorted(data)}"
        build(RobotTable, data["robot"], src="example", where="robot.")


@pytest.mark.parametrize("kind, text", list(_examples()))
def test_every_example_validates_or_runs(tmp_path, monkeypatch, kind, text):
    if kind == "toml":
        check_example(text, tmp_path)
    else:
        monkeypatch.chdir(tmp_path)
        exec(compile(text, "example", "exec"), {"__name__": "example"})


def test_the_checker_refuses_a_broken_example(tmp_path):
    from swarm_bullet.errors import InputError

    with pytest.raises(InputError, match="params.rho_0"):          # hungarian has no rho_0
        check_example('base = "small_star"\n[grid]\ncontroller = ["meanshift", "hungarian"]\n'
                      '"params.rho_0" = [0.4]\n', tmp_path)
    with pytest.raises(InputError, match="did you mean 'v_max'"):
        check_example('[robot]\nurdf = "r.urdf"\nv_mx = 1\n', tmp_path)
