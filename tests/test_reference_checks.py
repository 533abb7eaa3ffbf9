"""References that are surely wrong are refused; units, columns and side say otherwise;
the fit report (printed by `exoctl run`/`paper`, `exoctl ref check`)."""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from conftest import PACKAGE_CSV
from exoctl import ConfigError, ReferenceSpec, Scenario, cli, reference, simulate

ROWS = PACKAGE_CSV.read_text(encoding="utf-8").splitlines()
HEADER = ROWS[0]


def _rewrite(tmp_path: Path, name: str, time: float = 1.0, angle: float = 1.0) -> Path:
    """The bundled stride with time and angles scaled (e.g. to ms or to degrees)."""
    lines = [HEADER]
    for row in ROWS[1:]:
        t, hip, knee = (float(x) for x in row.split(","))
        lines.append(f"{t * time!r},{hip * angle!r},{knee * angle!r}")
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _main(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli.main(list(argv))
    return status, out.getvalue(), err.getvalue()


CSMC = Scenario.paper().replace(controller="csmc", duration=1.0)

# ----------------------------------------------------------------------------- refusals


def test_degrees_read_as_radians_are_refused(tmp_path: Path) -> None:
    path = _rewrite(tmp_path, "deg.csv", angle=180 / math.pi)
    spec = ReferenceSpec(path=str(path))
    with pytest.raises(ConfigError) as info:
        simulate(CSMC.replace(reference=spec))
    message = str(info.value)
    assert message.startswith(f"{path}: line 2: hip angle 13.5 rad is beyond +-pi rad")
    assert "units = 'deg'" in message and "checks = false" in message
    # Saying so gives the bundled stride back, and a sane torque.
    said = ReferenceSpec(path=str(path), units="deg")
    np.testing.assert_allclose(said.samples().q, reference.load_bundled().q, rtol=1e-12)
    assert np.abs(simulate(CSMC.replace(reference=said)).tau).max() < 100.0
    # Without the checks the degrees run, with absurd torques (what happened before).
    wild = simulate(CSMC.replace(reference=ReferenceSpec(path=str(path), checks=False)))
    assert np.abs(wild.tau).max() > 1e4


def test_milliseconds_read_as_seconds_are_refused(tmp_path: Path) -> None:
    path = _rewrite(tmp_path, "ms.csv", time=1000.0)
    with pytest.raises(ConfigError, match=r"period of 1233.3 s is outside 0.3..5 s") as info:
        ReferenceSpec(path=str(path)).fit()
    assert "milliseconds" in str(info.value)
    fast = _rewrite(tmp_path, "fast.csv", time=0.1)
    with pytest.raises(ConfigError, match=r"period of 0.12333 s is outside"):
        ReferenceSpec(path=str(fast)).fit()


def test_a_partial_stride_is_refused(ik_mot: Path) -> None:
    half = ReferenceSpec(path=str(ik_mot), window=(0.6, 1.2))
    with pytest.raises(
        ConfigError, match=r"hip angle at the end of the stride is 38.6 deg"
    ) as info:
        half.fit()
    assert "window = [start, stop]" in str(info.value)
    assert (
        ReferenceSpec(path=str(ik_mot), window=(0.6, 1.2), checks=False).fit()[1].seam_deg[0] > 38
    )


def test_an_open_stride_is_checked_by_extrapolation() -> None:
    stride = reference.load_bundled()
    # Without its closing row the bundled stride is an open one; read as closed, its
    # last row (0.3 deg hip, 1.7 deg knee before the heel strike) is close to the first.
    open_stride = stride.subset(slice(0, -1))
    reference.check_plausible(open_stride, closed=False)
    reference.check_plausible(stride, closed=True)
    # The first half of a stride is not one, open or closed.
    half = stride.subset(slice(0, 37))
    for closed in (True, False):
        with pytest.raises(ConfigError, match="not one stride"):
            reference.check_plausible(half, closed=closed)


def test_the_shipped_references_pass() -> None:
    for spec in (ReferenceSpec(), Scenario.paper().reference):
        series, report = spec.fit()
        assert report.period == pytest.approx(74 / 60)
        assert series.harmonics == reference.DEFAULT_HARMONICS


# ----------------------------------------------------------------------------- options


def test_side_and_columns_of_an_opensim_file(ik_mot: Path) -> None:
    window = (0.616667, 1.85)
    right = reference.load_mot(ik_mot, window=window)
    left = reference.load_mot(ik_mot, window=window, side="l")
    by_name = reference.load_mot(
        ik_mot, window=window, columns=("time", "hip_flexion_l", "knee_angle_l")
    )
    assert np.array_equal(left.q, by_name.q) and not np.allclose(left.q, right.q)
    lines = ik_mot.read_text().splitlines()
    labels = lines[lines.index("endheader") + 1].split()
    first = lines[lines.index("endheader") + 2].split()
    full = reference.load_mot(ik_mot, side="l")
    assert full.q[0, 0] == pytest.approx(math.radians(float(first[labels.index("hip_flexion_l")])))
    assert full.q[1, 0] == pytest.approx(math.radians(float(first[labels.index("knee_angle_l")])))
    # The left stride over the same window passes the checks and fits as well.
    report = ReferenceSpec(path=str(ik_mot), window=window, side="l").fit()[1]
    assert max(report.max_residual_deg) < 1.0
    # units overrides inDegrees.
    as_rad = reference.load_mot(ik_mot, units="rad")
    np.testing.assert_allclose(np.radians(as_rad.q), reference.load_mot(ik_mot).q)


def test_columns_of_a_csv(tmp_path: Path) -> None:
    path = tmp_path / "named.csv"
    lines = ["frame,t,hip_deg,knee_deg"]
    for k, row in enumerate(ROWS[1:]):
        t, hip, knee = (float(x) for x in row.split(","))
        lines.append(f"{k},{t!r},{math.degrees(hip)!r},{math.degrees(knee)!r}")
    path.write_text("\n".join(lines) + "\n")
    s = reference.load_csv(path, units="deg", columns=("t", "hip_deg", "knee_deg"))
    np.testing.assert_allclose(s.q, reference.load_bundled().q, rtol=1e-12)
    with pytest.raises(ConfigError, match=r"line 1: expected the header"):
        reference.load_csv(path)
    with pytest.raises(ConfigError, match=r"line 1: missing column 'hip'"):
        reference.load_csv(path, columns=("t", "hip", "knee_deg"))


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"side": "l"}, "side applies to OpenSim .mot/.sto files"),
        ({"units": "grad"}, "units must be 'rad' or 'deg'"),
        ({"columns": ("a", "b")}, "columns must be 3 different column names"),
        ({"columns": ("a", "a", "b")}, "columns must be 3 different column names"),
        ({"columns": 3}, "columns must be 3 different column names"),
    ],
)
def test_bad_loader_options(options: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        reference.load(PACKAGE_CSV, **options)  # type: ignore[arg-type]


def test_mot_units_given_when_the_header_has_none(tmp_path: Path) -> None:
    path = tmp_path / "x.mot"
    path.write_text("endheader\ntime\thip_flexion_r\tknee_angle_r\n0\t10\t-5\n0.5\t12\t-6\n")
    with pytest.raises(ConfigError, match=r"units are unknown \(give units"):
        reference.load_mot(path)
    np.testing.assert_allclose(reference.load_mot(path, units="deg").q[:, 0], np.radians([10, -5]))


def test_reference_spec_fields_round_trip_and_validate(tmp_path: Path, ik_mot: Path) -> None:
    spec = ReferenceSpec(
        path=str(ik_mot),
        window=(0.616667, 1.85),
        units="deg",
        columns=["time", "hip_flexion_l", "knee_angle_l"],  # type: ignore[arg-type]
        checks=False,
    )
    assert spec.columns == ("time", "hip_flexion_l", "knee_angle_l")
    sc = Scenario.paper().replace(reference=spec)
    assert Scenario.from_toml(sc.to_toml()) == sc
    hash(sc)
    left = Scenario.paper().replace(reference=ReferenceSpec(path=str(ik_mot), side="l"))
    assert Scenario.from_toml(left.to_toml()).reference.side == "l"
    for kwargs, message in [
        ({"units": "degrees"}, "ReferenceSpec: units must be 'rad' or 'deg', got 'degrees'"),
        ({"side": "left"}, "ReferenceSpec: side must be 'r' or 'l'"),
        ({"columns": "time,hip,knee"}, "ReferenceSpec: columns must be 3 different"),
        ({"columns": ("t", "h", "k"), "side": "l"}, "ReferenceSpec: give either columns or side"),
        ({"checks": "no"}, "ReferenceSpec.checks must be true or false"),
    ]:
        with pytest.raises(ConfigError, match=message):
            ReferenceSpec(**kwargs)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"\[reference\] ReferenceSpec: units"):
        Scenario.from_toml('[reference]\nunits = "grad"\n')


