"""Studies: the study file, the design, the table, resume after SIGINT/SIGKILL, the CLI."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import exoctl
from exoctl.scenario import LegScale, LegSpec
from exoctl.study import engine, runner, spec

pa = pytest.importorskip("pyarrow")
pytest.importorskip("pandas")
pytest.importorskip("scipy")

ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def without_wall_time(table: pa.Table) -> bytes:
    """The table's bytes (Arrow IPC) without the one non-deterministic column."""
    sink = pa.BufferOutputStream()
    t = table.drop(["wall_time"]).replace_schema_metadata(None)
    with pa.ipc.new_stream(sink, t.schema) as w:
        w.write_table(t)
    return sink.getvalue().to_pybytes()


SMALL = """
    base = "paper"
    [study]
    name = "small"
    seed = 3
    samples = 4
    chunk_size = 3
    [[factors]]
    field = "controller"
    choice = ["csmc", "afoftsmc"]
    [[factors]]
    field = "true_leg.scale.mass"
    uniform = [0.8, 1.2]
    [[factors]]
    field = "duration"
    grid = [0.5]
"""

# --------------------------------------------------------------------------- LegScale


def test_leg_scale_multiplies_masses_lengths_and_inertias() -> None:
    base = LegSpec().build()
    leg = LegSpec(scale=LegScale(mass=1.2, length=0.9, inertia=1.1)).build()
    assert leg.m1 == pytest.approx(1.2 * base.m1) and leg.m2 == pytest.approx(1.2 * base.m2)
    assert leg.l1 == pytest.approx(0.9 * base.l1) and leg.lc2 == pytest.approx(0.9 * base.lc2)
    assert leg.i1 == pytest.approx(base.i1 * 1.2 * 0.9**2 * 1.1)
    assert leg.g == base.g
    assert LegSpec() == LegSpec(scale=LegScale())  # the identity is no scale
    assert "scale" not in exoctl.Scenario(leg=LegSpec(scale=LegScale())).to_dict()["leg"]


def test_leg_scale_round_trips_through_toml() -> None:
    sc = exoctl.Scenario.paper().replace(true_leg=LegSpec(scale=LegScale(mass=0.8)))
    again = exoctl.Scenario.from_toml(sc.to_toml())
    assert again == sc
    assert again.true_leg is not None and again.true_leg.scale.mass == 0.8


def test_leg_scale_rejects_bad_values_by_name() -> None:
    with pytest.raises(exoctl.ConfigError, match=r"\[true_leg\] .*`scale\.mass` = -1"):
        exoctl.Scenario.from_dict({"true_leg": {"scale": {"mass": -1.0}}})
    with pytest.raises(exoctl.ConfigError, match="unknown key 'weight'"):
        exoctl.Scenario.from_dict({"true_leg": {"scale": {"weight": 1.0}}})


# --------------------------------------------------------------------------- the study file


def test_issue_example_has_2000_runs_crossed_with_common_draws() -> None:
    study = exoctl.Study.load(ROOT / "examples/studies/mass-mc.toml")
    assert study.n_runs == 2000 and study.kind == "monte-carlo"
    first, second = study.run_values(0), study.run_values(1000)
    assert (first["controller"], second["controller"]) == ("csmc", "afoftsmc")
    # Both controllers see the same draws (paired comparison).
    for j in (0, 17, 999):
        a, b = study.run_values(j), study.run_values(1000 + j)
        assert a["true_leg.scale.mass"] == b["true_leg.scale.mass"]
    masses = np.array([study.run_values(j)["true_leg.scale.mass"] for j in range(1000)])
    assert 0.8 <= masses.min() < 0.81 and 1.19 < masses.max() <= 1.2


def test_draws_reproducible_and_independent_of_other_factors(tmp_path: Path) -> None:
    a = spec.Study.from_dict(
        {
            "study": {"seed": 5, "samples": 50},
            "factors": [
                {"field": "disturbance.amplitude", "normal": [5.0, 1.0]},
            ],
        }
    )
    b = spec.Study.from_dict(
        {
            "study": {"seed": 5, "samples": 50},
            "factors": [
                {"field": "params.memory", "grid": [10, 20]},
                {"field": "true_leg.scale.mass", "lognormal": [0.0, 0.1]},
                {"field": "disturbance.amplitude", "normal": [5.0, 1.0]},
            ],
        }
    )
    xa = [a.run_values(j)["disturbance.amplitude"] for j in range(50)]
    xb = [b.run_values(j)["disturbance.amplitude"] for j in range(50)]
    assert xa == xb
    assert xa != [
        spec.Study.from_dict(
            {
                "study": {"seed": 6, "samples": 50},
                "factors": [{"field": "disturbance.amplitude", "normal": [5.0, 1.0]}],
            }
        ).run_values(j)["disturbance.amplitude"]
        for j in range(50)
    ]


