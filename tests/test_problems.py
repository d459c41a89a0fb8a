"""Problem records: key paths from the parser and the planner, ``Problems.scoped``,
``ConfigError.problems`` and ``grcfbs check``."""

from __future__ import annotations

import json
import pickle
import tomllib
from pathlib import Path

import pytest

from pipeline.cli import EXIT_BAD_INPUT, EXIT_OK, main
from pipeline.config import config_from_document, load_config
from pipeline.errors import ConfigError
from pipeline.plan import prepare
from pipeline.problems import Problem, Problems
from pipeline.resources import data_path

CHAIN = data_path("lumped_chain.toml")


def _broken(tmp_path: Path) -> Path:
    """``lumped_chain.toml`` with a load-time problem in each of two entries."""
    text = CHAIN.read_text()
    text = text.replace("lines = 600", 'lines = "many"')
    text = text.replace('name = "frame"\nmodel = "lumped"', 'name = "frame"\nmodel = "modal"')
    path = tmp_path / "broken.toml"
    path.write_text(text)
    return path


def test_a_problem_reads_as_its_path_and_message():
    assert str(Problem("coupling.methods[1]", "unknown")) == "coupling.methods[1]: unknown"
    assert str(Problem("", "not valid TOML")) == "not valid TOML"
    found = Problems()
    found.add("a", "one")
    found.add("b", "two")
    assert found.text("heading:") == "heading:\n  a: one\n  b: two"


def test_scoped_problems_reach_the_caller_also_on_return_or_raise():
    problems = Problems()
    problems.add("before", "kept")

    def check(fail: str) -> bool:
        with problems.scoped() as found:
            found.add("inside", fail)
            if fail == "return":
                return False
            if fail == "raise":
                raise ValueError(fail)
        return not found

    assert check("return") is False
    with pytest.raises(ValueError):
        check("raise")
    with problems.scoped() as empty:
        pass
    assert not empty
    assert [(p.path, p.message) for p in problems] == [
        ("before", "kept"),
        ("inside", "return"),
        ("inside", "raise"),
    ]


def test_config_error_carries_its_problems_with_key_paths(tmp_path):
    with pytest.raises(ConfigError) as raised:
        load_config(_broken(tmp_path))
    paths = [p.path for p in raised.value.problems]
    assert "frequency.lines" in paths
    assert "substructures[1].masses" in paths  # a lumped key on a modal entry
    assert all(str(p) in str(raised.value) for p in raised.value.problems)
    copied = pickle.loads(pickle.dumps(raised.value))  # a Dask worker's error comes back
    assert copied.problems == raised.value.problems and str(copied) == str(raised.value)


def _spring(document):
    document["substructures"][0]["springs"][0] = ["e_f", "m_f", -1.0]


def _interface(document):
    document["coupling"]["interfaces"][0] = ["m_f", "nowhere"]


@pytest.mark.parametrize(
    "edit, key", [(_spring, "substructures[0].springs[0]"), (_interface, "coupling.interfaces[0]")]
)
def test_the_planner_s_problems_have_key_paths_too(edit, key):
    document = tomllib.loads(CHAIN.read_text())
    edit(document)
    with pytest.raises(ConfigError) as raised:
        prepare(config_from_document(document, CHAIN))
    assert [p.path for p in raised.value.problems] == [key]


def test_check_says_valid_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["check", str(CHAIN)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "valid: 3 substructures, 600 lines, methods lm-fbs, jetmundsen" in out
    assert main(["check", str(data_path("half_car_sweep.toml"))]) == EXIT_OK
    assert "valid: a sweep of" in capsys.readouterr().out
    assert main(["check", "--json", str(CHAIN)]) == EXIT_OK
    assert json.loads(capsys.readouterr().out) == {
        "config": str(CHAIN),
        "valid": True,
        "problems": [],
    }
    assert list(tmp_path.iterdir()) == []  # no reports/ folder


def test_check_lists_every_problem_as_records(tmp_path, capsys):
    path = _broken(tmp_path)
    assert main(["check", "--json", str(path)]) == EXIT_BAD_INPUT
    verdict = json.loads(capsys.readouterr().out)
    assert verdict["valid"] is False and verdict["config"] == str(path)
    with pytest.raises(ConfigError) as raised:
        load_config(path)
    assert verdict["problems"] == [
        {"path": p.path, "message": p.message} for p in raised.value.problems
    ]
    # without --json: the message on stderr, as run gives it
    assert main(["check", str(path)]) == EXIT_BAD_INPUT
    assert "frequency.lines: expected int" in capsys.readouterr().err


def test_check_of_a_file_that_is_not_toml_is_one_record(tmp_path, capsys):
    path = tmp_path / "study.toml"
    path.write_text("[study\n")
    assert main(["check", "--json", str(path)]) == EXIT_BAD_INPUT
    (problem,) = json.loads(capsys.readouterr().out)["problems"]
    assert problem["path"] == "" and "not valid TOML" in problem["message"]