# ----------------------------------------------------------------------------- the report


def test_fit_report_of_the_bundled_stride() -> None:
    _, report = ReferenceSpec().fit()
    # The residuals quoted beside DEFAULT_HARMONICS in reference.py.
    assert [round(x, 2) for x in report.max_residual_deg] == [0.30, 0.21]
    assert [round(x, 2) for x in report.rms_residual_deg] == [0.09, 0.08]
    assert report.samples == 74 and report.harmonics == 12
    assert report.summary() == (
        "reference healthy_gait_hip_knee.csv: 12 harmonics, period 1.2333 s, "
        "max residual 0.30 deg hip, 0.21 deg knee (74 samples)"
    )
    doc = json.loads(json.dumps(report.to_dict()))
    assert doc["period_s"] == report.period and len(doc["seam_deg"]) == 2


def test_run_prints_and_saves_the_fit_report(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    Scenario.paper().replace(controller="csmc", duration=0.2).save(path)
    status, stdout, stderr = _main("run", str(path), "--out", str(tmp_path / "out"))
    assert status == 0, stderr
    line = ReferenceSpec().fit()[1].summary()
    assert line in stdout.splitlines()
    saved = json.loads((tmp_path / "out" / "fit_report.json").read_text())
    assert saved == json.loads(json.dumps(ReferenceSpec().fit()[1].to_dict()))


def test_run_refuses_degrees_before_writing_anything(tmp_path: Path) -> None:
    deg = _rewrite(tmp_path, "deg.csv", angle=180 / math.pi)
    path = tmp_path / "s.toml"
    CSMC.replace(reference=ReferenceSpec(path=str(deg))).save(path)
    status, _, stderr = _main("run", str(path), "--out", str(tmp_path / "out"))
    assert status == 2 and "are the angles in degrees?" in stderr
    assert not (tmp_path / "out").exists()


def test_ref_check_prints_the_report_and_plots(tmp_path: Path, ik_mot: Path) -> None:
    import matplotlib.image

    png = tmp_path / "left.png"
    status, stdout, stderr = _main(
        "ref",
        "check",
        str(ik_mot),
        "--side",
        "l",
        "--window",
        "0.616667",
        "1.85",
        "--out",
        str(png),
    )
    assert status == 0, stderr
    assert stdout.startswith(f"reference {ik_mot}[0.616667:1.85]: 12 harmonics, period 1.2333 s")
    image = matplotlib.image.imread(png)
    assert image.ndim == 3 and image[..., :3].std() > 0.01


def test_ref_check_of_a_wrong_file_still_plots_and_exits_2(tmp_path: Path) -> None:
    deg = _rewrite(tmp_path, "deg.csv", angle=180 / math.pi)
    png = tmp_path / "deg.png"
    status, stdout, stderr = _main("ref", "check", str(deg), "--out", str(png))
    assert status == 2 and png.is_file()
    assert "are the angles in degrees?" in stderr and "--units deg" in stderr
    assert stdout.startswith("reference")
    status, stdout, _ = _main("ref", "check", str(deg), "--units", "deg", "--out", str(png))
    assert status == 0 and "max residual 0.30 deg hip, 0.21 deg knee" in stdout
    assert _main("ref", "check", str(deg), "--no-checks", "--out", str(png))[0] == 0
