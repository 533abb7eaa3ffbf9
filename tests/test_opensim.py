"""OpenSim plants: accuracy against the built-in plant, the step-k timing self-check, the
subject01 leg extraction, a short human-model run, and the error without ``opensim``.

Every test that needs ``opensim`` is skipped without it, unless ``EXOCTL_REQUIRE_OPENSIM``
is set (``scripts/check.sh`` sets it, so CI fails instead of skipping).
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import exoctl
from exoctl.plants import opensim as opensim_plant
from exoctl.plants.opensim import OpenSimNotInstalledError, OpenSimPlant
from exoctl.scenario import ExoLinks, LegScale, LegSpec, ModelSpec, Scenario

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
from _replay import builtin_open_loop  # scripts/ is not a package

CONTROLLERS = ("afoftsmc", "csmc", "ftsmc")


def _have_opensim() -> bool:
    try:
        import opensim  # noqa: F401
    except ImportError:
        return False
    return True


if _have_opensim():
    needs_opensim = pytest.mark.skipif(False, reason="opensim is installed")
elif os.environ.get("EXOCTL_REQUIRE_OPENSIM"):
    needs_opensim = pytest.mark.usefixtures("_fail_without_opensim")
else:
    needs_opensim = pytest.mark.skip(reason='opensim not installed: pip install "exoctl[opensim]"')


@pytest.fixture
def _fail_without_opensim() -> None:
    pytest.fail("EXOCTL_REQUIRE_OPENSIM is set but `import opensim` fails")


# --------------------------------------------------------------------------- built-in plant


def test_open_loop_helper_is_the_builtin_plant() -> None:
    # Replaying a closed-loop run's torques (control + disturbance) must reproduce its
    # states exactly: the helper is the core's own plant.
    res = exoctl.simulate(Scenario.paper().replace(duration=0.5))
    x = builtin_open_loop(
        res.scenario.leg.build(),
        [res.q[0, 0], res.q[1, 0], res.qd[0, 0], res.qd[1, 0]],
        res.tau + res.disturbance,
        res.scenario.dt,
    )
    assert x[:2].tobytes() == res.q.tobytes()
    assert x[2:].tobytes() == res.qd.tobytes()


# --------------------------------------------------------------------------- opensim-leg


@needs_opensim
def test_zero_torque_swing_matches_the_builtin_plant() -> None:
    # Released from 30 deg hip flexion, no torque, 1 s: OpenSim (RK-Merson, accuracy 1e-10)
    # against the built-in RK4 plant.
    leg = exoctl.LegParams.winter()
    x0 = (math.radians(30.0), 0.0, 0.0, 0.0)
    n = 1000
    plant = OpenSimPlant.leg(leg)
    plant.reset(x0)
    states = []
    for _ in range(n):
        states.append(plant.state())
        plant.step((0.0, 0.0))
    ours = np.array(states).T
    builtin = builtin_open_loop(leg, x0, np.zeros((2, n)), 0.001)
    assert np.abs(ours[:2] - builtin[:2]).max() < 1e-8
    assert np.abs(ours[2:] - builtin[2:]).max() < 1e-7
    assert plant.time == pytest.approx(1.0, abs=1e-12)
    # It is a real swing, not a leg at rest: the hip passes through the vertical.
    assert ours[0].min() < 0.0


@needs_opensim
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_closed_loop_paper_run_matches_the_builtin_plant(controller: str) -> None:
    sc = Scenario.paper().replace(controller=controller)
    builtin = exoctl.simulate(sc)
    ours = exoctl.simulate(sc.replace(plant="opensim-leg"))
    assert isinstance(ours, exoctl.Result)
    assert ours.t.shape == (3000,) and ours.q.shape == (2, 3000)
    for name in ("t", "q", "qd", "q_ref", "qd_ref", "tau", "s", "disturbance"):
        a = getattr(ours, name)
        assert a.dtype == np.float64 and a.flags.c_contiguous and not a.flags.writeable
    assert np.abs(ours.q - builtin.q).max() < 1e-6
    np.testing.assert_array_equal(ours.q_ref, builtin.q_ref)
    np.testing.assert_array_equal(ours.disturbance, builtin.disturbance)
    assert np.abs(ours.tau - builtin.tau).max() < 1e-3 * np.abs(builtin.tau).max()


@needs_opensim
def test_leg_model_maps_leg_params_exactly() -> None:
    import opensim

    leg = exoctl.LegParams.winter().with_exo(thigh_mass=2.0, thigh_com=0.1, shank_mass=1.0)
    model = opensim_plant.build_leg_model(leg)
    model.initSystem()
    bodies = model.getBodySet()
    femur, tibia = bodies.get("femur_r"), bodies.get("tibia_r")
    assert femur.getMass() == leg.m1 and tibia.getMass() == leg.m2
    assert [femur.getMassCenter().get(i) for i in range(3)] == [0.0, -leg.lc1, 0.0]
    assert [tibia.getMassCenter().get(i) for i in range(3)] == [0.0, -leg.lc2, 0.0]
    assert femur.getInertia().getMoments().get(2) == leg.i1
    assert tibia.getInertia().getMoments().get(2) == leg.i2
    knee = opensim.PinJoint.safeDownCast(model.getJointSet().get("knee_r"))
    xform = knee.getParentFrame().findTransformInBaseFrame()  # keep alive: p() is a view
    assert [xform.p().get(i) for i in range(3)] == [0.0, -leg.l1, 0.0]
    assert model.getGravity().get(1) == -leg.g
    for c in ("hip_flexion_r", "knee_angle_r"):
        motor = opensim.CoordinateActuator.safeDownCast(model.getForceSet().get(f"{c}_exo"))
        assert motor.getOptimalForce() == 1.0 and motor.get_coordinate() == c


@needs_opensim
def test_plant_errors() -> None:
    import opensim

    with pytest.raises(exoctl.ConfigError, match="no coordinate 'hip_flexion_r'"):
        OpenSimPlant(opensim.Model(), dt=0.001, accuracy=1e-8)
    plant = OpenSimPlant.leg(exoctl.LegParams.winter())
    with pytest.raises(RuntimeError, match="reset"):
        plant.step((0.0, 0.0))
    plant.reset((0.1, -0.2, 0.0, 0.0))
    assert plant.step((0.0, 0.0)) == plant.state()


# --------------------------------------------------------------------------- one runner


@needs_opensim
def test_torque_limits_hold_on_the_opensim_plant() -> None:
    # Today's AFOFTSMC asks 530 / 243 N·m at the first step; the motors give at most
    # 100 / 60, at every step, on OpenSim as on the built-in plant.
    limits = exoctl.LimitsSpec(max_torque=(100.0, 60.0))
    sc = Scenario.paper().replace(duration=0.5, limits=limits)
    ours = exoctl.simulate(sc.replace(plant="opensim-leg"))
    assert np.all(np.abs(ours.tau[0]) <= 100.0) and np.all(np.abs(ours.tau[1]) <= 60.0)
    assert np.abs(ours.tau[0]).max() == 100.0  # the limit is active, not merely unreached
    builtin = exoctl.simulate(sc)
    assert np.abs(ours.q - builtin.q).max() < 1e-6


@needs_opensim
def test_joint_range_stop_fires_on_opensim_as_on_the_builtin_plant() -> None:
    # FTSMC's literal law (51) runs away; the exoskeleton's joint range stops it safely.
    sc = Scenario.paper().replace(
        controller="ftsmc", params={"law": "literal"}, limits=exoctl.LimitsSpec.exoskeleton()
    )
    with pytest.raises(exoctl.JointLimitError) as builtin:
        exoctl.simulate(sc)
    with pytest.raises(exoctl.JointLimitError) as ours:
        exoctl.simulate(sc.replace(plant="opensim-leg"))
    assert abs(ours.value.step - builtin.value.step) <= 1
    assert ours.value.joint == builtin.value.joint
    partial = exoctl.Result.from_arrays(sc, ours.value.partial)
    assert partial.n_steps == ours.value.step
    assert np.all(np.abs(partial.tau) <= 100.0)


# --------------------------------------------------------------------------- timing check


class _LatePlant(OpenSimPlant):
    """A broken loop: integrates first and sets the torque after, so it acts one step late."""

    def step(self, tau: Sequence[float]) -> tuple[float, float, float, float]:
        self.k += 1
        self._manager.integrate(self.k * self.dt)
        st = self._manager.getState()
        self._motors[0].setOverrideActuation(st, float(tau[0]))
        self._motors[1].setOverrideActuation(st, float(tau[1]))
        return self.state()


@needs_opensim
def test_timing_check_proves_the_torque_acts_during_its_step() -> None:
    leg = exoctl.LegParams.winter()
    plant = OpenSimPlant.leg(leg)
    plant.reset((0.2, -0.3, 0.5, -0.4))
    check = plant.check_timing(leg)
    assert check.ok
    assert check.ratio == pytest.approx((0.5, 0.5), abs=1e-4)
    # The model is the nominal leg, so the first-order response matches closely.
    np.testing.assert_allclose(check.dqd, check.expected_dqd, rtol=1e-3)
    # The check leaves the plant at its initial state.
    assert plant.state() == pytest.approx((0.2, -0.3, 0.5, -0.4), abs=1e-15)
    assert plant.k == 0


@needs_opensim
def test_timing_check_catches_a_torque_one_step_late() -> None:
    leg = exoctl.LegParams.winter()
    late = _LatePlant(opensim_plant.build_leg_model(leg), dt=0.001, accuracy=1e-10)
    late.reset((0.2, -0.3, 0.0, 0.0))
    check = late.check_timing(leg)
    assert not check.ok
    assert np.abs(check.dqd).max() < 1e-12
    # A plant that knows the controller's leg checks itself at every reset, and the run
    # refuses a late loop: the plant error's cause is the failed check.
    late.nominal = leg
    sc = Scenario.paper().replace(plant="opensim-leg", duration=0.01)
    with pytest.raises(exoctl.PlantError, match="timing self-check failed") as info:
        exoctl.simulate(sc, plant=late)
    assert info.value.step == 0 and isinstance(info.value.__cause__, exoctl.ExoError)


# --------------------------------------------------------------------------- subject01


def _simm_spline_at_zero(axis: ET.Element) -> float:
    import opensim

    mult = axis.find("MultiplierFunction")
    assert mult is not None
    spline = mult.find("function/SimmSpline")
    assert spline is not None
    xs = [float(v) for v in spline.findtext("x", "").split()]
    ys = [float(v) for v in spline.findtext("y", "").split()]
    f = opensim.SimmSpline()
    for x, y in zip(xs, ys, strict=True):
        f.addPoint(x, y)
    return float(f.calcValue(opensim.Vector(1, 0.0))) * float(mult.findtext("scale", ""))


def _vec(body: ET.Element, tag: str) -> list[float]:
    return [float(v) for v in body.findtext(tag, "").split()]


@needs_opensim
def test_subject01_extraction_against_the_file_by_hand() -> None:
    root = ET.parse(opensim_plant.human_model_path()).getroot()
    body = {b.get("name"): b for b in root.iter("Body")}
    frames: dict[tuple[str, str], list[float]] = {}
    for joint in root.find("Model/JointSet/objects") or []:
        for frame in joint.iter("PhysicalOffsetFrame"):
            frames[(str(joint.get("name")), str(frame.get("name")))] = _vec(frame, "translation")
            assert _vec(frame, "orientation") == [0.0, 0.0, 0.0]
    # Thigh: femur_r as is; the hip centre is the femur origin.
    assert frames[("hip_r", "femur_r_offset")] == [0.0, 0.0, 0.0]
    m1 = float(body["femur_r"].findtext("mass", ""))
    com1 = _vec(body["femur_r"], "mass_center")
    i1 = _vec(body["femur_r"], "inertia")[2]
    # Knee centre at knee_angle_r = 0: the knee's translation splines times their scale.
    knee = root.find("Model/JointSet/objects/CustomJoint[@name='knee_r']/SpatialTransform")
    assert knee is not None
    axes = {a.get("name"): a for a in knee.iter("TransformAxis")}
    kx, ky = (_simm_spline_at_zero(axes[n]) for n in ("translation1", "translation2"))
    # Shank + foot in the tibia frame: talus at the ankle offset, calcn at the subtalar
    # offset in talus, toes at the mtp offset in calcn (all frames unrotated).
    talus = np.array(frames[("ankle_r", "tibia_r_offset")])
    calcn = talus + frames[("subtalar_r", "talus_r_offset")]
    toes = calcn + frames[("mtp_r", "calcn_r_offset")]
    parts = [("tibia_r", np.zeros(3)), ("talus_r", talus), ("calcn_r", calcn), ("toes_r", toes)]
    ms = np.array([float(body[n].findtext("mass", "")) for n, _ in parts])
    coms = np.array([o + _vec(body[n], "mass_center") for n, o in parts])[:, :2]
    izz = np.array([_vec(body[n], "inertia")[2] for n, _ in parts])
    m2 = ms.sum()
    com2 = (ms[:, None] * coms).sum(axis=0) / m2
    i2 = (izz + ms * ((coms - com2) ** 2).sum(axis=1)).sum()

    ex = opensim_plant.extract_leg()
    p = ex.params
    assert p.m1 == pytest.approx(m1, rel=1e-14)
    assert p.lc1 == pytest.approx(math.hypot(com1[0], com1[1]), rel=1e-14)
    assert p.i1 == pytest.approx(i1, rel=1e-14)
    assert p.l1 == pytest.approx(math.hypot(kx, ky), rel=1e-12)
    assert ex.knee_in_femur == pytest.approx((kx, ky), rel=1e-12)
    assert p.m2 == pytest.approx(m2, rel=1e-14)
    assert ex.shank_com == pytest.approx(tuple(com2), rel=1e-12)
    assert p.lc2 == pytest.approx(float(np.hypot(*com2)), rel=1e-12)
    assert p.i2 == pytest.approx(i2, rel=1e-12)
    assert p.l2 == pytest.approx(-talus[1], rel=1e-14)
    assert p.g == pytest.approx(9.80665, rel=1e-14)
    # The rounded values the data's provenance notes give (gait10dof18musc subject01).
    assert (round(p.m1, 3), round(p.m2, 3), round(p.l1, 3), round(p.l2, 3)) == (
        8.984,
        5.094,
        0.454,
        0.425,
    )
    assert (round(com2[0], 3), round(com2[1], 3), round(p.lc2, 3)) == (0.018, -0.262, 0.262)
    assert round(p.i2, 3) == 0.132  # README: 0.133 for subject01_simbody (tibia Izz 0.0494)


def test_bundled_model_is_the_shared_file(shared_data: Path) -> None:
    shared = shared_data / "opensim-models/Pipelines/Gait10dof18musc/OutputReference"
    bundled = opensim_plant.human_model_path().read_bytes()
    assert bundled == (shared / "subject01.osim").read_bytes()


# --------------------------------------------------------------------------- opensim-human


@needs_opensim
def test_human_closed_loop_tracks_within_bound() -> None:
    # 0.3 s of AFOFTSMC on the musculoskeletal model, nominal leg extracted from it.
    sc = Scenario.paper(plant="opensim-human").replace(duration=0.3)
    sc = sc.replace(leg=LegSpec(params=opensim_plant.model_leg(sc)))
    assert sc.leg.params == opensim_plant.subject01_leg()
    res = exoctl.simulate(sc)
    for name in ("q", "qd", "tau", "s"):
        assert np.all(np.isfinite(getattr(res, name)))
    e = np.abs(res.e)
    assert e[1, 0] == pytest.approx(0.0529)
    # Bound: the hip stays within 1e-3 rad of the reference, the knee never exceeds its
    # initial error and is within 5e-3 rad from 0.15 s on (measured: 4.7e-4, 0.0529 and
    # 2.6e-3 rad; on the built-in plant the knee error takes about as long to decay).
    assert e[0].max() < 1e-3
    assert e[1].max() <= 0.0529 + 1e-12
    assert e[:, 150:].max() < 5e-3


@needs_opensim
def test_human_plant_keeps_the_pelvis_and_other_joints_locked() -> None:
    leg = LegSpec(params=opensim_plant.subject01_leg()).build()
    plant = OpenSimPlant.human()
    plant.reset((0.3, -0.6, 0.0, 0.0))
    for _ in range(100):
        plant.step((0.0, 0.0))
    assert np.all(np.isfinite(plant.state()))
    model: Any = plant.model
    st = plant._manager.getState()
    coordinates = model.getCoordinateSet()
    for i in range(coordinates.getSize()):
        c = coordinates.get(i)
        assert math.isfinite(c.getValue(st))
        if c.getName() not in opensim_plant.COORDINATES:
            assert c.getLocked(st)
            assert c.getValue(st) == pytest.approx(c.getDefaultValue(), abs=1e-9)
    # The passive leg swings back under gravity and muscle forces.
    assert plant.state()[0] < 0.3
    check = OpenSimPlant.human()
    check.reset((0.3, -0.6, 0.0, 0.0))
    assert check.check_timing(leg).ok


def test_paper_scenario_is_one_behaviour_for_every_plant() -> None:
    # Scenario.paper(plant=p) is Scenario.paper().replace(plant=p): Winter's nominal leg.
    for plant in exoctl.scenario.PLANTS:
        assert Scenario.paper(plant=plant) == Scenario.paper().replace(plant=plant)
    human = Scenario.paper(plant="opensim-human")
    assert human.leg == Scenario.paper().leg == LegSpec(body_mass=72.6, height=1.814)
    assert human.leg.build() == exoctl.LegParams.winter()
    assert human.model is None and human.model_spec == ModelSpec()


def test_human_plant_takes_a_mismatch_in_scale_and_exo_only() -> None:
    links = ExoLinks(thigh_mass=2.0, thigh_com=0.2, shank_mass=1.0, shank_com=0.15)
    sc = Scenario.paper(plant="opensim-human")
    heavy = sc.replace(true_leg=LegSpec(scale=LegScale(mass=1.2), exo=links))
    assert heavy.plant_leg.scale == LegScale(mass=1.2) and heavy.leg.exo is None
    # The segments of a model plant are the model's: true_leg cannot name others.
    with pytest.raises(exoctl.ConfigError, match="true_leg must have leg's params"):
        sc.replace(true_leg=LegSpec(body_mass=90.0))
    with pytest.raises(exoctl.ConfigError, match="true_leg must have leg's params"):
        sc.replace(true_leg=LegSpec(params=exoctl.LegParams(**_SUBJECT01)))
    # A model belongs to a model plant only.
    with pytest.raises(exoctl.ConfigError, match=r"Scenario\.model must be None"):
        Scenario.paper().replace(model=ModelSpec(side="l"))
    with pytest.raises(exoctl.ConfigError, match=r"ModelSpec\.side"):
        ModelSpec(side="x")
    assert ModelSpec(side="l").coordinates == ("hip_flexion_l", "knee_angle_l")
    assert ModelSpec(hip="hip_r_flex").coordinates == ("hip_r_flex", "knee_angle_r")


def test_opensim_plants_round_trip_through_toml() -> None:
    sc = Scenario.paper().replace(plant="opensim-leg", duration=0.5)
    assert Scenario.from_toml(sc.to_toml()) == sc
    human = Scenario(plant="opensim-human", leg=LegSpec(params=exoctl.LegParams(**_SUBJECT01)))
    assert Scenario.from_toml(human.to_toml()) == human
    left = human.replace(
        model=ModelSpec(path="/models/x.osim", side="l", muscles=False),
        true_leg=LegSpec(params=exoctl.LegParams(**_SUBJECT01), scale=LegScale(length=1.1)),
    )
    assert "[model]" in left.to_toml()
    assert Scenario.from_toml(left.to_toml()) == left


_SUBJECT01 = {
    "m1": 8.98403823076288,
    "m2": 5.094148841342865,
    "l1": 0.45413067910242116,
    "l2": 0.425065,
    "lc1": 0.195031,
    "lc2": 0.2621551241848385,
    "i1": 0.179501,
    "i2": 0.132098087788782,
    "g": 9.80665,
}


@needs_opensim
def test_subject01_leg_values() -> None:
    assert opensim_plant.subject01_leg().to_dict() == pytest.approx(_SUBJECT01, rel=1e-12)


# --------------------------------------------------------------------------- any model


LEFT = ("hip_flexion_l", "knee_angle_l")


@needs_opensim
def test_left_leg_extraction_is_the_mirror_of_the_right() -> None:
    right = opensim_plant.extract_leg()
    left = opensim_plant.extract_leg(coordinates=LEFT)
    assert left.thigh_bodies == ("femur_l",)
    assert left.shank_bodies == ("tibia_l", "talus_l", "calcn_l", "toes_l")
    assert left.joints == ("hip_l", "knee_l")
    # subject01's legs are mirror images about the sagittal plane: the same in x-y.
    assert left.params.to_dict() == pytest.approx(right.params.to_dict(), rel=1e-12)
    assert left.shank_com == pytest.approx(right.shank_com, rel=1e-12)
    assert left.knee_in_femur == pytest.approx(right.knee_in_femur, rel=1e-12)


@needs_opensim
def test_left_leg_plant_drives_the_left_coordinates() -> None:
    sc = Scenario.paper(plant="opensim-human").replace(duration=0.1)
    right = exoctl.simulate(sc)
    left_sc = sc.replace(model=ModelSpec(side="l"))
    left = exoctl.simulate(left_sc)
    # The mirror-image leg tracks as the right one does (same masses, muscles, splines).
    assert np.abs(left.q - right.q).max() < 1e-9
    assert np.abs(left.e[0]).max() < 2e-3 and np.abs(left.e[1, 1:]).max() < 0.0529
    # It is the left leg that moves; the right one stays locked at its default.
    plant = opensim_plant.plant_for(left_sc)
    assert plant.coordinates == LEFT
    plant.reset((0.3, -0.5, 0.0, 0.0))
    plant.step((0.0, 0.0))
    st = plant._manager.getState()
    coordinates = plant.model.getCoordinateSet()
    assert coordinates.get("hip_flexion_l").getValue(st) == pytest.approx(0.3, abs=1e-3)
    assert coordinates.get("hip_flexion_r").getValue(st) == pytest.approx(0.0, abs=1e-12)
    assert coordinates.get("hip_flexion_r").getLocked(st)


@needs_opensim
def test_model_named_by_a_path_relative_to_the_scenario_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import shutil

    models = tmp_path / "study" / "models"
    models.mkdir(parents=True)
    shutil.copyfile(opensim_plant.human_model_path(), models / "my_subject.osim")
    base = Scenario.paper(plant="opensim-human").replace(duration=0.05)
    text = base.to_toml() + '\n[model]\npath = "models/my_subject.osim"\nside = "l"\n'
    (tmp_path / "study" / "run.toml").write_text(text, encoding="utf-8")
    monkeypatch.chdir(tmp_path)  # anywhere but the scenario's directory
    sc = Scenario.load(Path("study") / "run.toml")
    assert sc.model == ModelSpec(path=str((models / "my_subject.osim").resolve()), side="l")
    ours = exoctl.simulate(sc)
    bundled = exoctl.simulate(base.replace(model=ModelSpec(side="l")))
    assert ours.q.tobytes() == bundled.q.tobytes()  # the same file, the same run
    # The leg extraction reads the named file and side as well.
    assert opensim_plant.model_leg(sc) == opensim_plant.extract_leg(coordinates=LEFT).params
    missing = base.replace(model=ModelSpec(path=str(tmp_path / "absent.osim")))
    with pytest.raises(exoctl.ConfigError, match=r"absent\.osim.*no such file"):
        exoctl.simulate(missing)
    with pytest.raises(exoctl.ConfigError, match="no coordinate 'knee_angle_x'"):
        exoctl.simulate(base.replace(model=ModelSpec(knee="knee_angle_x")))


def _extracted(model: Any, tmp_path: Path, coordinates: tuple[str, str]) -> Any:
    path = tmp_path / "built.osim"
    model.printToXML(str(path))
    return opensim_plant.extract_leg(path, coordinates=coordinates)


@needs_opensim
def test_true_leg_scale_acts_on_the_model_as_on_a_leg(tmp_path: Path) -> None:
    nominal = opensim_plant.extract_leg().params
    scale = LegScale(mass=1.2, length=1.1, inertia=0.9)
    scaled = opensim_plant.build_human_model(scale=scale)
    # OpenSim's scaling of the bodies, joints and knee splines gives the leg that
    # LegParams.scaled gives, to rounding.
    got = _extracted(scaled, tmp_path, opensim_plant.COORDINATES).params
    want = nominal.scaled(mass=1.2, length=1.1, inertia=0.9)
    assert got.to_dict() == pytest.approx(want.to_dict(), rel=1e-12)
    with pytest.raises(exoctl.ConfigError, match="negative inertia"):
        opensim_plant.build_human_model(scale=LegScale(inertia=0.01))


@needs_opensim
def test_exo_links_are_welded_where_with_exo_puts_them(tmp_path: Path) -> None:
    links = ExoLinks(
        thigh_mass=2.0, thigh_com=0.2, thigh_inertia=0.05, shank_mass=1.5, shank_com=0.15,
        shank_inertia=0.02,
    )  # fmt: skip
    model = opensim_plant.build_human_model(exo=links, coordinates=LEFT)
    bodies = model.getBodySet()
    assert bodies.get("femur_l_exo").getMass() == 2.0
    assert bodies.get("tibia_l_exo").getInertia().getMoments().get(2) == 0.02
    ex = _extracted(model, tmp_path, LEFT)
    assert ex.thigh_bodies == ("femur_l", "femur_l_exo")
    assert ex.shank_bodies[-1] == "tibia_l_exo"
    want = opensim_plant.extract_leg(coordinates=LEFT).params.with_exo(
        **exoctl._codec.to_table(links)
    )
    got = ex.params
    assert (got.m1, got.m2) == pytest.approx((want.m1, want.m2), rel=1e-14)
    # The links sit on the segment lines, as in with_exo; the model's own COMs are off
    # them (0.65 deg thigh, 3.99 deg shank), so the lumped values agree to that offset.
    assert got.to_dict() == pytest.approx(want.to_dict(), rel=2e-3)
    # In a run the plant carries the links and the controller's leg does not: AFOFTSMC's
    # nearly dead-beat law spends about the links' own inverse-dynamics torque on them.
    sc = Scenario.paper(plant="opensim-human").replace(duration=0.2)
    sc = sc.replace(leg=LegSpec(params=opensim_plant.model_leg(sc)))
    heavy = sc.replace(true_leg=dataclasses.replace(sc.leg, exo=links))
    plain, loaded = exoctl.simulate(sc), exoctl.simulate(heavy)
    bare, worn = sc.leg.build(), heavy.plant_leg.build()
    q, qd = loaded.q, loaded.qd
    qdd = np.gradient(qd, sc.dt, axis=1)
    links_torque = np.array(
        [
            (worn.mass_matrix(q[:, k]) - bare.mass_matrix(q[:, k])) @ qdd[:, k]
            + (worn.coriolis(q[:, k], qd[:, k]) - bare.coriolis(q[:, k], qd[:, k])) @ qd[:, k]
            + worn.gravity(q[:, k])
            - bare.gravity(q[:, k])
            for k in range(sc.n_steps)
        ]
    ).T
    after = loaded.t >= 0.05  # past the first steps' initial-error transient
    extra = (loaded.tau - plain.tau)[:, after]

    def rms(a: np.ndarray) -> np.ndarray:
        return np.sqrt(np.mean(a**2, axis=1))

    # Measured: extra 8.19 / 1.61 N·m RMS (hip / knee), links 7.93 / 1.75, their
    # difference 1.72 / 0.22 (the controller also answers the slightly different errors).
    assert np.all(rms(extra - links_torque[:, after]) < 0.3 * rms(links_torque[:, after]))
    assert np.all(rms(links_torque[:, after]) > 1.0)


# --------------------------------------------------------------------------- .sto


@needs_opensim
@pytest.mark.parametrize("plant", ["continuous", "opensim-human-left"])
def test_sto_files_are_read_by_opensim(plant: str, tmp_path: Path) -> None:
    import opensim

    sc = Scenario.paper().replace(duration=0.05)
    if plant == "continuous":
        sc = sc.replace(plant="continuous")
        model = opensim_plant.build_leg_model(sc.leg.build())
        prefix = ("/jointset/hip_r/hip_flexion_r", "/jointset/knee_r/knee_angle_r")
        motors = ["hip_flexion_r_exo", "knee_angle_r_exo"]
    else:
        sc = sc.replace(plant="opensim-human", model=ModelSpec(side="l"))
        model = opensim_plant.build_human_model(coordinates=LEFT)
        prefix = ("/jointset/hip_l/hip_flexion_l", "/jointset/knee_l/knee_angle_l")
        motors = ["hip_flexion_l_exo", "knee_angle_l_exo"]
    res = exoctl.simulate(sc)
    states = opensim.TimeSeriesTable(str(res.to_sto(tmp_path / "states.sto")))
    labels = [f"{p}/value" for p in prefix] + [f"{p}/speed" for p in prefix]
    assert list(states.getColumnLabels()) == labels
    # They are the model's own state variables.
    model.initSystem()
    names = model.getStateVariableNames()
    assert all(names.findIndex(label) >= 0 for label in labels)
    assert states.getTableMetaDataAsString("inDegrees") == "no"
    assert np.array(states.getIndependentColumn()).tobytes() == res.t.tobytes()
    values = states.getMatrix().to_numpy()
    assert values.tobytes() == np.vstack([res.q, res.qd]).T.copy().tobytes()
    controls = opensim.TimeSeriesTable(str(res.to_sto(tmp_path / "controls.sto", "controls")))
    assert list(controls.getColumnLabels()) == motors
    assert all(model.getForceSet().contains(m) for m in motors)
    applied = (res.tau + res.disturbance).T.copy()
    assert controls.getMatrix().to_numpy().tobytes() == applied.tobytes()
    with pytest.raises(exoctl.ConfigError, match="kind must be one of"):
        res.to_sto(tmp_path / "x.sto", "forces")


# --------------------------------------------------------------------------- without opensim


def test_missing_opensim_raises_with_install_hint(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "opensim", None)  # `import opensim` now fails
    sc = Scenario.paper().replace(plant="opensim-leg", duration=0.01)
    with pytest.raises(OpenSimNotInstalledError, match=r'pip install "exoctl\[opensim\]"') as err:
        exoctl.simulate(sc)
    assert isinstance(err.value, exoctl.ConfigError)
    assert isinstance(err.value, ImportError)
    opensim_plant.subject01_leg.cache_clear()  # as in a process that never had opensim
    # The paper scenario needs no OpenSim to build (its nominal leg is Winter's) ...
    human = Scenario.paper(plant="opensim-human")
    # ... but extracting the model's leg does.
    with pytest.raises(OpenSimNotInstalledError):
        opensim_plant.model_leg(human)


def test_cli_without_opensim_exits_2_with_the_hint(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from exoctl import cli

    monkeypatch.setitem(sys.modules, "opensim", None)
    assert cli.main(["paper", "--plant", "opensim-leg", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert 'pip install "exoctl[opensim]"' in err
    assert not any(tmp_path.iterdir())


@needs_opensim
def test_cli_paper_on_opensim_leg(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from exoctl import cli

    assert cli.main(["paper", "--plant", "opensim-leg", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "plant=opensim-leg, N=3000" in out
    # docs/opensim.md quotes this table.
    table = out.strip().split("\n\n")[0].strip()
    docs = (Path(__file__).resolve().parents[1] / "docs" / "opensim.md").read_text("utf-8")
    assert table in docs, "docs/opensim.md's opensim-leg table is stale"
    assert (tmp_path / "fig3_tracking.png").is_file()
    saved = Scenario.load(tmp_path / "scenario.toml")
    assert saved.plant == "opensim-leg"


# --------------------------------------------------------------------------- scripts


def _script(*args: str) -> str:
    import subprocess

    repo = Path(__file__).resolve().parents[1]
    proc = subprocess.run(
        [sys.executable, str(repo / "scripts" / args[0]), *args[1:]],
        capture_output=True,
        text=True,
        check=True,
        cwd=repo,
    )
    return proc.stdout


@needs_opensim
def test_bench_script_splits_the_step() -> None:
    out = _script("bench_opensim.py", "--plant", "opensim-leg", "--leg-duration", "0.2")
    assert "  OpenSim step " in out and "  exoctl (runner + boundary) " in out
    assert "exoctl share:" in out


@needs_opensim
def test_accuracy_script_sections() -> None:
    out = _script("opensim_accuracy.py", "--skip-human")
    assert "accuracy 1e-10: |dq| vs built-in" in out
    assert out.count("ok = True") == 2


def test_a_model_path_that_is_not_a_file_says_what_it_is(tmp_path: Path) -> None:
    # All three were "no such file" (and a FIFO would have blocked OpenSim's reader).
    import os

    fifo = tmp_path / "model.osim"
    os.mkfifo(fifo)
    for path, kind in (
        (fifo, "a FIFO"),
        (tmp_path, "a directory"),
        (Path("/dev/zero"), "a character device"),
    ):
        with pytest.raises(
            exoctl.ConfigError, match=rf"OpenSim model '.*': {kind}, not a regular file"
        ):
            opensim_plant.extract_leg(path)
    with pytest.raises(exoctl.ConfigError, match=r"absent\.osim': no such file$"):
        opensim_plant.extract_leg(tmp_path / "absent.osim")