def test_every_factor_kind() -> None:
    study = spec.Study.from_dict(
        {
            "study": {"seed": 1, "samples": 8},
            "factors": [
                {"field": "params.q_c", "grid": {"logspace": [0.1, 10.0, 3]}},
                {
                    "fields": ["initial_error[1]", "initial_error[0]"],
                    "zip": [[0.05, 0.0], [0.0, 0.01]],
                },
                {"replicates": 2},
                {"field": "controller", "choice": ["csmc"]},
                {"field": "true_leg.scale.length", "normal": [1.0, 0.05], "truncate": [0.95, 1.05]},
                {"field": "disturbance.amplitude", "lhs": [0.0, 10.0]},
                {"field": "substeps", "lhs": [1, 4]},
            ],
        }
    )
    assert study.n_runs == 3 * 2 * 2 * 1 * 8
    rows = [study.run_values(j) for j in range(study.n_runs)]
    assert sorted({r["params.q_c"] for r in rows}) == pytest.approx([0.1, 1.0, 10.0])
    assert {(r["initial_error[1]"], r["initial_error[0]"]) for r in rows} == {
        (0.05, 0.0),
        (0.0, 0.01),
    }
    lengths = [r["true_leg.scale.length"] for r in rows]
    assert 0.95 <= min(lengths) and max(lengths) <= 1.05
    assert {r["substeps"] for r in rows} <= {1, 2, 3, 4}  # an integer field: rounded
    assert all(isinstance(r["substeps"], int) for r in rows)
    # Replicates draw independently; LHS puts one point in each of the 8 strata.
    rep0 = [r["disturbance.amplitude"] for r in rows[:8]]
    rep1 = [r["disturbance.amplitude"] for r in rows if r["replicate"] == 1][:8]
    assert rep0 != rep1
    assert sorted(int(x // 1.25) for x in rep0) == list(range(8))
    doc = study.run_doc(rows[9])
    assert doc["initial_error"][:2] == [rows[9]["initial_error[0]"], rows[9]["initial_error[1]"]]
    assert doc["true_leg"]["scale"]["length"] == rows[9]["true_leg.scale.length"]
    assert doc["leg"].get("scale") is None  # the nominal leg is unchanged
    # Each run's document copies the tables its factors set; the base stays as it was.
    base = json.dumps(study.base.to_dict(), sort_keys=True)
    other_row = next(r for r in rows if r["initial_error[1]"] != rows[9]["initial_error[1]"])
    other = study.run_doc(other_row)
    assert other["initial_error"] is not doc["initial_error"]
    assert other["initial_error"] != doc["initial_error"]
    assert json.dumps(study.base.to_dict(), sort_keys=True) == base
    assert json.dumps(study._doc, sort_keys=True) == base


def test_sobol_design_is_saltelli_layout() -> None:
    study = spec.Study.from_dict(
        {
            "study": {"samples": 4},
            "factors": [
                {"field": "disturbance.amplitude", "sobol": [0.0, 10.0]},
                {"field": "true_leg.scale.mass", "sobol": [0.8, 1.2]},
            ],
        }
    )
    assert study.n_runs == 4 * (2 + 2) and study.kind == "sobol"
    pts = np.array(
        [
            [study.run_values(j)[f] for f in ("disturbance.amplitude", "true_leg.scale.mass")]
            for j in range(study.n_runs)
        ]
    ).reshape(4, 4, 2)
    a, b = pts[:, 0], pts[:, 3]
    assert np.array_equal(pts[:, 1], np.c_[b[:, 0], a[:, 1]])
    assert np.array_equal(pts[:, 2], np.c_[a[:, 0], b[:, 1]])


@pytest.mark.parametrize(
    ("factor", "match"),
    [
        (
            {"field": "params.qc", "grid": [1.0]},
            r"factor 1 \(field 'params.qc'\).*did you mean 'params.q_c'",
        ),
        (
            {"field": "true_leg.scale.mas", "uniform": [0.8, 1.2]},
            r"did you mean 'true_leg.scale.mass'",
        ),
        ({"field": "disturbance.amplitude", "uniform": [2.0, 1.0]}, "lo < hi"),
        (
            {"field": "disturbance.amplitude", "grid": ["x"]},
            r"value 'x'.*amplitude must be a number",
        ),
        ({"field": "controller", "choice": ["pid"]}, r"value 'pid'.*controller"),
        ({"field": "params.memory", "grid": [1.5]}, "takes an integer"),
        ({"field": "disturbance.amplitude", "unifrom": [0, 1]}, "did you mean 'uniform'"),
        ({"field": "initial_error[7]", "grid": [0.0]}, "unknown field path"),
        ({"field": "controller", "uniform": [0, 1]}, "not numeric"),
        ({"field": "leg", "grid": [1.0]}, "is a table"),
    ],
)
def test_bad_factor_is_a_config_error_naming_file_factor_and_field(
    tmp_path: Path, factor: dict[str, object], match: str
) -> None:
    lines = [f"{k} = {json.dumps(v)}" for k, v in factor.items()]
    path = write(tmp_path, "[study]\nsamples = 2\n[[factors]]\n" + "\n".join(lines) + "\n")
    with pytest.raises(exoctl.ConfigError, match=match) as err:
        exoctl.Study.load(path)
    assert str(err.value).startswith(str(path))
    assert "factor 1" in str(err.value)


def test_other_bad_study_files(tmp_path: Path) -> None:
    cases = {
        "[study]\nnmae = 'x'\n": "unknown key 'nmae'",
        "[study]\nsamples = 3\n": "no factor is drawn",
        "[[factors]]\nfield = 'disturbance.amplitude'\nuniform = [0, 1]\n": (
            "set \\[study\\] samples"
        ),
        "base = 'missing.toml'\n": "cannot read",
        "[study]\nsamples = 3\n[[factors]]\nfield = 'params.q_c'\nsobol = [1, 2]\n": "power of 2",
        "[study]\nkeep_traces = 1\nkeep_traces_by = 'best:rmse'\n": "keep_traces_by",
        "[study\n": "invalid TOML",
        # The name is the default output directory's: never "..", "." or over-long.
        "[study]\nname = '..'\n": "name must be 1-100 letters",
        "[study]\nname = '.'\n": "name must be 1-100 letters",
        "[study]\nname = '-rf'\n": "name must be 1-100 letters",
        f"[study]\nname = '{'a' * 101}'\n": "name must be 1-100 letters",
    }
    for text, match in cases.items():
        with pytest.raises(exoctl.ConfigError, match=match):
            exoctl.Study.load(write(tmp_path, text))


def test_reference_paths_are_relative_to_the_study_and_checked(tmp_path: Path) -> None:
    csv = Path(exoctl.__file__).parent / "data" / "healthy_gait_hip_knee.csv"
    (tmp_path / "gait.csv").write_bytes(csv.read_bytes())
    ok = "[[factors]]\nfield = 'reference.path'\nchoice = ['gait.csv']\n"
    study = exoctl.Study.load(write(tmp_path, ok))
    assert study.run_values(0)["reference.path"] == str(tmp_path / "gait.csv")
    bad = ok.replace("gait.csv", "missing.csv")
    with pytest.raises(exoctl.ConfigError, match=r"factor 1 \(field 'reference.path'\).*missing"):
        exoctl.Study.load(write(tmp_path, bad))


def test_run_study_of_the_wrong_types_is_a_config_error(tmp_path: Path) -> None:
    study = exoctl.Study.load(write(tmp_path, TINY))
    with pytest.raises(exoctl.ConfigError, match="run_study's out must be a str or a pathlib"):
        exoctl.run_study(study, 5)  # type: ignore[arg-type]
    with pytest.raises(exoctl.ConfigError, match="run_study's study must be a str or a path"):
        exoctl.run_study({"a": 1}, tmp_path / "x")  # type: ignore[arg-type]
    assert not (tmp_path / "x").exists()


def test_too_large_a_study_is_refused_before_it_starts(tmp_path: Path) -> None:
    text = "[study]\nsamples = 10000000\n"
    text += "[[factors]]\nfield = 'controller'\nchoice = ['csmc', 'ftsmc']\n"
    text += "[[factors]]\nfield = 'disturbance.amplitude'\nuniform = [0, 1]\n"
    with pytest.raises(
        exoctl.ConfigError, match="20,000,000 runs, more than the bound of 10,000,000"
    ):
        exoctl.Study.load(write(tmp_path, text))
    # A samples count with hundreds of digits is refused as such, quoted cut short.
    huge = text.replace("samples = 10000000", f"samples = {10**400}")
    with pytest.raises(exoctl.ConfigError, match=r"samples = 1000+\.\.\. \(401 characters\)"):
        exoctl.Study.load(write(tmp_path, huge))


def test_base_file_and_inline_base(tmp_path: Path) -> None:
    exoctl.Scenario.paper().replace(controller="ftsmc", duration=0.5).save(tmp_path / "sc.toml")
    from_file = exoctl.Study.load(write(tmp_path, "base = 'sc.toml'\n"))
    assert from_file.base.controller == "ftsmc" and from_file.n_runs == 1
    inline = exoctl.Study.load(write(tmp_path, "[base]\ncontroller = 'csmc'\nduration = 0.5\n"))
    assert inline.base.controller == "csmc"
    with pytest.raises(exoctl.ConfigError, match=r"\[base\]"):
        exoctl.Study.load(write(tmp_path, "[base]\ncontroler = 'csmc'\n"))


def test_base_names_a_preset_from_the_one_list(tmp_path: Path) -> None:
    from exoctl.scenario import PRESETS

    for name, preset in PRESETS.items():
        study = exoctl.Study.load(write(tmp_path, f"base = '{name}'\n"))
        assert study.base.to_dict() == preset().to_dict()
    assert exoctl.Study.load(write(tmp_path, "base = 'realistic'\n")).base.actuation.delay == 1
    path = write(tmp_path, "base = 'realstic'\n")
    with pytest.raises(exoctl.ConfigError) as err:
        exoctl.Study.load(path)
    assert str(err.value).startswith(f"{path}: base: unknown preset 'realstic'")
    assert "did you mean 'realistic'?" in str(err.value)
    # A name with a suffix or a directory is a file, never a preset.
    with pytest.raises(exoctl.ConfigError, match="cannot read"):
        exoctl.Study.load(write(tmp_path, "base = 'realistic.toml'\n"))


def test_a_factor_sets_the_noise_seed_which_draws_new_noise_only_if_there_is_noise() -> None:
    def knee_errors(noise: float) -> list[float]:
        study = exoctl.Study.from_dict(
            {
                "base": "realistic",
                "factors": [
                    {"field": "duration", "choice": [0.2]},
                    {"field": "controller", "choice": ["csmc"]},
                    {"field": "sensing.noise", "choice": [[noise, noise]]},
                    {"field": "sensing.seed", "grid": [0, 0, 1]},
                ],
            }
        )
        docs = [study.run_doc(study.run_values(j)) for j in range(study.n_runs)]
        assert [d["sensing"]["seed"] for d in docs] == [0, 0, 1]
        runs = [exoctl.simulate(exoctl.Scenario.from_dict(d)) for d in docs]
        return [float(np.sqrt(np.mean(r.e[1] ** 2))) for r in runs]

    same, again, other = knee_errors(1e-3)
    assert same == again and other != same
    quiet = knee_errors(0.0)  # the preset's encoders: quantisation only
    assert quiet[0] == quiet[1] == quiet[2]


def test_realism_fields_and_tables_can_be_varied_from_the_paper_base() -> None:
    # The paper's base has no [sensing], [actuation] or [joints]: their paths were
    # unknown ("did you mean 'duration'?"), so delay or friction could not be studied
    # from it, while the limits could.
    study = exoctl.Study.from_dict(
        {
            "base": "paper",
            "factors": [
                {"field": "actuation.delay", "grid": [0, 2]},
                {"field": "joints.coulomb", "choice": [[1.0, 2.0]]},
                {"field": "sensing", "choice": [{}, {"counts": [4096, 4096]}]},
            ],
        }
    )
    built = [
        exoctl.Scenario.from_dict(study.run_doc(study.run_values(j))) for j in range(study.n_runs)
    ]
    assert [(sc.actuation.delay if sc.actuation else 0) for sc in built] == [0, 0, 2, 2]
    assert all(sc.joints is not None and sc.joints.coulomb == (1.0, 2.0) for sc in built)
    assert [sc.sensing.counts if sc.sensing else None for sc in built][:2] == [None, (4096, 4096)]
    with pytest.raises(exoctl.ConfigError, match=r"actuation\.delay"):
        exoctl.Study.from_dict(
            {"base": "paper", "factors": [{"field": "actuation.delay", "grid": [-1]}]}
        )


def test_hash_is_that_of_the_resolved_scenario() -> None:
    study = exoctl.Study.load(ROOT / "examples/studies/mass-mc.toml")
    for j in (0, 1500):
        doc = study.run_doc(study.run_values(j))
        built = exoctl.Scenario.from_dict(doc).to_dict()
        assert spec.scenario_hash(doc) == spec.scenario_hash(built)
    # Restating a default does not change the hash; changing a value does.
    base = exoctl.Scenario.paper().to_dict()
    assert spec.scenario_hash(base) == spec.scenario_hash({**base, "params": {"memory": 100}})
    assert spec.scenario_hash(base) != spec.scenario_hash({**base, "params": {"memory": 101}})


def test_canonical_json_round_trips_and_is_independent_of_key_order() -> None:
    import json

    doc = exoctl.Scenario.paper().replace(limits=exoctl.LimitsSpec.exoskeleton()).to_dict()
    doc["reference"]["path"] = 'a "quoted" päth'
    doc["extra"] = {"x-y": [1e-5, -0.0, 1e16, math.inf], "flag": True}
    text = spec.canonical_json(doc)
    assert json.loads(text) == doc
    shuffled = dict(reversed(list(doc.items())))
    assert spec.canonical_json(shuffled) == text
    # Integers and floats stay apart: 1 and 1.0 are different scenarios' values.
    assert spec.canonical_json({"a": 1}) != spec.canonical_json({"a": 1.0})


# --------------------------------------------------------------------------- rows


def test_row_metrics_match_exoctl_metrics() -> None:
    # The core reduces the run as it goes (tests/test_summary.py checks every column).
    sc = exoctl.Scenario.paper().replace(limits=exoctl.LimitsSpec.exoskeleton())
    res = exoctl.simulate(sc)
    (row,) = engine.run_chunk([sc])
    summary = exoctl.metrics.summarize(res)
    near = lambda x: pytest.approx(x, rel=1e-12)  # noqa: E731
    assert row["hip_rmse"] == near(summary.hip_rmse) and row["knee_mte"] == summary.knee_max
    assert row["knee_chattering"] == near(summary.knee_chattering)
    assert row["knee_rmse_paper"] == near(float(exoctl.metrics.rmse(res.e[1:, 1:])[0]))
    assert row["hip_late_max"] == float(np.abs(res.e[0, 1500:]).max())
    assert row["knee_energy"] == near(float(np.sum(np.abs(res.tau[1] * res.qd[1])) * sc.dt))
    assert row["hip_peak_dtau"] == float(np.abs(np.diff(res.tau[0])).max() / sc.dt)
    assert 0.0 < row["saturated"] < 1.0  # AFOFTSMC's first steps hit the profile's limits
    assert row["outcome"] == "ok" and row["stop_step"] == -1
    assert set(row) == {c.name for c in engine.RUN_COLUMNS}


def test_failed_runs_become_rows_with_their_outcome() -> None:
    ok = exoctl.Scenario.paper().replace(duration=0.2)
    limited = ok.replace(limits=exoctl.LimitsSpec(joint_min=(-0.01, -0.01), joint_max=(0.01, 0.01)))
    bad = {**ok.to_dict(), "controller": "csmc", "params": {"memory": 5}}
    out = engine.execute([ok.to_dict(), limited.to_dict(), bad])
    outcomes = [r["outcome"] for r in out["rows"]]
    assert outcomes == ["ok", "joint_limit", "config_error"]
    assert out["rows"][1]["stop_step"] >= 0 and math.isnan(out["rows"][1]["hip_rmse"])
    assert "memory" in out["rows"][2]["error"]


# --------------------------------------------------------------------------- running


def test_small_study_table_resume_and_changes(tmp_path: Path) -> None:
    path = write(tmp_path, SMALL)
    calls: list[tuple[int, int]] = []
    res = exoctl.run_study(path, progress=lambda d, t: calls.append((d, t)))
    assert res.out == tmp_path / "small" and len(res) == 8 and res.computed == 8
    assert calls[0] == (0, 8) and calls[-1] == (8, 8) and len(calls) == 1 + 3  # 3 chunks
    t = res.table
    names = t.column_names
    assert names[:3] == ["run", "controller", "true_leg.scale.mass"]
    assert names[names.index("duration") + 1 :][:3] == ["replicate", "sample", "seed"]
    assert set(engine.METRICS) <= set(names)
    assert t.schema.field("knee_rmse").metadata[b"unit"] == b"rad"
    assert t.schema.field("hip_energy").metadata[b"unit"] == b"J"
    assert json.loads(t.schema.metadata[b"exoctl.study"])["kind"] == "monte-carlo"
    assert set(t.column("outcome").to_pylist()) == {"ok"}
    assert t.column("exoctl_version").to_pylist() == [exoctl.__version__] * 8
    import pyarrow.parquet as pq

    stored = pq.read_table(res.out / "results.parquet")
    assert without_wall_time(stored) == without_wall_time(t)
    header = (res.out / "results.csv").read_text().splitlines()[0]
    assert header.replace('"', "").split(",") == names
    # Row j is the run of the design's scenario j.
    j = 5
    study = exoctl.Study.load(path)
    sc = exoctl.Scenario.from_dict(study.run_doc(study.run_values(j)))
    assert t.column("knee_rmse")[j].as_py() == pytest.approx(
        exoctl.metrics.summarize(exoctl.simulate(sc)).knee_rmse, rel=1e-12
    )

    again = exoctl.run_study(path)
    assert again.computed == 0 and again.reused == 8
    assert without_wall_time(again.table) == without_wall_time(t)

    # More draws: only the new runs compute, and the old rows are unchanged.
    more = exoctl.run_study(path, samples=6)
    assert more.computed == 4 and len(more) == 12
    df_old, df_new = t.to_pandas(), more.to_pandas()
    for c in ("csmc", "afoftsmc"):
        old = (
            df_old[df_old.controller == c].drop(columns=["run", "wall_time"]).reset_index(drop=True)
        )
        new = df_new[df_new.controller == c].drop(columns=["run", "wall_time"]).head(4)
        assert old.equals(new.reset_index(drop=True))


def test_chunking_does_not_change_the_table(tmp_path: Path) -> None:
    a = exoctl.run_study(write(tmp_path, SMALL), tmp_path / "a")
    b = exoctl.run_study(
        write(tmp_path, SMALL.replace("chunk_size = 3", "chunk_size = 8"), "s2.toml"),
        tmp_path / "b",
    )
    assert without_wall_time(a.table) == without_wall_time(b.table)


def test_summary_keep_traces_and_duplicates(tmp_path: Path) -> None:
    text = SMALL + "\n[[factors]]\nreplicates = 2\n"
    text = text.replace(
        'name = "small"',
        'name = "small"\n    keep_traces = 2\n    keep_traces_by = "worst:knee_rmse"',
    )
    res = exoctl.run_study(write(tmp_path, text))
    assert len(res) == 16
    s = res.summary(metrics=["knee_rmse", "hip_mte"])
    assert list(s["controller"]) == ["afoftsmc", "csmc"]
    df = res.to_pandas()
    csmc = df[df.controller == "csmc"].knee_rmse
    row = s[s.controller == "csmc"].iloc[0]
    assert row.knee_rmse_median == pytest.approx(csmc.median())
    assert row.knee_rmse_worst == csmc.max() and row.failure_rate == 0.0
    assert row.knee_rmse_iqr == pytest.approx(csmc.quantile(0.75) - csmc.quantile(0.25))
    worst = df.sort_values("knee_rmse", ascending=False).run.tolist()[:2]
    kept = sorted(res.out.glob("traces/*.npz"))
    assert [int(p.stem.split("_")[1]) for p in kept] == sorted(worst)
    with np.load(kept[0]) as z:
        j = int(kept[0].stem.split("_")[1])
        e = z["q_ref"] - z["q"]
        assert float(exoctl.metrics.rmse(e)[1]) == pytest.approx(df.knee_rmse[j], rel=1e-12)


def test_replicates_without_draws_run_once(tmp_path: Path) -> None:
    text = "[study]\nname = 'rep'\n[[factors]]\nreplicates = 3\n"
    text += "[[factors]]\nfield = 'duration'\ngrid = [0.2]\n"
    res = exoctl.run_study(write(tmp_path, text))
    assert len(res) == 3  # three rows ...
    assert len(set(res.table.column("scenario_hash").to_pylist())) == 1
    assert len(list((res.out / "chunks").glob("*.json"))) == 1  # ... from one run


def test_chunks_hold_at_most_chunk_size_runs(tmp_path: Path) -> None:
    res = exoctl.run_study(write(tmp_path, SMALL))
    files = sorted((res.out / "chunks").glob("*.json"))
    sizes = [len(json.loads(p.read_text())["rows"]) for p in files]
    assert sorted(sizes) == [2, 3, 3]


# --------------------------------------------------------------------------- interruption

INTERRUPTED = """
    base = "paper"
    [study]
    name = "long"
    seed = 11
    samples = 600
    chunk_size = 20
    [[factors]]
    field = "true_leg.scale.mass"
    uniform = [0.8, 1.2]
    [[factors]]
    field = "disturbance.amplitude"
    uniform = [0.0, 10.0]
"""


def _interrupt(path: Path, out: Path, sig: int) -> int:
    cmd = [
        sys.executable,
        "-m",
        "exoctl.cli",
        "study",
        "run",
        str(path),
        "--out",
        str(out),
        "--quiet",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    chunks = out / "chunks"
    while time.monotonic() < deadline and proc.poll() is None:
        if chunks.is_dir() and len(list(chunks.glob("*.json"))) >= 3:
            break
        time.sleep(0.005)
    assert proc.poll() is None, "the study finished before it could be interrupted"
    proc.send_signal(sig)
    proc.wait(timeout=60)
    return proc.returncode


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_interrupted_study_resumes_to_the_same_table(tmp_path: Path, sig: int) -> None:
    path = write(tmp_path, INTERRUPTED)
    out = tmp_path / "interrupted"
    code = _interrupt(path, out, sig)
    assert code == (130 if sig == signal.SIGINT else -signal.SIGKILL)
    assert not (out / "results.parquet").exists()
    finished = len(list((out / "chunks").glob("*.json")))
    assert 3 <= finished < 30
    assert not list((out / "chunks").glob(".*.tmp"))  # no half-written chunk
    resumed = exoctl.run_study(path, out)
    assert resumed.reused == 20 * finished and resumed.computed == 600 - 20 * finished
    whole = exoctl.run_study(path, tmp_path / "whole")
    assert whole.computed == 600
    assert without_wall_time(resumed.table) == without_wall_time(whole.table)


# --------------------------------------------------------------------------- CLI


def test_cli_run_and_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from exoctl.cli import main

    path = write(tmp_path, SMALL)
    assert main(["study", "run", str(path), "--quiet"]) == 0
    assert "8 runs (8 computed, 0 from finished chunks)" in capsys.readouterr().out
    assert main(["study", "report", str(tmp_path / "small")]) == 0
    out = capsys.readouterr().out
    assert "failure_rate" in out and "knee_rmse_median" in out
    assert (tmp_path / "small" / "box_knee_rmse.png").stat().st_size > 1000
    assert main(["study", "run", str(write(tmp_path, "[study\n", "bad.toml"))]) == 2
    assert "invalid TOML" in capsys.readouterr().err


def test_progress_bar_only_on_a_terminal(tmp_path: Path) -> None:
    assert runner._bar(10, 0, quiet=False) is None  # pytest's stderr is not a TTY
    assert runner._bar(10, 0, quiet=True) is None


def test_local_backend_records_its_node(tmp_path: Path) -> None:
    res = exoctl.run_study(write(tmp_path, SMALL))
    assert list(res.nodes) == [f"local:{os.uname().nodename}:{os.getpid()}"]
    assert sum(res.nodes.values()) == 3


def test_report_draws_a_heatmap_for_a_2d_grid(tmp_path: Path) -> None:
    from exoctl.study.report import report

    text = """
        [study]
        name = "grid2"
        [[factors]]
        field = "controller"
        choice = ["csmc"]
        [[factors]]
        field = "params.q_c"
        grid = [1.0, 5.0]
        [[factors]]
        field = "disturbance.amplitude"
        grid = [0.0, 5.0, 10.0]
        [[factors]]
        field = "duration"
        grid = [0.3]
    """
    res = exoctl.run_study(write(tmp_path, text))
    files = report(res.out, ["knee_rmse"], echo=False)
    assert res.out / "heatmap_knee_rmse.png" in files
    summary = (res.out / "summary.csv").read_text().splitlines()
    assert len(summary) == 1 + 6  # one row per grid cell


def test_docs_list_every_column_with_its_unit() -> None:
    text = (ROOT / "docs" / "studies.md").read_text(encoding="utf-8")
    rows = [line for line in text.splitlines() if line.startswith("| `")]
    for column in engine.SCHEMA:
        row = next((r for r in rows if f"`{column.name}`" in r.split("|")[1]), None)
        assert row is not None, f"docs/studies.md does not list {column.name}"
        unit = row.split("|")[2].strip()
        assert unit == (column.unit or "—"), column.name


def test_progress_bar_on_a_terminal_shows_runs_rate_and_eta(tmp_path: Path) -> None:
    import fcntl
    import pty
    import struct
    import termios

    pytest.importorskip("tqdm")
    path = write(tmp_path, SMALL)
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 100 columns
    cmd = [sys.executable, "-m", "exoctl.cli", "study", "run", str(path)]
    proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=slave, check=True, timeout=300)
    os.close(slave)
    assert proc.returncode == 0
    shown = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the terminal's other end is closed: all read
            break
        if not chunk:
            break
        shown += chunk
    os.close(master)
    text = shown.decode(errors="replace")
    assert "8/8" in text and "run/s" in text and "<" in text  # done/total, rate, ETA
    quiet = subprocess.run([*cmd, "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    assert quiet.stderr == b""


# --------------------------------------------------------------------------- hostile input


@pytest.mark.parametrize(
    ("factors", "match"),
    [
        (
            [{"field": "params.c1", "grid": {"linspace": [0.1, 10, 100000000000]}}],
            r"factor 1 \(field 'params.c1'\): grid.linspace's count = 100000000000 levels, "
            r"more than a study's bound of 10,000,000",
        ),
        (
            [{"field": "params.c1", "grid": {"logspace": [0.1, 10, 1e11]}}],
            r"grid.logspace's count = 100000000000.0 levels",
        ),
        ([{"replicates": 10**12}], r"factor 1: replicates = 1000000000000 levels, more than"),
        ([{"replicates": 10**8}], r"replicates = 100000000 levels, more than a study's bound"),
        (
            [
                {"field": "params.c1", "grid": {"linspace": [1, 2, 10000]}},
                {"field": "params.c2", "grid": {"linspace": [1, 2, 10000]}},
            ],
            r"factor 2 \(field 'params.c2'\): the crossed factors up to this one make "
            r"100,000,000 runs, more than the bound of 10,000,000",
        ),
    ],
)
def test_study_sizes_are_counted_before_levels_are_built(
    factors: list[dict[str, object]], match: str
) -> None:
    start = time.perf_counter()
    with pytest.raises(exoctl.ConfigError, match=match):
        exoctl.Study.from_dict({"factors": factors})
    assert time.perf_counter() - start < 5.0  # counted, not built (41 s for 1e8 before)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        (
            {
                "study": {"samples": 2},
                "factors": [{"field": "params.memory", "uniform": [1e30, 1e31]}],
            },
            r"factor 1 \(field 'params.memory'\): 'params.memory' takes integers within int64 "
            r"\(magnitude at most 9,223,372,036,854,775,807",
        ),
        (
            {
                "study": {"samples": 2},
                "factors": [{"field": "sensing.seed", "uniform": [1e19, 2e19]}],
            },
            r"'sensing.seed' takes integers within int64.*uniform = \[1e\+19, 2e\+19\]",
        ),
        (
            {"study": {"samples": 2}, "factors": [{"field": "sensing.seed", "normal": [0, 1e18]}]},
            r"'sensing.seed' takes integers within int64.*at 40 sd; truncate it",
        ),
        (
            {"factors": [{"field": "sensing.seed", "grid": [2**63]}]},
            r"'sensing.seed' takes integers within int64.*got 9223372036854775808",
        ),
        (
            {"study": {"seed": 2**70}},
            r"\[study\] seed must be an integer <= 9,223,372,036,854,775,807",
        ),
        ({"factors": [{"field": "params.c1", "grid": [10**400]}]}, r"takes a finite number"),
        ({"study": {"chunk_size": 10**6}}, r"\[study\] chunk_size must be an integer <= 16,384"),
    ],
)
def test_integers_beyond_int64_are_refused_when_the_study_is_read(
    data: dict[str, object], match: str
) -> None:
    with pytest.raises(exoctl.ConfigError, match=match):
        exoctl.Study.from_dict(data)


def test_largest_int64_seed_runs_into_the_table(tmp_path: Path) -> None:
    study = exoctl.Study.from_dict(
        {
            "study": {"seed": 2**63 - 1},
            "factors": [{"field": "duration", "grid": [0.05]}],
        }
    )
    res = exoctl.run_study(study, tmp_path / "out", quiet=True)
    assert res.table.column("seed").to_pylist() == [2**63 - 1]


def test_samples_override_without_a_drawn_factor_is_refused_as_in_the_file(
    tmp_path: Path,
) -> None:
    text = "[[factors]]\nfield = 'params.c1'\ngrid = [1.0]\n"
    path = write(tmp_path, text)
    with pytest.raises(exoctl.ConfigError, match="samples is set, but no factor is drawn") as a:
        exoctl.Study.load(path, samples=3)
    with pytest.raises(exoctl.ConfigError) as b:
        exoctl.Study.load(write(tmp_path, "[study]\nsamples = 3\n" + text))
    assert str(a.value) == str(b.value)
    from exoctl.cli import main

    assert main(["study", "run", str(path), "--samples", "3", "--quiet"]) == 2
    assert not (tmp_path / "study").exists()


def test_beta_as_a_ratio_string_goes_through_the_scenario_rule(tmp_path: Path) -> None:
    data = {"factors": [{"field": "params.beta", "grid": ["3/5", 0.7]}]}
    study = exoctl.Study.from_dict(data)
    assert exoctl.Scenario.from_dict(study.run_doc(study.run_values(0))).params["beta"] == "3/5"
    with pytest.raises(exoctl.ConfigError, match=r"value '3/4'.*q, p odd positive integers"):
        exoctl.Study.from_dict({"factors": [{"field": "params.beta", "grid": ["3/4"]}]})
    with pytest.raises(exoctl.ConfigError, match=r"value '0.01'.*dt must be a number"):
        exoctl.Study.from_dict({"factors": [{"field": "dt", "grid": ["0.01"]}]})
    short = {"factors": [*data["factors"], {"field": "duration", "grid": [0.05]}]}
    res = exoctl.run_study(exoctl.Study.from_dict(short), tmp_path / "b", quiet=True)
    assert res.table.column("params.beta").to_pylist() == ["3/5", "0.7"]
    assert set(res.table.column("outcome").to_pylist()) == {"ok"}


TINY = """
    [study]
    name = "tiny"
    chunk_size = 2
    [[factors]]
    field = "controller"
    choice = ["csmc", "afoftsmc"]
    [[factors]]
    field = "duration"
    grid = [0.05, 0.1]
"""


def _tiny(tmp_path: Path, name: str = "tiny") -> Path:
    return write(tmp_path, TINY.replace('"tiny"', f'"{name}"'), f"{name}.toml")


@pytest.mark.parametrize("kind", ["devzero", "fifo", "directory", "too_large"])
def test_chunks_that_are_not_regular_files_are_skipped(
    tmp_path: Path, kind: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _tiny(tmp_path)
    first = exoctl.run_study(path, quiet=True)
    chunks = first.out / "chunks"
    bad = chunks / "z.json"
    if kind == "devzero":
        bad.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(bad)
    elif kind == "directory":
        bad.mkdir()
    else:
        with bad.open("wb") as f:
            f.truncate(runner.MAX_CHUNK_BYTES + 1)  # sparse: no disk used
    capsys.readouterr()
    again = exoctl.run_study(path, quiet=True)  # neither hangs nor reads /dev/zero for ever
    assert (again.computed, again.reused) == (0, 4)
    assert without_wall_time(again.table) == without_wall_time(first.table)
    err = capsys.readouterr().err
    assert f"{bad}: " in err and "its runs are recomputed" in err
    assert {"devzero": "character device", "fifo": "FIFO", "directory": "directory"}.get(
        kind, "larger than"
    ) in err


def _damage(chunk: Path, edit: object) -> None:
    data = json.loads(chunk.read_text())
    edit(data)  # type: ignore[operator]
    chunk.write_text(json.dumps(data))


def _set(data: dict[str, object], column: str, value: object) -> None:
    names = runner._schema_names()
    data["rows"][0][names.index(column)] = value  # type: ignore[index]


@pytest.mark.parametrize(
    ("edit", "why"),
    [
        (lambda d: _set(d, "hip_rmse", "x"), "hip_rmse = 'x'"),
        (lambda d: _set(d, "hip_rmse", -5), "hip_rmse = -5"),
        (lambda d: _set(d, "knee_energy", True), "knee_energy = True"),
        (lambda d: _set(d, "outcome", "weird"), "outcome = 'weird'"),
        (lambda d: _set(d, "stop_step", 1.5), "stop_step = 1.5"),
        (lambda d: _set(d, "error", None), "error = None"),
        (lambda d: d["rows"][0].pop(), "does not hold"),
        (lambda d: d.update(rows=[[], []]), "does not hold"),
        (lambda d: d.update(rows=[5, 5]), "does not hold"),
        (lambda d: d.update(wall_time="soon"), "wall_time 'soon'"),
        (lambda d: d.update(hashes=d["hashes"][:1]), "one length"),
    ],
)
def test_damaged_chunks_are_recomputed_with_a_warning_never_copied(
    tmp_path: Path, edit: object, why: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _tiny(tmp_path)
    first = exoctl.run_study(path, quiet=True)
    chunk = sorted((first.out / "chunks").glob("*.json"))[0]
    _damage(chunk, edit)
    capsys.readouterr()
    again = exoctl.run_study(path, quiet=True)
    assert (again.computed, again.reused) == (2, 2)  # the damaged chunk's two runs
    assert without_wall_time(again.table) == without_wall_time(first.table)
    err = capsys.readouterr().err
    assert err.count("its runs are recomputed") == 1 and str(chunk) in err and why in err
    csv = (first.out / "results.csv").read_text()
    assert "weird" not in csv and ",-5," not in csv
    # The recomputed chunk took the damaged one's name: the next rerun reuses it all.
    third = exoctl.run_study(path, quiet=True)
    assert third.computed == 0 and "recomputed" not in capsys.readouterr().err


def test_chunks_of_other_versions_are_left_alone_silently(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _tiny(tmp_path)
    first = exoctl.run_study(path, quiet=True)
    chunk = sorted((first.out / "chunks").glob("*.json"))[0]
    _damage(chunk, lambda d: d.update(exoctl_version="0.0.1", rows="not checked"))
    capsys.readouterr()
    again = exoctl.run_study(path, quiet=True)
    assert again.computed == 2 and capsys.readouterr().err == ""


def test_an_output_directory_belongs_to_its_study(tmp_path: Path) -> None:
    a, b = _tiny(tmp_path, "a"), _tiny(tmp_path, "b")
    out = tmp_path / "out"
    first = exoctl.run_study(a, out, quiet=True)
    from exoctl.study.report import report

    report(out, echo=False)
    before = sorted(p.name for p in out.iterdir())
    assert {"summary.csv", "report.txt", ".exoctl-study.json"} <= set(before)
    with pytest.raises(OSError, match=r"holds the results of study 'a', not of 'b'; choose"):
        exoctl.run_study(b, out, quiet=True)
    assert sorted(p.name for p in out.iterdir()) == before  # nothing written, nothing lost
    # The same study resumes in place (and keeps its report: the table is the same).
    again = exoctl.run_study(a, out, quiet=True)
    assert (again.computed, again.reused) == (0, 4)
    assert without_wall_time(again.table) == without_wall_time(first.table)
    assert sorted(p.name for p in out.iterdir()) == before
    # A changed study of the same name recomputes its new runs; its old report goes.
    changed = a.read_text().replace("grid = [0.05, 0.1]", "grid = [0.05, 0.1, 0.15]")
    a.write_text(changed)
    more = exoctl.run_study(a, out, quiet=True)
    assert (more.computed, more.reused) == (2, 4)
    assert not (out / "summary.csv").exists() and not (out / "report.txt").exists()


@pytest.mark.parametrize("holding", ["notes.txt", "exoctl-run", "symlink", "file"])
def test_a_study_does_not_write_into_a_directory_it_does_not_own(
    tmp_path: Path, holding: str
) -> None:
    out = tmp_path / "out"
    if holding == "file":
        out.write_text("mine")
    else:
        out.mkdir()
    if holding == "notes.txt":
        (out / "notes.txt").write_text("mine")
    elif holding == "exoctl-run":
        (out / "metrics.csv").write_text("x")
        (out / "manifest.json").write_text("{}")
    elif holding == "symlink":
        (out / "results.csv").symlink_to(tmp_path / "elsewhere.csv")
    before = sorted(p.name for p in out.iterdir()) if out.is_dir() else None
    match = "not a directory" if holding == "file" else "holds files a study does not write"
    with pytest.raises(OSError, match=match):
        exoctl.run_study(_tiny(tmp_path), out, quiet=True)
    if before is not None:
        assert sorted(p.name for p in out.iterdir()) == before
    else:
        assert out.read_text() == "mine"


def test_an_empty_or_new_directory_is_taken(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    assert len(exoctl.run_study(_tiny(tmp_path), tmp_path / "empty", quiet=True)) == 4
    assert len(exoctl.run_study(_tiny(tmp_path), tmp_path / "new" / "deep", quiet=True)) == 4


def test_an_output_directory_without_a_name_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    path = _tiny(tmp_path)
    for out in ("", "."):
        with pytest.raises(OSError, match="an output directory needs a name of its own"):
            exoctl.run_study(path, out, quiet=True)
    from exoctl.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(["study", "run", str(path), "--out", "", "--quiet"])
    assert exit_.value.code == 2
    assert "the output directory must not be empty" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.toml"]


def test_cli_refuses_another_studys_directory_with_exit_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from exoctl.cli import main

    out = str(tmp_path / "out")
    assert main(["study", "run", str(_tiny(tmp_path, "a")), "--out", out, "--quiet"]) == 0
    assert main(["study", "run", str(_tiny(tmp_path, "b")), "--out", out, "--quiet"]) == 1
    err = capsys.readouterr().err
    assert f"cannot write {out}: it holds the results of study 'a', not of 'b'" in err


def test_a_second_writer_of_a_study_directory_fails_at_once(tmp_path: Path) -> None:
    from exoctl._io import OutputSet

    out = tmp_path / "out"
    holder = OutputSet(out, force=False, ours=lambda n: True)
    fd = holder._acquire()  # another exoctl command holding the directory's lock
    try:
        with pytest.raises(OSError, match=r"another exoctl command .* is writing it"):
            exoctl.run_study(_tiny(tmp_path), out, quiet=True)
    finally:
        holder._lock_fd = fd
        holder._release()
    assert len(exoctl.run_study(_tiny(tmp_path), out, quiet=True)) == 4


@pytest.mark.parametrize(
    ("damage", "match"),
    [
        ("truncate", r"results.parquet: not a results table"),
        ("empty_info", r"study.json: not a study's study.json \(no 'name' of type str\)"),
        ("info_factors", r"study.json: not a study's study.json \(no 'factors'"),
        ("info_text", r"study.json: not JSON"),
        ("no_table", r"results.parquet: missing: the study has not finished \(interrupted\?\)"),
        ("fifo", r"results.parquet: not a regular file"),
        ("other_table", r"results.parquet: not this study's results table \(no column 'run'\)"),
    ],
)
def test_report_on_damaged_files_names_the_file_and_the_fix(
    tmp_path: Path, damage: str, match: str, capsys: pytest.CaptureFixture[str]
) -> None:
    res = exoctl.run_study(_tiny(tmp_path), quiet=True)
    out = res.out
    table, info = out / "results.parquet", out / "study.json"
    if damage == "truncate":
        table.write_bytes(table.read_bytes()[:100])
    elif damage == "empty_info":
        info.write_text("{}")
    elif damage == "info_factors":
        doc = json.loads(info.read_text())
        del doc["factors"]
        info.write_text(json.dumps(doc))
    elif damage == "info_text":
        info.write_text("{")
    elif damage in ("no_table", "fifo"):
        table.unlink()
        if damage == "fifo":
            os.mkfifo(table)
    else:
        pa.parquet.write_table(pa.table({"x": [1]}), table)
    from exoctl.cli import main
    from exoctl.study.report import report

    with pytest.raises(exoctl.ConfigError, match=match) as err:
        report(out, echo=False)
    assert "rerun `exoctl study run STUDY.toml --out" in str(err.value)
    capsys.readouterr()
    assert main(["study", "report", str(out)]) == 2
    assert "rerun `exoctl study run" in capsys.readouterr().err
    assert not (out / "summary.csv").exists()


def test_a_study_file_is_read_as_a_scenario_file_is(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    with pytest.raises(exoctl.ConfigError, match=r"fifo.toml: a FIFO, not a regular file"):
        exoctl.Study.load(fifo)  # at once, not waiting for a writer
    with pytest.raises(exoctl.ConfigError, match=r"not UTF-8 text"):
        exoctl.Study.load(_bytes(tmp_path, b"name = '\xff'"))


def _bytes(tmp_path: Path, data: bytes) -> Path:
    path = tmp_path / "bytes.toml"
    path.write_bytes(data)
    return path


def test_traces_are_the_current_tables_set_and_written_before_study_json(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def study(grid: str, keep: int) -> Path:
        text = "[base]\ncontroller = 'csmc'\nduration = 0.05\n[study]\nname = 'kt'\n"
        text += f"keep_traces = {keep}\n[[factors]]\nfield = 'params.c'\ngrid = {grid}\n"
        return write(tmp_path, text)

    out = tmp_path / "K"
    exoctl.run_study(study("[1.0, 2.0, 3.0, 4.0]", 3), out)
    assert sorted(p.name for p in (out / "traces").iterdir()) == [
        f"run_{j:06d}.npz" for j in range(3)
    ]
    exoctl.run_study(study("[1.0, 2.0, 3.0, 4.0]", 0), out)
    assert not (out / "traces").exists()  # none kept: the earlier three are gone
    exoctl.run_study(study("[1.0, 2.0, 3.0, 4.0]", 3), out)
    res = exoctl.run_study(study("[5.0, 6.0]", 1), out)
    assert [p.name for p in (out / "traces").iterdir()] == ["run_000000.npz"]
    with np.load(out / "traces" / "run_000000.npz") as z:
        assert "c = 5.0" in str(z["scenario"])
    assert res.table.column("params.c").to_pylist() == [5.0, 6.0]

    # Killed during the trace phase: the table is new but the study is visibly unfinished,
    # and the rerun (which accepts the half-written .traces.tmp) completes it.
    def killed(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", killed)
    with pytest.raises(KeyboardInterrupt):
        exoctl.run_study(study("[7.0, 8.0]", 1), out)
    assert (out / ".traces.tmp").is_dir() and not (out / "study.json").exists()
    with pytest.raises(exoctl.ConfigError, match="has not finished"):
        runner.StudyResult.load(out)
    monkeypatch.undo()
    exoctl.run_study(study("[7.0, 8.0]", 1), out)
    assert not (out / ".traces.tmp").exists()
    with np.load(out / "traces" / "run_000000.npz") as z:
        assert "c = 7.0" in str(z["scenario"])
    assert runner.StudyResult.load(out).table.column("params.c").to_pylist() == [7.0, 8.0]


@pytest.mark.parametrize(
    ("field", "draw"),
    [
        ("sensing.noise[0]", "normal = [0.0, 0.01]"),
        ("limits.max_torque[0]", "uniform = [10.0, 20.0]"),
        ("sensing.noise[0]", "lognormal = [-3.0, 0.5]"),
    ],
)
def test_drawn_factor_on_a_list_the_base_lacks_is_refused_when_read(
    tmp_path: Path, field: str, draw: str
) -> None:
    text = "[base]\ncontroller = 'csmc'\nduration = 0.05\n[study]\nsamples = 4\n"
    path = write(tmp_path, text + f"[[factors]]\nfield = '{field}'\n{draw}\n")
    with pytest.raises(exoctl.ConfigError, match=r"factor 1 .*no list element 0") as err:
        exoctl.Study.load(path)
    assert str(err.value).startswith(str(path))
    out = tmp_path / "o"
    with pytest.raises(exoctl.ConfigError, match="no list element 0"):
        exoctl.run_study(path, out)
    assert not out.exists()  # refused before anything is written
    # The same path into a base that has the list is accepted and runs.
    tables = "[base.sensing]\nnoise = [0.001, 0.001]\n[base.limits]\nmax_torque = [30.0, 30.0]\n"
    ok = text.replace("[study]", tables + "[study]")
    assert exoctl.Study.load(write(tmp_path, ok + f"[[factors]]\nfield = '{field}'\n{draw}\n"))


def test_report_with_no_finished_run_or_no_positive_value(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import warnings

    from exoctl.study import report as report_module

    # Every run diverges (a huge sliding gain): no figure, a line saying why.
    text = "[base]\ncontroller = 'csmc'\nduration = 0.05\n[study]\nname = 'mc'\nsamples = 3\n"
    res = exoctl.run_study(
        write(tmp_path, text + "[[factors]]\nfield = 'params.c'\nuniform = [1e8, 1e9]\n")
    )
    assert set(res.table.column("outcome").to_pylist()) == {"diverged"}
    files = report_module.report(res.out, echo=False)
    assert sorted(p.name for p in files) == ["report.txt", "summary.csv"]
    assert (
        "no finished runs (outcome ok; diverged: 3): no figures"
        in (res.out / "report.txt").read_text()
    )

    # An all-zero metric (nothing saturates): linear scales, no log10 of zero.
    grid = "[base]\ncontroller = 'csmc'\n[study]\nname = 'g'\n"
    grid += "[[factors]]\nfield = 'params.q_c'\ngrid = [1.0, 5.0]\n"
    grid += "[[factors]]\nfield = 'disturbance.amplitude'\ngrid = [0.0, 5.0]\n"
    grid += "[[factors]]\nfield = 'duration'\ngrid = [0.1]\n"
    res = exoctl.run_study(write(tmp_path, grid, "g.toml"))
    assert set(res.table.column("saturated").to_pylist()) == {0.0}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        files = report_module.report(res.out, ["saturated"], echo=False)
    assert res.out / "heatmap_saturated.png" in files

    # A failure while the report is made writes none of its files.
    for p in files:
        p.unlink()

    def broken(fig: object) -> bytes:
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(report_module, "_png", broken)
    with pytest.raises(RuntimeError):
        report_module.report(res.out, ["knee_rmse"], echo=False)
    assert not (res.out / "summary.csv").exists() and not (res.out / "report.txt").exists()


def test_summary_takes_one_metric_or_group_as_a_str(tmp_path: Path) -> None:
    res = exoctl.run_study(write(tmp_path, SMALL))
    one = res.summary(by="controller", metrics="knee_rmse")
    listed = res.summary(by=["controller"], metrics=["knee_rmse"])
    assert one.equals(listed)
    assert [c for c in one.columns if c.startswith("knee")] == [
        "knee_rmse_median",
        "knee_rmse_iqr",
        "knee_rmse_worst",
    ]
    with pytest.raises(exoctl.ConfigError, match="unknown metric 'knee'"):
        res.summary(metrics="knee")


def test_report_given_the_study_file_names_its_output_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from exoctl.cli import main

    path = write(tmp_path, SMALL)
    assert main(["study", "report", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: a study file, not its output directory" in err
    assert f"writes {tmp_path / 'small'} (without --out)" in err and "--out " + str(path) not in err
    other = tmp_path / "notes.txt"
    other.write_text("x")
    assert main(["study", "report", str(other)]) == 2
    assert "a file, not a study's output directory" in capsys.readouterr().err
