"""Gain tuning: the shipped tune file with a tiny budget, seeds, failures, bad files, CLI."""

from __future__ import annotations

import csv
import json
import math
import textwrap
from pathlib import Path
from typing import Any

import pytest

import exoctl
from exoctl import cli
from exoctl.tuning import Objective, TuneSpec, score_rows, tune

pytest.importorskip("optuna")
pytest.importorskip("pyarrow")
pytest.importorskip("scipy")

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "tune" / "paper.toml"
REALISTIC = ROOT / "examples" / "tune" / "realistic.toml"


def write(tmp_path: Path, text: str, name: str = "tune.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def paper_runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Any, Any]:
    """The shipped file with 3 candidates, twice from scratch, then resumed once."""
    tmp = tmp_path_factory.mktemp("tune")
    first = tune(PAPER, tmp / "a", trials=3, quiet=True)
    second = tune(PAPER, tmp / "b", trials=3, quiet=True)
    again = tune(PAPER, tmp / "a", trials=3, quiet=True, force=True)
    return first, second, again


def test_tuning_is_reproducible_from_the_seed(paper_runs: tuple[Any, Any, Any]) -> None:
    first, second, _ = paper_runs
    assert first.store != second.store  # nothing shared: both computed every run
    assert first.computed == second.computed > 0 and first.reused == second.reused == 0
    for c in ("csmc", "ftsmc", "afoftsmc"):
        assert first.best[c].gains == second.best[c].gains
        assert first.best[c].score == second.best[c].score
    assert [t.gains for t in first.trials] == [t.gains for t in second.trials]
    assert (first.out / "trials.csv").read_bytes() == (second.out / "trials.csv").read_bytes()
    assert (first.out / "heldout.csv").read_bytes() == (second.out / "heldout.csv").read_bytes()


def test_a_rerun_resumes_from_the_store(paper_runs: tuple[Any, Any, Any]) -> None:
    first, _, again = paper_runs
    assert again.computed == 0 and again.reused == first.computed
    assert {c: t.gains for c, t in again.best.items()} == {
        c: t.gains for c, t in first.best.items()
    }


def test_tuned_csmc_improves_on_its_starting_gains(paper_runs: tuple[Any, Any, Any]) -> None:
    first, _, _ = paper_runs
    start, best = first.start["csmc"].score, first.best["csmc"].score
    assert start.conditions == best.conditions == first.spec.train.count == 8
    assert best.objective < start.objective
    # The starting gains are the base scenario's (the defaults: q_c = 0.6 1/s).
    assert first.start["csmc"].gains == {}


def test_outputs_are_a_whole_set(paper_runs: tuple[Any, Any, Any]) -> None:
    first, _, _ = paper_runs
    names = sorted(p.name for p in first.out.iterdir())
    assert names == sorted(
        [
            "heldout.csv",
            "report.txt",
            "trials.csv",
            "tune.json",
            "tuned_afoftsmc.toml",
            "tuned_csmc.toml",
            "tuned_ftsmc.toml",
        ]
    )
    with (first.out / "heldout.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["controller"], r["gains"]) for r in rows] == [
        (c, g) for c in ("csmc", "ftsmc", "afoftsmc") for g in ("start", "tuned")
    ]
    assert all(int(r["conditions"]) == first.spec.heldout.count == 8 for r in rows)
    for c in ("csmc", "ftsmc", "afoftsmc"):
        sc = exoctl.Scenario.load(first.out / f"tuned_{c}.toml")
        assert sc.controller == c
        assert sc == first.spec.scenario(c, first.best[c].gains)
    assert "held-out conditions (8)" in (first.out / "report.txt").read_text()


def test_score_counts_a_failed_condition_as_the_worst_cost() -> None:
    obj = Objective("chattering", 1e-3, failure_cost=10.0)
    ok = {
        "outcome": "ok",
        "hip_rmse": 0.01,
        "knee_rmse": 0.02,
        "hip_chattering": 1.0,
        "knee_chattering": 2.0,
        "hip_peak_tau": 5.0,
        "knee_peak_tau": 7.0,
        "hip_peak_dtau": 1.0,
        "knee_peak_dtau": 1.0,
    }
    failed = {k: math.nan for k in ok} | {"outcome": "diverged"}
    huge = ok | {"knee_rmse": 1e6}  # finished, but worse than a failure: capped
    assert score_rows([ok], obj).objective == pytest.approx(0.03 + 3e-3)
    s = score_rows([ok, failed], obj)
    assert s.objective == pytest.approx((0.033 + 10.0) / 2)
    assert s.failed == 1 and s.conditions == 2 and s.knee_rmse == 0.02
    assert score_rows([huge], obj).objective == 10.0
    assert score_rows([failed, failed], obj).objective == 10.0
    assert math.isnan(score_rows([failed], obj).hip_rmse)


def test_a_failed_candidate_counts_as_worst_end_to_end(tmp_path: Path) -> None:
    """A joint range the second condition starts outside of: it fails for every candidate."""
    path = write(
        tmp_path,
        """
        [base.limits]
        joint_min = [-3.0, -3.0]
        joint_max = [3.0, 3.0]
        [tune]
        seed = 5
        trials = 3
        controllers = ["csmc"]
        [objective]
        failure_cost = 7.0
        [space.csmc]
        q_c = { low = 0.5, high = 50.0, log = true }
        [train]
        [[train.factors]]
        field = "initial_error[1]"
        grid = [0.0529, 4.0]
        [heldout]
        """,
    )
    res = tune(path, tmp_path / "out", quiet=True)
    trials = [t for t in res.trials if t.number >= 0]
    assert len(trials) == 3
    for t in [res.start["csmc"], *trials]:
        assert t.score.conditions == 2 and t.score.failed == 1
        ok_cost = (
            t.score.hip_rmse
            + t.score.knee_rmse
            + 1e-3 * (t.score.hip_chattering + t.score.knee_chattering)
        )
        assert t.score.objective == pytest.approx((ok_cost + 7.0) / 2)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[tune]\ntrails = 3\n[space.csmc]\nq_c = {low = 1, high = 2}\n",
            "[tune] unknown key 'trails' (did you mean 'trials'?)",
        ),
        (
            "[space.csmc]\nqc = {low = 1, high = 2}\n",
            "[space.csmc] qc: not a parameter of 'csmc'; did you mean 'q_c'",
        ),
        (
            "[space.csmc]\nq_c = {low = 1, high = 2000}\n",
            "[space.csmc] q_c: the bound 2000.0 is refused",
        ),
        ("[space.csmc]\nq_c = {low = 2, high = 1}\n", "[space.csmc] q_c: needs low < high"),
        (
            "[space.csmc]\neps = {low = 0, high = 1, log = true}\n",
            "[space.csmc] eps: log = true needs low > 0",
        ),
        (
            '[space.csmc]\n"c[2]" = {low = 1, high = 2}\n',
            "[space.csmc] c[2]: joint index out of range",
        ),
        ("[space.ftsmc]\nlaw = {low = 1, high = 2}\n", "[space.ftsmc] law: a choice"),
        (
            "[space.afoftsmc]\nmemory = {low = 1.5, high = 20}\n",
            "[space.afoftsmc] memory: low must be an integer",
        ),
        ("[space.csmc]\nq_c = {low = 1, hi = 2}\n", "[space.csmc] q_c: unknown key 'hi'"),
        (
            '[tune]\ncontrollers = ["pid"]\n[space.csmc]\nq_c = {low = 1, high = 2}\n',
            "[tune] controllers: 'pid' is not a controller",
        ),
        (
            '[tune]\nsampler = "grid"\n[space.csmc]\nq_c = {low = 1, high = 2}\n',
            "[tune] sampler must be one of tpe, cmaes",
        ),
        (
            '[objective]\ntorque_rate = "energy"\n[space.csmc]\nq_c = {low = 1, high = 2}\n',
            "[objective] torque_rate must be one of",
        ),
        ('[tune]\ncontrollers = ["csmc"]\n', "[space] is missing"),
        # Both would set the hip's c: the report would show a gain the runs did not use.
        (
            '[space.csmc]\nc = {low = 1, high = 2}\n"c[0]" = {low = 1, high = 2}\n',
            "[space.csmc] c[0]: 'c' is tuned as a whole too",
        ),
        # Not the internal lower bound of an integer parameter.
        (
            "[space.afoftsmc]\nmemory = {low = 1, high = 2.5}\n",
            "[space.afoftsmc] memory: high must be an integer, got 2.5",
        ),
        # A tune that would run for ever (and hold every trial in memory) is refused.
        (
            "[tune]\ntrials = 1000000000000\n[space.csmc]\nq_c = {low = 1, high = 2}\n",
            "[tune] trials = 1,000,000,000,000 on 1 training conditions are "
            "1,000,000,000,000 runs per controller, more than a study's bound of 10,000,000",
        ),
        # The name is the default output directory's, as a study's.
        (
            '[tune]\nname = ".."\n[space.csmc]\nq_c = {low = 1, high = 2}\n',
            "[tune] name must be 1-100 letters, digits",
        ),
    ],
)
def test_bad_tune_files_are_config_errors_naming_file_and_field(
    tmp_path: Path, text: str, message: str
) -> None:
    path = write(tmp_path, text + "[train]\n[heldout]\n")
    with pytest.raises(exoctl.ConfigError) as info:
        TuneSpec.load(path)
    assert str(info.value).startswith(f"{path}: ")
    assert message in str(info.value)


