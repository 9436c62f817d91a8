"""Every benchmark script runs in its quick mode and ends with a JSON line (as examples are run as tests).

The scripts run in this process (runpy), so the package is imported once; each one's --quick mode
is a few seconds of work on small swarms.
"""

import json
import runpy
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
HELPERS = {"bullet_costs.py", "checkout.py", "pool.py", "ros_package.py"}   # imported by the scripts, not benchmarks
SCRIPTS = sorted(p.name for p in BENCHMARKS.glob("*.py") if p.name not in HELPERS)


def run_script(script, args, monkeypatch, tmp_path):
    """Run benchmarks/`script` with `args` as its command line, in this process and in `tmp_path` (any
    files it writes land there); returns its exit code (None when it returned without sys.exit)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "argv", [str(BENCHMARKS / script), *args])
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    try:
        runpy.run_path(str(BENCHMARKS / script), run_name="__main__")
    except SystemExit as exc:
        return exc.code
    return None


@pytest.mark.parametrize("script", SCRIPTS)
def test_benchmark_quick_mode_prints_a_json_line(script, monkeypatch, capsys, tmp_path):
    code = run_script(script, ["--quick"], monkeypatch, tmp_path)
    assert code in (None, 0), f"{script} --quick exited with {code}"
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip()]
    assert lines, f"{script} --quick printed nothing"
    record = json.loads(lines[-1])
    assert isinstance(record, dict) and record, f"{script}: the last line is not a JSON object"


@pytest.mark.parametrize("params, says", [
    ('{"explore_memory": 20}', "was an experimental prototype, removed"),
    ('{"rho_00": 0.5}', "did you mean 'rho_0'"),
    ('{"rho_0": "x"}', "params.rho_0 must be a number"),
    ("[1]", "--params must be a JSON object"),
])
def test_fig5_refuses_bad_params_before_any_trial(params, says, monkeypatch, capsys, tmp_path):
    code = run_script("fig5.py", ["--quick", "--params", params], monkeypatch, tmp_path)
    out = capsys.readouterr()
    assert code == 2
    assert out.out == "" and out.err.count("\n") == 1 and out.err.startswith("error: ") and says in out.err
    assert list(tmp_path.iterdir()) == []             # no box plot, nothing half-written


@pytest.mark.parametrize("script, args", [
    ("efficiency.py", ["--quick", "--params", '{"explore_memory": 20}']),
    ("faults.py", ["--quick", "--no-demo", "--params", '{"rho_0": -1}']),
    ("physics_speed.py", ["--formation", "--quick", "--set", "bogus=1"]),
])
def test_a_benchmark_given_bad_input_ends_with_one_error_line(script, args, monkeypatch, capsys, tmp_path):
    code = run_script(script, args, monkeypatch, tmp_path)
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err
