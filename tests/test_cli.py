"""The ``exoctl`` command end to end: every output file, the printed table, exit codes."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import NamedTuple

import numpy as np
import pytest

import exoctl
from exoctl import cli, metrics, paper
from exoctl.scenario import Scenario
from exoctl.simulation import SERIES

PAPER_FILES = {
    "fit_report.json",
    "manifest.json",
    "fig3_tracking.png",
    "fig4_torque.png",
    "fig5_error.png",
    "fig6_sliding.png",
    "metrics.csv",
    "metrics.json",
    "scenario.toml",
    *(
        f"{kind}_{c}.{ext}"
        for c in ("afoftsmc", "csmc", "ftsmc")
        for kind, ext in (("timeseries", "csv"), ("states", "sto"), ("controls", "sto"))
    ),
}
CONTROLLERS = ("afoftsmc", "csmc", "ftsmc")


class Run(NamedTuple):
    status: int
    stdout: str
    stderr: str


def _main(*argv: str) -> Run:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli.main(list(argv))
    return Run(status, out.getvalue(), err.getvalue())


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Run, Path]:
    out = tmp_path_factory.mktemp("paper")
    return _main("paper", "--out", str(out)), out


def test_paper_writes_every_file(paper_run: tuple[Run, Path]) -> None:
    run, out = paper_run
    assert run.status == 0, run.stderr
    assert run.stderr == ""
    assert {p.name for p in out.iterdir()} == PAPER_FILES  # and no temporary files
    assert f"wrote {len(PAPER_FILES)} files to {out}" in run.stdout


def test_paper_prints_three_finite_rows_beside_the_published_ones(
    paper_run: tuple[Run, Path],
) -> None:
    run, out = paper_run
    lines = run.stdout.splitlines()
    ours = [line.split() for line in lines if line.split()[1:2] == ["exoctl"]]
    published = [line.split() for line in lines if line.split()[:1] == ["paper"]]
    assert [row[0] for row in ours] == ["AFOFTSMC", "CSMC", "FTSMC"]
    assert len(published) == 3
    values = np.array([[float(x) for x in row[2:]] for row in ours])
    assert values.shape == (3, 6) and np.all(np.isfinite(values))
    for row, pub in zip(published, paper.TABLE1, strict=True):
        printed = [float(x.rstrip("*")) for x in row[1:]]
        assert printed == [
            pub.hip_rmse,
            pub.hip_mae,
            pub.hip_max,
            pub.knee_rmse,
            pub.knee_mae,
            pub.knee_max,
        ]
    assert "0.0370*" in run.stdout and "errata item 17" in run.stdout
    # The printed numbers are the ones in metrics.csv (to the 4 decimals shown).
    rows = {r["controller"]: r for r in csv.DictReader((out / "metrics.csv").open())}
    for name, printed in zip(CONTROLLERS, values, strict=True):
        keys = ("hip_rmse", "hip_mae", "hip_max", "knee_rmse", "knee_mae", "knee_max")
        np.testing.assert_allclose(printed, [float(rows[name][k]) for k in keys], atol=5e-5)


def _timeseries(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return {name: data[:, i] for i, name in enumerate(header)}


def test_paper_timeseries_and_metrics_agree(paper_run: tuple[Run, Path]) -> None:
    _, out = paper_run
    rows = {r["controller"]: r for r in csv.DictReader((out / "metrics.csv").open())}
    assert list(rows) == list(CONTROLLERS)
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["plant"] == "continuous" and doc["n_steps"] == 3000 and doc["dt"] == 0.001
    assert doc["exoctl_version"] == exoctl.__version__
    assert set(doc["units"]) == set(metrics.COLUMNS[1:])
    assert doc["published_table1"]["ftsmc"]["hip_mae"] == 0.037
    assert doc["published_inconsistent"][0]["field"] == "hip_mae"
    for name in CONTROLLERS:
        ts = _timeseries(out / f"timeseries_{name}.csv")
        # The header is result.COLUMNS, the names to_pandas() gives.
        assert list(ts) == list(exoctl.result.COLUMNS)
        assert list(ts)[1:4] == ["q_hip [rad]", "q_knee [rad]", "qd_hip [rad/s]"]
        assert len(ts) == 1 + 2 * len(SERIES)
        assert ts["t [s]"].shape == (3000,)
        np.testing.assert_allclose(ts["t [s]"], np.arange(3000) * 0.001, atol=1e-12)
        e = np.vstack([ts[f"q_ref_{j} [rad]"] - ts[f"q_{j} [rad]"] for j in ("hip", "knee")])
        tau = np.vstack([ts[f"tau_{j} [N·m]"] for j in ("hip", "knee")])
        # metrics.csv is exactly what the time series give (written at full precision).
        row = metrics.summarize(SimpleNamespace(e=e, tau=tau, controller=name))
        for key, value in row.as_dict().items():
            if key != "controller":
                assert float(rows[name][key]) == pytest.approx(value, rel=1e-12, abs=1e-15)
                assert doc["results"][name][key] == float(rows[name][key])
        assert row.knee_max >= 0.0529 - 1e-12  # the initial knee error


def test_paper_scenario_file_reruns(paper_run: tuple[Run, Path]) -> None:
    _, out = paper_run
    text = (out / "scenario.toml").read_text()
    assert text.startswith("# `exoctl paper --plant continuous` ran this scenario")
    assert Scenario.load(out / "scenario.toml") == Scenario.paper()


def test_paper_pngs_are_images(paper_run: tuple[Run, Path]) -> None:
    import matplotlib.image

    _, out = paper_run
    for name in sorted(PAPER_FILES):
        if name.endswith(".png"):
            image = matplotlib.image.imread(out / name)
            assert image.ndim == 3 and image.shape[0] > 300, name
            assert image[..., :3].std() > 0.01, name


def test_paper_discrete_plant(tmp_path: Path) -> None:
    run = _main("paper", "--out", str(tmp_path), "--plant", "discrete")
    assert run.status == 0, run.stderr
    assert "plant=discrete" in run.stdout
    assert Scenario.load(tmp_path / "scenario.toml").plant == "discrete"
    assert json.loads((tmp_path / "metrics.json").read_text())["plant"] == "discrete"


def test_run_a_scenario_file(tmp_path: Path) -> None:
    path = tmp_path / "short.toml"
    Scenario.paper().replace(controller="csmc", duration=0.5).save(path)
    out = tmp_path / "result"
    run = _main("run", str(path), "--out", str(out))
    assert run.status == 0, run.stderr
    assert {p.name for p in out.iterdir()} == {
        "fit_report.json",
        "manifest.json",
        "fig3_tracking.png",
        "fig4_torque.png",
        "fig5_error.png",
        "fig6_sliding.png",
        "metrics.csv",
        "metrics.json",
        "scenario.toml",
        "timeseries_csmc.csv",
        "states_csmc.sto",
        "controls_csmc.sto",
    }
    assert Scenario.load(out / "scenario.toml") == Scenario.load(path)
    data_rows = [line.split() for line in run.stdout.splitlines() if line.startswith("csmc")]
    assert len(data_rows) == 1 and all(math.isfinite(float(x)) for x in data_rows[0][1:])
    assert _timeseries(out / "timeseries_csmc.csv")["t [s]"].shape == (500,)


def test_run_default_output_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    Scenario.paper().replace(duration=0.1).save(tmp_path / "quick.toml")
    assert _main("run", "quick.toml").status == 0
    assert (tmp_path / "out" / "quick" / "metrics.csv").is_file()


@pytest.mark.parametrize(
    ("content", "status", "message"),
    [
        (None, 2, "cannot read"),
        ('controller = "csmc"\nduration = = 1\n', 2, "invalid TOML: .*line 2"),
        ("speed = 3\n", 2, "unknown key 'speed'"),
        ('controller = "csmc"\n[params]\nq_c = [1e6, 1e6]\n', 2, "controller 'csmc': .*q_c"),
        ('[reference]\npath = "missing.csv"\n', 2, "cannot read .*missing.csv: No such file"),
    ],
)
def test_run_bad_input_gives_a_message_and_exit_status(
    tmp_path: Path, content: str | None, status: int, message: str
) -> None:
    path = tmp_path / "bad.toml"
    if content is not None:
        path.write_text(content)
    run = _main("run", str(path), "--out", str(tmp_path / "out"))
    assert run.status == status
    assert run.stderr.startswith("exoctl: error: ")
    assert re.search(message, run.stderr), run.stderr
    assert "Traceback" not in run.stderr
    assert not (tmp_path / "out").exists()


def test_unwritable_output_directory(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    path = tmp_path / "s.toml"
    Scenario.paper().replace(duration=0.05).save(path)
    run = _main("run", str(path), "--out", str(blocker / "sub"))
    assert run.status == 1
    assert run.stderr.startswith("exoctl: error: cannot write")


def test_console_script_errors_have_no_traceback(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "exoctl.cli", "run", str(tmp_path / "missing.toml")]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 2
    assert proc.stderr.startswith("exoctl: error: cannot read")
    assert "Traceback" not in proc.stderr
    usage = subprocess.run(
        [sys.executable, "-m", "exoctl.cli", "paper", "--plant", "rk4"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert usage.returncode == 2 and "invalid choice: 'rk4'" in usage.stderr
    version = subprocess.run(
        [sys.executable, "-m", "exoctl.cli", "--version"], capture_output=True, text=True
    )
    assert version.stdout.strip() == f"exoctl {exoctl.__version__}"


def test_console_script_entry_point() -> None:
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        eps = distribution("exoctl").entry_points
    except PackageNotFoundError:
        pytest.skip("exoctl is not installed")
    (ep,) = [ep for ep in eps if ep.group == "console_scripts" and ep.name == "exoctl"]
    assert ep.load() is cli.main


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path: Path) -> None:
    from exoctl._io import atomic_write, atomic_writer

    target = tmp_path / "metrics.csv"
    atomic_write(target, "old\n")
    with pytest.raises(RuntimeError), atomic_writer(target) as f:
        f.write("half a fi")
        raise RuntimeError("crash while writing")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.csv"]
    atomic_write(target, b"new\n")
    assert target.read_bytes() == b"new\n"
    assert target.stat().st_mode & 0o777 != 0o600  # not the temporary file's mode


def test_paper_presets_are_the_scenario_modules_list(capsys: pytest.CaptureFixture[str]) -> None:
    from exoctl.scenario import PRESETS

    for name in PRESETS:
        assert cli._parser().parse_args(["paper", "--preset", name]).preset == name
    with pytest.raises(SystemExit) as info:
        cli._parser().parse_args(["paper", "--preset", "realstic"])
    assert info.value.code == 2
    assert "choose from " + ", ".join(repr(p) for p in PRESETS) in capsys.readouterr().err


def test_a_long_output_name_is_quoted_cut_short(tmp_path: Path) -> None:
    # A 300-character --out was quoted whole (twice as long with its lock file's name).
    path = tmp_path / "s.toml"
    Scenario.paper().replace(duration=0.01).save(path)
    run = _main("run", str(path), "--out", str(tmp_path / ("a" * 300)), "--quiet")
    assert run.status == cli.EXIT_WRITE_ERROR
    assert "File name too long" in run.stderr and "characters)" in run.stderr
    assert len(run.stderr) < 200
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


@pytest.mark.parametrize(
    ("out", "message"),
    [
        ("r.pdf", "the plot is a PNG file: name it NAME.png, got 'r.pdf'"),
        ("r.xyz", "the plot is a PNG file: name it NAME.png, got 'r.xyz'"),
        ("", "the PNG file name must not be empty"),
    ],
)
def test_ref_check_out_must_be_a_png_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, out: str, message: str
) -> None:
    # r.pdf got PNG bytes under its name, and '' was called an "output directory".
    monkeypatch.chdir(tmp_path)
    csv_file = Path(exoctl.__file__).parent / "data" / "healthy_gait_hip_knee.csv"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), pytest.raises(SystemExit) as info:
        cli.main(["ref", "check", str(csv_file), "--out", out])
    assert info.value.code == cli.EXIT_BAD_INPUT
    assert message in err.getvalue() and "directory" not in err.getvalue()
    assert list(tmp_path.iterdir()) == []
    run = _main("ref", "check", str(csv_file), "--out", "R.PNG")
    assert run.status == 0 and (tmp_path / "R.PNG").read_bytes()[:4] == b"\x89PNG"


def test_writing_into_a_missing_folder_names_the_target(tmp_path: Path) -> None:
    # The error named the hidden temporary file (.x.sto.orn00yin.tmp).
    sc = Scenario.paper().replace(duration=0.01)
    result = exoctl.simulate(sc)
    missing = tmp_path / "nodir"
    for save, name in ((lambda p: sc.save(p), "x.toml"), (lambda p: result.to_sto(p), "x.sto")):
        with pytest.raises(FileNotFoundError, match=r"its folder '.*nodir' does not exist") as e:
            save(missing / name)
        assert e.value.filename == str(missing / name)
    assert list(tmp_path.iterdir()) == []


_FULL = Path("/dev/full")


def _to_full(argv: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    with _FULL.open("w") as full:
        return subprocess.run(
            [sys.executable, "-m", "exoctl.cli", *argv],
            cwd=cwd,
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            check=False,
        )


@pytest.mark.skipif(not _FULL.exists(), reason="needs /dev/full")
def test_a_full_stdout_is_a_write_error_for_a_command_that_prints(tmp_path: Path) -> None:
    # params prints with print(), not through cli._Stdout.say: the same rule applies.
    proc = _to_full(["params"], tmp_path)
    assert proc.returncode == cli.EXIT_WRITE_ERROR, proc.stderr
    assert proc.stderr == "exoctl: error: cannot write to stdout: No space left on device\n"


@pytest.mark.skipif(not _FULL.exists(), reason="needs /dev/full")
def test_a_full_stdout_keeps_the_joint_limit_status(tmp_path: Path) -> None:
    (tmp_path / "jl.toml").write_text(
        'controller = "ftsmc"\nduration = 0.5\n[params]\nlaw = "literal"\n[limits]\n'
        "joint_min = [-0.6981317007977318, -2.0943951023931953]\n"
        "joint_max = [2.0943951023931953, 0.17453292519943295]\n"
    )
    proc = _to_full(["run", "jl.toml", "--out", "J", "--quiet"], tmp_path)
    assert proc.returncode == cli.EXIT_JOINT_LIMIT, proc.stderr
    assert "safe stop at step" in proc.stderr
    assert proc.stderr.rstrip().endswith("cannot write to stdout: No space left on device")
    manifest = json.loads((tmp_path / "J" / "manifest.json").read_text())
    assert manifest["status"] == "partial"


def test_a_reader_that_went_away_is_no_error(tmp_path: Path) -> None:
    proc = subprocess.run(
        f"{sys.executable} -m exoctl.cli params | head -c 1",
        shell=True,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.stdout and proc.stderr == ""


def test_a_symlink_loop_as_reference_is_bad_input(tmp_path: Path) -> None:
    (tmp_path / "a.csv").symlink_to("b.csv")
    (tmp_path / "b.csv").symlink_to("a.csv")
    (tmp_path / "s.toml").write_text('[reference]\npath = "a.csv"\n')
    run = _main("run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"))
    assert run.status == cli.EXIT_BAD_INPUT
    assert "symlink loop" in run.stderr.lower() and "Traceback" not in run.stderr
    check = _main("ref", "check", str(tmp_path / "a.csv"), "--out", str(tmp_path / "r.png"))
    assert check.status == cli.EXIT_BAD_INPUT
    assert "a symlink loop, not a file" in check.stderr