@pytest.mark.parametrize(
    ("sets", "message"),
    [
        ("[heldout]\n", "[train] is missing"),
        (
            '[train]\n[[train.factors]]\nfield = "params.qc"\ngrid = [1.0]\n[heldout]\n',
            "[train]: factor 1 (field 'params.qc'): unknown field path 'params.qc'",
        ),
        (
            '[train]\n[[train.factors]]\nfield = "controller"\nchoice = ["csmc"]\n[heldout]\n',
            "[train]: factor 1 (field 'controller'): set by the tuning",
        ),
        (
            '[train]\n[heldout]\n[[heldout.factors]]\nfield = "params.q_c"\ngrid = [1.0]\n',
            "[heldout]: factor 1 (field 'params.q_c'): set by the tuning",
        ),
        (
            '[train]\n[[train.factors]]\nfield = "disturbance.amplitude"\nuniform = [0, 1]\n'
            "[heldout]\n",
            "[train] a factor is drawn: set [train] samples",
        ),
        (
            "[train]\nsamples = 3\n[heldout]\n",
            "[train] samples is set, but no factor is drawn",
        ),
        (
            '[train]\n[heldout]\n[[heldout.factors]]\nfield = "reference.path"\n'
            'choice = ["missing.csv"]\n',
            "[heldout]: factor 1 (field 'reference.path'): value",
        ),
    ],
)
def test_bad_condition_sets_name_file_set_and_factor(
    tmp_path: Path, sets: str, message: str
) -> None:
    path = write(tmp_path, "[space.csmc]\nq_c = {low = 1, high = 2}\n" + sets)
    with pytest.raises(exoctl.ConfigError) as info:
        TuneSpec.load(path)
    assert str(info.value).startswith(f"{path}: ")
    assert message in str(info.value)


