"""Study factors that set a whole table (``field = "limits"``), labels, list-valued levels."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

import exoctl

pytest.importorskip("pyarrow")

BASE = "[base]\ncontroller = 'csmc'\nduration = 0.3\n"


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "study.toml"
    path.write_text(BASE + textwrap.dedent(text), encoding="utf-8")
    return path


def test_table_levels_set_the_whole_table_and_labels_name_them(tmp_path: Path) -> None:
    study = exoctl.Study.load(
        write(
            tmp_path,
            """
            [[factors]]
            field = "limits"
            labels = ["none", "weak"]
            choice = [{}, {max_torque = [20.0, 20.0]}]
            """,
        )
    )
    assert study.columns == ("limits", "replicate")
    none, weak = (exoctl.Scenario.from_dict(study.run_doc(study.run_values(j))) for j in (0, 1))
    assert none.limits == exoctl.LimitsSpec()
    assert weak.limits == exoctl.LimitsSpec(max_torque=(20.0, 20.0))
    res = exoctl.run_study(study, tmp_path / "out", quiet=True)
    df = res.to_pandas()
    assert df["limits"].tolist() == ["none", "weak"]
    assert df["saturated"].iloc[0] == 0.0 and df["saturated"].iloc[1] > 0.0
    assert df["hip_peak_tau"].iloc[1] == pytest.approx(20.0)


def test_list_levels_without_labels_are_written_as_json(tmp_path: Path) -> None:
    study = exoctl.Study.load(
        write(
            tmp_path,
            """
            [[factors]]
            fields = ["limits.max_torque", "limits.max_rate"]
            zip = [[[30.0, 30.0], [1e3, 1e3]], [[50.0, 50.0], [2e3, 2e3]]]
            """,
        )
    )
    df = exoctl.run_study(study, tmp_path / "out", quiet=True).to_pandas()
    assert df["limits.max_torque"].tolist() == ["[30.0, 30.0]", "[50.0, 50.0]"]
    assert df["limits.max_rate"].tolist() == ["[1000.0, 1000.0]", "[2000.0, 2000.0]"]
    assert (df["outcome"] == "ok").all()


@pytest.mark.parametrize(
    ("factor", "match"),
    [
        ("field = 'limits'\ngrid = [1.0]\n", "is a table; name one of its fields"),
        ("field = 'limits'\nchoice = [1.0]\n", "each level must be a table"),
        ("field = 'controller'\nchoice = ['csmc']\nlabels = ['a', 'b']\n", "labels must be 1"),
        ("field = 'controller'\nchoice = ['csmc', 'ftsmc']\nlabels = ['a', 'a']\n", "distinct"),
        ("field = 'params.q_c'\ngrid = [1.0]\nlabels = ['a']\n", "labels apply to choice"),
        (
            "field = 'limits'\nchoice = [{max_torque = [0.0, 1.0]}]\n",
            r"factor 1 \(field 'limits'\).*max_torque",
        ),
    ],
)
def test_bad_table_factors_are_config_errors(tmp_path: Path, factor: str, match: str) -> None:
    with pytest.raises(exoctl.ConfigError, match=match):
        exoctl.Study.load(write(tmp_path, "[[factors]]\n" + factor))
