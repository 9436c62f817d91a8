"""A scenario that sets a [params] key of a removed prototype (meanshift.REMOVED_PARAMS) is refused like any
bad input (one `error:` line, exit 2, no output), with a message that names the last commit that has it
instead of a did-you-mean hint to an unrelated parameter."""

from dataclasses import fields

import pytest

from swarm_bullet import cli
from swarm_bullet.controllers import CONTROLLERS
from swarm_bullet.controllers import meanshift as ms
from swarm_bullet.errors import InputError
from test_bad_input import GOOD, assert_clean_failure

REMOVED = [name for name, _ in ms.REMOVED_PARAMS]


def _old_scenario(folder, key, value):
    (folder / "old.toml").write_text(GOOD + f"[params]\n{key} = {value}\n")


@pytest.mark.parametrize("key", REMOVED)
def test_a_removed_prototype_key_is_refused_with_its_last_commit(tmp_path, capsys, monkeypatch, key):
    monkeypatch.chdir(tmp_path)
    _old_scenario(tmp_path, key, "1")
    status = cli.main(["run", "old.toml", "--out", "out"])
    err = capsys.readouterr().err
    assert_clean_failure(status, err, "", tmp_path / "out")
    assert err.strip() == (f"error: old.toml: params.{key} was an experimental prototype, removed (last in commit "
                           "5b656a4; docs/controller.md)")


def test_the_removed_names_are_no_fields_and_the_live_ones_still_load(tmp_path, capsys, monkeypatch):
    live = {f.name for f in fields(ms.MeanShiftParams)}
    assert REMOVED and not live & set(REMOVED)
    assert CONTROLLERS["meanshift"].removed_params == ms.REMOVED_PARAMS
    with pytest.raises(InputError, match="params.vacancy_poison was an experimental prototype, removed"):
        ms.make_params("paper-sim", {"vacancy_poison": True})
    assert ms.make_params("paper-sim", {"hold_radius": 0.02}).hold_radius == 0.02
    monkeypatch.chdir(tmp_path)                                             # a misspelt live key: did-you-mean
    _old_scenario(tmp_path, "hold_radiu", "0.02")
    assert cli.main(["run", "old.toml", "--out", "out"]) == 2
    assert "did you mean 'hold_radius'?" in capsys.readouterr().err
