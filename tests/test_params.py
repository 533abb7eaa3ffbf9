"""Controller parameters explained: the core's table, ``exoctl params``, the stub, and
case-insensitive controller names."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import exoctl
from exoctl import _core, cli
from exoctl.parameters import format_params

NAMES = ("csmc", "ftsmc", "afoftsmc")


@pytest.mark.parametrize("name", NAMES)
def test_every_parameter_has_default_unit_meaning_and_equation(name: str) -> None:
    rows = exoctl.controller_params(name)
    defaults = exoctl.controller_defaults(name)
    # One table: the same names, order and defaults as controller_defaults.
    assert [r["name"] for r in rows] == list(defaults)
    for row in rows:
        assert set(row) == {"name", "default", "unit", "meaning", "equation"}
        assert row["default"] == defaults[row["name"]]
        assert row["unit"] and row["meaning"] and "\n" not in row["meaning"]
        assert re.fullmatch(r"\(\d+\)(, \(\d+\))*", row["equation"]), row


def test_the_reaching_law_parameters_cite_eq_19() -> None:
    rows = {r["name"]: r for r in exoctl.controller_params("afoftsmc")}
    for name in ("sigma", "delta", "m", "alpha", "eps"):
        assert rows[name]["equation"] == "(19)"
    assert rows["sigma"]["unit"] == "1/s"
    assert rows["eps"]["unit"] == "rad/s"  # same unit as s, since P depends on s/eps
    assert rows["memory"]["unit"] == "samples"
    assert "not in the paper" in rows["memory"]["meaning"]


@pytest.mark.parametrize("spelling", ["AFOFTSMC", "Afoftsmc", "afoftsmc"])
def test_controller_names_are_case_insensitive(spelling: str) -> None:
    assert exoctl.controller_defaults(spelling) == exoctl.controller_defaults("afoftsmc")
    assert exoctl.controller_params(spelling) == exoctl.controller_params("afoftsmc")
    assert exoctl.Controller(spelling).name == "afoftsmc"
    _core.check_controller(spelling, {"sigma": 1.0})
    sc = exoctl.Scenario.paper().replace(controller=spelling, params={"sigma": 1.0})
    assert sc.controller == "afoftsmc"
    assert exoctl.Scenario.from_toml(sc.to_toml()) == sc


def test_unknown_names_keep_the_users_spelling() -> None:
    with pytest.raises(exoctl.ConfigError, match="unknown controller `Nope`"):
        exoctl.controller_params("Nope")
    with pytest.raises(exoctl.ConfigError, match="for controller `csmc`"):
        exoctl.Controller("CSMC", {"sigma": 1.0})
    with pytest.raises(exoctl.ConfigError, match=r"Scenario\.controller must be one of"):
        exoctl.Scenario(controller="PID")


def test_exoctl_params_prints_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["params", "AFOFTSMC"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0] == "afoftsmc: 12 parameters (per-joint values are [hip, knee])"
    assert lines[1].split() == ["parameter", "default", "unit", "paper", "eq.", "meaning"]
    for row, line in zip(exoctl.controller_params("afoftsmc"), lines[2:], strict=True):
        assert line.startswith(row["name"] + " ")
        assert line.endswith(row["meaning"])
        assert f"  {row['unit']}  " in line and f"  {row['equation']}  " in line
    sigma = next(line for line in lines if line.startswith("sigma "))
    assert sigma.split()[:5] == ["sigma", "[0.6,", "0.6]", "1/s", "(19)"]


def test_exoctl_params_without_a_name_prints_all_three(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["params"]) == 0
    out = capsys.readouterr().out
    assert out == "\n\n".join(format_params(n) for n in NAMES) + "\n"


def test_exoctl_params_rejects_an_unknown_controller(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["params", "pid"]) == cli.EXIT_BAD_INPUT
    assert "unknown controller `pid`" in capsys.readouterr().err


def _stub_docstring(function: str) -> str:
    stub = Path(_core.__file__).with_name("_core.pyi")
    if not stub.exists():  # an editable install keeps the stub beside the sources
        stub = Path(exoctl.__file__).with_name("_core.pyi")
    tree = ast.parse(stub.read_text(encoding="utf-8"))
    node = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == function)
    doc = ast.get_docstring(node)
    assert doc is not None
    return doc


def test_stub_docstring_lists_the_cores_table() -> None:
    # The stub is hand-written; this keeps its parameter list equal to the core's table.
    expected = []
    for name in NAMES:
        expected.append(name)
        for row in exoctl.controller_params(name):
            expected.append(f"    ``{row['name']}`` : {row['unit']}, eq. {row['equation']}")
            expected.append(f"        {row['meaning']}")
    doc = _stub_docstring("controller_defaults")
    assert "\n".join(expected) in doc