def test_cli_tunes_and_reports_and_refuses_bad_files(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # TINY with runs ten times as long.
    path = write(tmp_path, TINY.replace("[0.05]", "[0.5]").replace("[0.06]", "[0.6]"))
    assert cli.main(["tune", str(path), "--trials", "2", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "held-out conditions (1)" in out and "CSMC" in out
    assert (tmp_path / "tiny" / "tuned_csmc.toml").is_file()
    assert (tmp_path / "tiny.store" / "csmc").is_dir()
    # The same tune again replaces its own outputs (resumed: nothing computed) ...
    assert cli.main(["tune", str(path), "--trials", "2", "--quiet"]) == 0
    assert "0 runs computed" in capsys.readouterr().out
    # ... another budget is another tune: it needs --force, and fails before running.
    assert cli.main(["tune", str(path), "--trials", "3", "--quiet"]) == 1
    assert "use --force" in capsys.readouterr().err
    assert cli.main(["tune", str(path), "--trials", "3", "--quiet", "--force"]) == 0
    assert "runs computed, 5 from finished chunks" in capsys.readouterr().out
    bad = write(tmp_path, "[space.csmc]\nqc = {low = 1, high = 2}\n[train]\n[heldout]\n", "b.toml")
    assert cli.main(["tune", str(bad)]) == 2
    assert f"{bad}: [space.csmc] qc" in capsys.readouterr().err


def test_the_realistic_file_tunes_under_the_preset_and_its_gains_are_shipped(
    tmp_path: Path,
) -> None:
    spec = TuneSpec.load(REALISTIC)
    assert spec.base.to_dict() == exoctl.Scenario.realistic().to_dict()
    paper = TuneSpec.load(PAPER)
    assert (spec.train, spec.heldout) == (paper.train, paper.heldout)
    res = tune(REALISTIC, tmp_path / "r", trials=2, quiet=True)
    assert set(res.heldout) == {"csmc", "ftsmc", "afoftsmc"}
    # scripts/realism_table.py reads these; they must be the file's gains.
    shipped = json.loads(REALISTIC.with_suffix(".tuned.json").read_text(encoding="utf-8"))
    assert shipped["source"] == "examples/tune/realistic.toml" and shipped["trials"] == 100
    for c, gains in spec.spaces.items():
        assert list(shipped["controllers"][c]["best"]) == [g.name for g in gains]


def test_trials_and_seed_overrides_only_apply_to_a_file() -> None:
    spec = TuneSpec.load(PAPER, trials=3, seed=7)
    assert (spec.trials, spec.seed) == (3, 7)
    # The file's condition sets give their own seeds: only the samplers change.
    assert (spec.train.seed, spec.heldout.seed) == (1, 2)
    with pytest.raises(exoctl.ConfigError, match="trials= applies to a tune file"):
        tune(spec, trials=4)
    with pytest.raises(exoctl.ConfigError, match="seed= applies to a tune file"):
        tune(spec, seed=8)
    with pytest.raises(exoctl.ConfigError, match="seed must be an integer >= 0"):
        TuneSpec.load(PAPER, seed=-1)


def test_an_interrupted_tune_leaves_no_output_and_resumes(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        """
        [tune]
        trials = 4
        batch = 2
        controllers = ["csmc"]
        [space.csmc]
        q_c = { low = 0.5, high = 50.0, log = true }
        [train]
        [[train.factors]]
        field = "duration"
        grid = [0.5, 0.6]
        [heldout]
        """,
    )
    calls = []

    def stop_after_first_round(done: int, total: int) -> None:
        calls.append(done)
        if done >= 3:  # the start and the first batch of two
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        tune(path, tmp_path / "out", progress=stop_after_first_round, quiet=True)
    assert not (tmp_path / "out").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]  # no staging left
    res = tune(path, tmp_path / "out", quiet=True)
    assert res.reused == 2 * 3  # the start and both candidates of round 1, 2 conditions each
    assert res.computed == 2 * 2 + 1 + 1  # round 2; the held-out start and tuned (1 condition)
    assert calls == [0, 1, 3]


def test_cmaes_sampler_is_seeded_too(tmp_path: Path) -> None:
    pytest.importorskip("cmaes")
    path = write(
        tmp_path,
        """
        [tune]
        trials = 4
        batch = 2
        startup = 0
        sampler = "cmaes"
        controllers = ["csmc"]
        [space.csmc]
        q_c = { low = 0.5, high = 50.0, log = true }
        eps = { low = 1e-3, high = 1.0, log = true }
        [train]
        [[train.factors]]
        field = "duration"
        grid = [0.5]
        [heldout]
        """,
    )
    a = tune(path, tmp_path / "a", quiet=True)
    b = tune(path, tmp_path / "b", quiet=True)
    assert [t.gains for t in a.trials] == [t.gains for t in b.trials]
    assert len({t.gains["q_c"] for t in a.trials if t.number >= 0}) == 4


def test_identical_candidates_each_get_one_score_per_condition(tmp_path: Path) -> None:
    """Two integer values for four candidates: repeats run once, each is scored whole."""
    path = write(
        tmp_path,
        """
        [tune]
        trials = 4
        batch = 4
        controllers = ["afoftsmc"]
        [space.afoftsmc]
        memory = { low = 1, high = 2 }
        [train]
        samples = 2
        [[train.factors]]
        field = "duration"
        grid = [0.3, 0.4]
        [[train.factors]]
        field = "disturbance.amplitude"
        uniform = [0.0, 10.0]
        [heldout]
        """,
    )
    res = tune(path, tmp_path / "out", quiet=True)
    trials = [t for t in res.trials if t.number >= 0]
    assert len({t.gains["memory"] for t in trials}) < len(trials)  # some candidate repeats
    by_memory: dict[int, Any] = {}
    for t in trials:
        assert t.score.conditions == 4 and t.score.failed == 0
        assert by_memory.setdefault(int(t.gains["memory"]), t.score) == t.score
    for memory, score in by_memory.items():
        alone = res.spec.study("afoftsmc", res.spec.train, [{"memory": memory}], "alone")
        table = exoctl.run_study(alone, tmp_path / f"alone{memory}", quiet=True).to_pandas()
        assert score_rows(table.to_dict("records"), res.spec.objective) == score


TINY = """
    [tune]
    name = "tiny"
    controllers = ["csmc"]
    [space.csmc]
    q_c = { low = 0.5, high = 50.0, log = true }
    [train]
    [[train.factors]]
    field = "duration"
    grid = [0.05]
    [heldout]
    [[heldout.factors]]
    field = "duration"
    grid = [0.06]
"""


def test_seeds_beyond_int64_are_refused_when_the_file_is_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path, TINY)
    big = 99999999999999999999999
    with pytest.raises(exoctl.ConfigError, match=r"seed must be an integer <= 9,223,372,036,854,"):
        TuneSpec.load(path, seed=big)
    # The held-out seed is the tune seed + 1: the largest tune seed leaves room for it.
    assert TuneSpec.load(path, seed=2**63 - 2).heldout.seed == 2**63 - 1
    with pytest.raises(exoctl.ConfigError, match=r"\[tune\] seed must be an integer <="):
        TuneSpec.load(write(tmp_path, TINY.replace("[tune]", "[tune]\nseed = 9223372036854775807")))
    with pytest.raises(exoctl.ConfigError, match=r"\[train\] seed must be an integer <="):
        TuneSpec.load(write(tmp_path, TINY.replace("[train]", f"[train]\nseed = {2**64}")))
    assert cli.main(["tune", str(path), "--seed", str(big), "--quiet"]) == 2
    assert "seed must be an integer <=" in capsys.readouterr().err
    assert not (tmp_path / "tiny").exists() and not (tmp_path / "tiny.store").exists()


def test_store_and_out_must_not_overlap_and_need_names(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, TINY)
    for store in ("x", "x/store"):
        with pytest.raises(exoctl.ConfigError, match="overlap: the output directory is replaced"):
            tune(path, "x", store=store, trials=1, quiet=True)
    with pytest.raises(exoctl.ConfigError, match="overlap"):
        tune(path, "x/out", store="x", trials=1, quiet=True)
    with pytest.raises(OSError, match="a chunk store needs a name of its own"):
        tune(path, "y", store="", trials=1, quiet=True)
    with pytest.raises(OSError, match="an output directory needs a name of its own"):
        tune(path, "", trials=1, quiet=True)
    assert cli.main(["tune", str(path), "--store", "x", "--out", "x", "--quiet"]) == 2
    assert "overlap" in capsys.readouterr().err
    for option in ("--store", "--out"):
        with pytest.raises(SystemExit) as exit_:
            cli.main(["tune", str(path), option, "", "--quiet"])
        assert exit_.value.code == 2
        assert "the output directory must not be empty" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tune.toml"]  # nothing written
    # Apart, they work.
    res = tune(path, "x", store="s", trials=1, quiet=True)
    assert res.out == Path("x") and (tmp_path / "s" / "csmc").is_dir()


def test_no_candidate_better_than_the_start_keeps_the_starting_gains(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Every candidate of eps over 600 decades diverges: the start is the result."""
    text = TINY.replace(
        "q_c = { low = 0.5, high = 50.0, log = true }",
        "eps = { low = 1e-300, high = 1e300, log = true }",
    ).replace("[tune]", "[tune]\ntrials = 2\nstartup = 1\nbatch = 2")
    res = tune(write(tmp_path, text), tmp_path / "o", quiet=True)
    candidate, start = res.candidate["csmc"], res.start["csmc"]
    assert candidate.score.failed == 1 and start.score.failed == 0
    assert candidate.score.objective > start.score.objective
    assert res.improved == {"csmc": False} and res.best["csmc"] is start
    assert res.heldout["csmc"]["tuned"] == res.heldout["csmc"]["start"]
    err = capsys.readouterr().err
    assert "warning: no candidate improved on the starting gains of csmc" in err
    report = (tmp_path / "o" / "report.txt").read_text()
    assert "warning: no candidate improved" in report
    assert "the starting gains (kept: no candidate improved on them)" in report
    written = (tmp_path / "o" / "tuned_csmc.toml").read_text()
    assert written.startswith("# exoctl scenario: csmc with its STARTING gains, NOT tuned")
    assert exoctl.Scenario.load(tmp_path / "o" / "tuned_csmc.toml") == res.spec.scenario("csmc", {})
    doc = json.loads((tmp_path / "o" / "tune.json").read_text())["controllers"]["csmc"]
    assert doc["improved"] is False and doc["best"] == {} and doc["best_trial"] == -1
    assert doc["best_candidate"]["trial"] == candidate.number


def test_store_inside_another_commands_output_is_refused_before_any_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, TINY)
    tune(path, "o_t", trials=1, quiet=True)
    before = sorted(p.name for p in (tmp_path / "o_t").iterdir())
    run_out = tmp_path / "r"
    run_out.mkdir()
    (run_out / "manifest.json").write_text("{}")  # as `exoctl run --out r` leaves it
    for store, marker in (("o_t", "tune.json"), ("o_t/deep", "tune.json"), ("r", "manifest")):
        with pytest.raises(exoctl.ConfigError, match=f"another exoctl command's .*{marker}"):
            tune(path, "o_x", store=store, trials=1, quiet=True)
    study_dir = tmp_path / "o_t.store" / "csmc"
    inner = next(study_dir.iterdir())  # a study directory of the tune's own store
    with pytest.raises(exoctl.ConfigError, match=r"holds \.exoctl-study\.json"):
        tune(path, "o_x", store=inner, trials=1, quiet=True)
    assert not (tmp_path / "o_x").exists() and not (tmp_path / "o_t" / "csmc").exists()
    assert sorted(p.name for p in (tmp_path / "o_t").iterdir()) == before
    # The tune's own store is fine, whatever it was called.
    assert tune(path, "o_x", store="o_t.store", trials=1, quiet=True).reused > 0


def test_rerunning_the_same_tune_replaces_its_own_outputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path, TINY.replace("[tune]", "[tune]\ntrials = 1"))
    out = tmp_path / "o"
    first = tune(path, out, quiet=True)
    again = tune(path, out, quiet=True)  # no --force needed: the same tune, resumed
    assert again.computed == 0 and again.best["csmc"].gains == first.best["csmc"].gains
    assert json.loads((out / "tune.json").read_text())["digest"] == first.spec.digest
    # Another seed is another tune: it needs --force, and the message says so.
    with pytest.raises(OSError, match=r"outputs of another tune \('tiny' .* seed 0\).*--force"):
        tune(path, out, seed=1, quiet=True)
    assert cli.main(["tune", str(path), "--out", str(out), "--seed", "1", "--quiet"]) == 1
    assert "use --force to replace them" in capsys.readouterr().err
    assert tune(path, out, seed=1, force=True, quiet=True).spec.seed == 1
