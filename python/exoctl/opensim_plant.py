"""OpenSim plants: exoctl's Rust controllers driving an OpenSim model, one period at a time.

Two plants, chosen by :attr:`exoctl.Scenario.plant`:

- ``"opensim-leg"``: a model built in code from the scenario's plant leg
  (:attr:`Scenario.plant_leg`): ground, a pelvis welded to it (a suspended swing leg, as on
  treadmill rehabilitation robots), the thigh ``femur_r`` on the hip ``PinJoint``
  (coordinate ``hip_flexion_r``) and the shank + foot ``tibia_r`` on the knee ``PinJoint``
  (``knee_angle_r``). Each body's COM lies at ``lc`` along its body frame's -y axis, its
  inertia about the COM is ``i`` about z, and the knee frame sits at ``l1`` along the thigh's
  -y axis: the same model as exo-core's :class:`exoctl.Leg`, so this plant checks the
  co-simulation loop against the built-in plant.
- ``"opensim-human"``: OpenSim's subject01 (gait10dof18musc, 72.6 kg, the paper's subject;
  bundled as ``exoctl/data/subject01.osim``). The pelvis and every coordinate except
  ``hip_flexion_r`` and ``knee_angle_r`` are locked at their default values; the 18
  Millard muscles are kept, with zero excitation (passive). Its knee is a ``CustomJoint``
  whose centre translates with the knee angle, and its segments are not the controller's
  two rods: real model mismatch. The controller's nominal leg comes from
  :func:`subject01_leg` (documented in ``docs/opensim.md``).

Both get two ``CoordinateActuator``\\ s as the exoskeleton motors (optimal force 1, so the
control value is the joint torque in N·m), driven by ``overrideActuation`` on the Manager's
own state.

The loop (:meth:`OpenSimPlant.run`), every period ``T``: read ``q`` and ``q̇`` from the
Manager's state, call :class:`exoctl.Controller` (Rust) through the bindings, set the two
torques (control plus disturbance) and integrate to exactly ``(k + 1) T``, with one
persistent ``Manager`` whose storage and analyses are off and OpenSim's logger off. The
torque is held over the period (zero-order hold, as the built-in plants). Before every
run, :meth:`OpenSimPlant.check_timing` proves from the initial state that the torque set at
step ``k`` acts during step ``k``.

``opensim`` is an optional dependency (``pip install "exoctl[opensim]"``); it is imported
only when an OpenSim plant is built, and its absence raises
:class:`OpenSimNotInstalledError`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from exoctl import _core
from exoctl.scenario import LegParams, Scenario

if TYPE_CHECKING:
    from exoctl.simulation import Result

__all__ = [
    "HUMAN_ACCURACY",
    "INSTALL_HINT",
    "LEG_ACCURACY",
    "OPENSIM_PLANTS",
    "LegExtraction",
    "OpenSimNotInstalledError",
    "OpenSimPlant",
    "TimingCheck",
    "build_human_model",
    "build_leg_model",
    "disturbance_series",
    "extract_leg",
    "human_model_path",
    "simulate_opensim",
    "subject01_leg",
]

#: The plant names this module serves (see :data:`exoctl.scenario.PLANTS`).
OPENSIM_PLANTS = ("opensim-leg", "opensim-human")
#: How to get the optional dependency.
INSTALL_HINT = 'pip install "exoctl[opensim]"  (installs opensim==4.6 from PyPI)'
#: Relative accuracy of OpenSim's Runge-Kutta-Merson integrator for ``opensim-leg``: the
#: zero-torque swing then agrees with the built-in RK4 plant to ~1e-10 rad over 1 s.
LEG_ACCURACY = 1e-10
#: Integrator accuracy for ``opensim-human`` (muscle states make it ~50x costlier per step;
#: the choice and its convergence are measured in ``docs/opensim.md``).
HUMAN_ACCURACY = 1e-8
#: The two driven coordinates, in exoctl's joint order.
COORDINATES = ("hip_flexion_r", "knee_angle_r")
#: Probe torque of the start-up timing check, N·m at each joint.
PROBE_TORQUE = 10.0
#: Allowed deviation of :attr:`TimingCheck.ratio` from 1/2.
TIMING_TOLERANCE = 0.02

_BUNDLED_MODEL = "subject01.osim"
#: Bodies lumped into the controller's shank + foot segment, proximal first.
_SHANK_BODIES = ("tibia_r", "talus_r", "calcn_r", "toes_r")

Array = NDArray[np.float64]
X4 = tuple[float, float, float, float]


class OpenSimNotInstalledError(_core.ConfigError, ImportError):
    """An OpenSim plant was chosen but the ``opensim`` package cannot be imported."""


_LOGGER_SILENCED = False


def _opensim() -> Any:
    """Import and return the ``opensim`` module, or raise :class:`OpenSimNotInstalledError`.

    The first call turns OpenSim's (process-wide) logger off: model loading warns about
    the missing bone meshes, the Manager reports every ``integrate`` call at Info, and
    logging at Info costs about 20 µs per step. Turn it back on with
    ``opensim.Logger.setLevelString("Info")`` after the first OpenSim plant is built.
    """
    global _LOGGER_SILENCED
    try:
        import opensim
    except ImportError as exc:
        raise OpenSimNotInstalledError(
            f"the OpenSim plants need the optional dependency `opensim`, which cannot be "
            f"imported ({exc}); install it with: {INSTALL_HINT}"
        ) from None
    if not _LOGGER_SILENCED:
        opensim.Logger.setLevelString("Off")
        _LOGGER_SILENCED = True
    return opensim


def human_model_path() -> Path:
    """Path of the bundled subject01 model (gait10dof18musc, 72.6 kg).

    Returns
    -------
    Path
        ``exoctl/data/subject01.osim``, a byte-for-byte copy of opensim-models'
        ``Pipelines/Gait10dof18musc/OutputReference/subject01.osim`` (provenance in
        ``exoctl/data/README.md``).
    """
    return Path(str(resources.files("exoctl") / "data" / _BUNDLED_MODEL))


# --------------------------------------------------------------------------- models


def build_leg_model(leg: _core.Leg) -> Any:
    """Build the ``opensim-leg`` model: exo-core's two-link leg as an OpenSim model.

    Parameters
    ----------
    leg : exoctl.Leg
        Segment parameters (inertias about each COM) and gravity.

    Returns
    -------
    opensim.Model
        Bodies ``pelvis`` (welded to ground), ``femur_r``, ``tibia_r``; joints ``hip_r``
        and ``knee_r`` (``PinJoint``\\ s about z, coordinates ``hip_flexion_r`` and
        ``knee_angle_r``); actuators ``hip_flexion_r_exo`` and ``knee_angle_r_exo``.

    Raises
    ------
    OpenSimNotInstalledError
        If ``opensim`` cannot be imported.
    """
    osim = _opensim()
    vec = osim.Vec3
    model = osim.Model()
    model.setName("exoctl_leg")
    model.setGravity(vec(0.0, -leg.g, 0.0))

    def body(name: str, mass: float, com: float, inertia: float) -> Any:
        # Only Izz acts in this planar model; Ixx = Iyy = Izz keeps the tensor physical.
        b = osim.Body(name, mass, vec(0.0, -com, 0.0), osim.Inertia(inertia, inertia, inertia))
        model.addBody(b)
        return b

    # The pelvis is welded to ground, so its mass properties have no effect.
    pelvis = body("pelvis", 1.0, 0.0, 0.1)
    thigh = body("femur_r", leg.m1, leg.lc1, leg.i1)
    shank = body("tibia_r", leg.m2, leg.lc2, leg.i2)
    zero = vec(0.0)
    model.addJoint(
        osim.WeldJoint("ground_pelvis", model.getGround(), zero, zero, pelvis, zero, zero)
    )
    hip = osim.PinJoint("hip_r", pelvis, zero, zero, thigh, zero, zero)
    knee = osim.PinJoint("knee_r", thigh, vec(0.0, -leg.l1, 0.0), zero, shank, zero, zero)
    for joint, coordinate in zip((hip, knee), COORDINATES, strict=True):
        joint.updCoordinate().setName(coordinate)
        model.addJoint(joint)
    _add_motors(osim, model)
    return model


def build_human_model(path: str | Path | None = None, *, muscles: bool = True) -> Any:
    """Build the ``opensim-human`` model from a gait10dof18musc-type ``.osim`` file.

    Parameters
    ----------
    path : str or Path, optional
        The model file; default :func:`human_model_path` (subject01).
    muscles : bool
        Keep the muscles (the ``opensim-human`` plant). ``False`` removes them, leaving the
        skeleton alone: used to separate the muscles' share of the model mismatch.

    Returns
    -------
    opensim.Model
        The model with every coordinate except ``hip_flexion_r`` and ``knee_angle_r``
        locked at its default value (so the pelvis is fixed), its muscles kept (or
        removed), and the two exoskeleton actuators added.

    Raises
    ------
    OpenSimNotInstalledError
        If ``opensim`` cannot be imported.
    ConfigError
        If the file lacks one of the two coordinates.
    """
    osim = _opensim()
    path = human_model_path() if path is None else Path(path)
    model = osim.Model(str(path))
    coordinates = model.getCoordinateSet()
    names = [coordinates.get(i).getName() for i in range(coordinates.getSize())]
    missing = [c for c in COORDINATES if c not in names]
    if missing:
        raise _core.ConfigError(f"{path}: the model has no coordinate {missing[0]!r}")
    for i, name in enumerate(names):
        if name not in COORDINATES:
            coordinates.get(i).set_locked(True)
    if not muscles:
        forces = model.updForceSet()
        for i in reversed(range(forces.getSize())):
            if osim.Muscle.safeDownCast(forces.get(i)) is not None:
                forces.remove(i)
    _add_motors(osim, model)
    return model


def _add_motors(osim: Any, model: Any) -> None:
    for coordinate in COORDINATES:
        motor = osim.CoordinateActuator(coordinate)
        motor.setName(f"{coordinate}_exo")
        motor.setOptimalForce(1.0)  # control value = torque in N·m
        motor.setMinControl(-math.inf)
        motor.setMaxControl(math.inf)
        model.addForce(motor)


# --------------------------------------------------------------------------- extraction


@dataclass(frozen=True)
class LegExtraction:
    """The controller's nominal two-link leg read from an OpenSim model, with the details.

    All positions are in the sagittal (x forward, y up) plane of the named body frame, with
    every coordinate at 0; the z components (mediolateral) are dropped.

    Attributes
    ----------
    params : LegParams
        ``m1, lc1, i1``: ``femur_r``; ``m2, lc2, i2``: ``tibia_r + talus_r + calcn_r +
        toes_r`` lumped with the knee and ankle at 0; ``l1`` hip → knee centre, ``l2``
        knee centre → ankle, ``g`` the model's gravity.
    knee_in_femur : tuple of 2 floats
        Knee centre (``tibia_r`` origin, where the knee's translation functions put it at
        ``knee_angle_r = 0``) in the ``femur_r`` frame, m.
    thigh_com : tuple of 2 floats
        ``femur_r`` COM in the ``femur_r`` frame (hip centre at the origin), m.
    shank_com : tuple of 2 floats
        Lumped shank + foot COM in the ``tibia_r`` frame (knee centre at the origin), m.
    ankle_in_tibia : tuple of 2 floats
        Ankle centre in the ``tibia_r`` frame, m.
    thigh_com_angle, shank_com_angle : float
        Angle of the COM from the segment line (hip → knee, knee → ankle), rad, positive
        forward: the offsets the two-rod model leaves out.
    """

    params: LegParams
    knee_in_femur: tuple[float, float]
    thigh_com: tuple[float, float]
    shank_com: tuple[float, float]
    ankle_in_tibia: tuple[float, float]
    thigh_com_angle: float
    shank_com_angle: float


def _xy(v: Any) -> Array:
    return np.array([float(v.get(0)), float(v.get(1))])


def _angle_from(line: Array, point: Array) -> float:
    """Angle from `line` to `point` (both from the same origin), positive counter-clockwise
    about z, i.e. forward for vectors that point down."""
    cross = line[0] * point[1] - line[1] * point[0]
    return float(math.atan2(cross, float(line @ point)))


def extract_leg(path: str | Path | None = None) -> LegExtraction:
    """Extract the nominal two-link leg from a gait10dof18musc-type model.

    Thigh: ``femur_r`` as is (mass, COM distance from the hip centre, Izz about its COM).
    Shank + foot: ``tibia_r``, ``talus_r``, ``calcn_r``, ``toes_r`` lumped with the knee
    and ankle at 0: total mass, combined COM, and Izz about that COM by the parallel-axis
    theorem (each body's inertia rotated into the ``tibia_r`` frame first). ``l1`` is the
    distance from the hip centre to the knee centre at 0, ``l2`` from the knee centre to the
    ankle centre; ``lc1``/``lc2`` are COM distances from the hip/knee centre.

    Parameters
    ----------
    path : str or Path, optional
        The model file; default :func:`human_model_path` (subject01).

    Returns
    -------
    LegExtraction

    Raises
    ------
    OpenSimNotInstalledError
        If ``opensim`` cannot be imported.
    """
    osim = _opensim()
    path = human_model_path() if path is None else Path(path)
    model = osim.Model(str(path))
    state = model.initSystem()
    coordinates = model.getCoordinateSet()
    for i in range(coordinates.getSize()):
        c = coordinates.get(i)
        if c.getMotionType() == 1:  # rotational: all angles 0
            c.setValue(state, 0.0, False)
    model.realizePosition(state)
    bodies = model.getBodySet()
    femur, tibia = bodies.get("femur_r"), bodies.get("tibia_r")
    origin = osim.Vec3(0.0)

    hip = _xy(
        model.getJointSet()
        .get("hip_r")
        .getChildFrame()
        .findStationLocationInAnotherFrame(state, origin, femur)
    )
    knee_frame = model.getJointSet().get("knee_r").getChildFrame()
    knee = _xy(knee_frame.findStationLocationInAnotherFrame(state, origin, femur))
    knee_in_tibia = _xy(knee_frame.findStationLocationInAnotherFrame(state, origin, tibia))
    ankle = _xy(
        model.getJointSet()
        .get("ankle_r")
        .getParentFrame()
        .findStationLocationInAnotherFrame(state, origin, tibia)
    )
    com1 = _xy(femur.getMassCenter())
    femur_inertia = femur.getInertia()
    i1 = float(femur_inertia.getMoments().get(2))

    masses, coms, izz = [], [], []
    for name in _SHANK_BODIES:
        b = bodies.get(name)
        masses.append(float(b.getMass()))
        coms.append(_xy(b.findStationLocationInAnotherFrame(state, b.getMassCenter(), tibia)))
        # Keep the Transform alive while reading its rotation: SWIG's R() is a view into it.
        xform = b.findTransformBetween(state, tibia)
        rot = xform.R()
        r = np.array([[float(rot.get(i, j)) for j in range(3)] for i in range(3)])
        del rot, xform
        inertia = b.getInertia()
        mo, pr = inertia.getMoments(), inertia.getProducts()
        tensor = np.array(
            [
                [mo.get(0), pr.get(0), pr.get(1)],
                [pr.get(0), mo.get(1), pr.get(2)],
                [pr.get(1), pr.get(2), mo.get(2)],
            ],
            dtype=np.float64,
        )
        izz.append(float((r @ tensor @ r.T)[2, 2]))
    mass = np.array(masses)
    points = np.array(coms)
    m2 = float(mass.sum())
    com2: Array = (mass[:, None] * points).sum(axis=0) / m2
    # Parallel-axis theorem about the lumped COM; z offsets do not enter Izz.
    i2 = float(np.sum(np.array(izz) + mass * ((points - com2) ** 2).sum(axis=1)))
    gravity = model.getGravity()
    g = math.sqrt(sum(float(gravity.get(i)) ** 2 for i in range(3)))

    params = LegParams(
        m1=float(femur.getMass()),
        m2=m2,
        l1=float(np.linalg.norm(knee - hip)),
        l2=float(np.linalg.norm(ankle - knee_in_tibia)),
        lc1=float(np.linalg.norm(com1 - hip)),
        lc2=float(np.linalg.norm(com2 - knee_in_tibia)),
        i1=i1,
        i2=i2,
        g=g,
    )
    return LegExtraction(
        params=params,
        knee_in_femur=(float(knee[0]), float(knee[1])),
        thigh_com=(float(com1[0]), float(com1[1])),
        shank_com=(float(com2[0]), float(com2[1])),
        ankle_in_tibia=(float(ankle[0]), float(ankle[1])),
        thigh_com_angle=_angle_from(knee - hip, com1 - hip),
        shank_com_angle=_angle_from(ankle - knee_in_tibia, com2 - knee_in_tibia),
    )


@functools.lru_cache(maxsize=1)
def subject01_leg() -> LegParams:
    """The controller's nominal leg for ``opensim-human``: :func:`extract_leg` of subject01.

    Computed once per process (the bundled file does not change).

    Returns
    -------
    LegParams
    """
    return extract_leg().params


# --------------------------------------------------------------------------- plant


@dataclass(frozen=True)
class TimingCheck:
    """Start-up proof that the torque set at step ``k`` acts during step ``k``.

    From the same initial state, one period is integrated twice through the loop's own
    path (:meth:`OpenSimPlant.step`): with zero torque and with a probe torque. A constant
    torque acting over the whole period changes the velocity by ``Δq̇ ≈ T a`` and the angle
    by ``Δq ≈ T² a / 2``, so ``ratio = Δq / (T Δq̇)`` is 1/2 (to O(T)); a torque one step
    late changes neither (``Δq̇ = 0``), one that acts over part of the period gives a
    smaller ratio.

    Attributes
    ----------
    probe : tuple of 2 floats
        Probe torque, N·m.
    dq, dqd : tuple of 2 floats
        Change of angle (rad) and velocity (rad/s) after one period due to the probe.
    ratio : tuple of 2 floats
        ``dq / (T dqd)`` per joint.
    expected_dqd : tuple of 2 floats
        ``T M⁻¹(q0) probe`` with the nominal leg's inertia matrix, the first-order response
        of the nominal model (equal to `dqd` to O(T) for ``opensim-leg``).
    ok : bool
        ``|ratio - 1/2| <= TIMING_TOLERANCE`` at both joints and `dqd` has the sign and at
        least a fifth of the size of `expected_dqd` (a response, not integrator noise).
    """

    probe: tuple[float, float]
    dq: tuple[float, float]
    dqd: tuple[float, float]
    ratio: tuple[float, float]
    expected_dqd: tuple[float, float]
    ok: bool


class OpenSimPlant:
    """An OpenSim model stepped one control period at a time.

    Build with :meth:`leg` or :meth:`human`. :meth:`reset` sets the state, :meth:`state`
    reads ``x = (q1, q2, q̇1, q̇2)``, :meth:`step` applies a torque and integrates one
    period; :meth:`run` is the closed loop with an :class:`exoctl.Controller`.

    Parameters
    ----------
    model : opensim.Model
        A model with the coordinates ``hip_flexion_r`` and ``knee_angle_r`` and the
        actuators ``hip_flexion_r_exo`` and ``knee_angle_r_exo`` (see
        :func:`build_leg_model`, :func:`build_human_model`).
    dt : float
        Control period ``T``, s.
    accuracy : float
        Relative accuracy of the Runge-Kutta-Merson integrator.
    passive_muscles : bool
        Start every muscle at its minimum activation (the steady state under zero
        excitation) and equilibrate fibre and tendon at each :meth:`reset`.
    """

    def __init__(
        self, model: Any, *, dt: float, accuracy: float, passive_muscles: bool = False
    ) -> None:
        self._osim = osim = _opensim()
        self.dt = float(dt)
        self.accuracy = float(accuracy)
        self._passive_muscles = passive_muscles
        self.model = model
        coordinates, forces = model.getCoordinateSet(), model.getForceSet()
        for c in COORDINATES:
            if not coordinates.contains(c):
                raise _core.ConfigError(f"OpenSimPlant: the model has no coordinate {c!r}")
            if not forces.contains(f"{c}_exo"):
                raise _core.ConfigError(f"OpenSimPlant: the model has no actuator {c + '_exo'!r}")
        self._default_state = model.initSystem()
        self._coords = tuple(coordinates.get(c) for c in COORDINATES)
        self._motors = tuple(
            osim.CoordinateActuator.safeDownCast(forces.get(f"{c}_exo")) for c in COORDINATES
        )
        self._manager: Any = None
        self._initial: Any = None
        self.k = 0

    @classmethod
    def leg(
        cls, leg: _core.Leg, *, dt: float = 0.001, accuracy: float = LEG_ACCURACY
    ) -> OpenSimPlant:
        """The ``opensim-leg`` plant for `leg` (see :func:`build_leg_model`)."""
        return cls(build_leg_model(leg), dt=dt, accuracy=accuracy)

    @classmethod
    def human(
        cls,
        path: str | Path | None = None,
        *,
        dt: float = 0.001,
        accuracy: float = HUMAN_ACCURACY,
        muscles: bool = True,
    ) -> OpenSimPlant:
        """The ``opensim-human`` plant (see :func:`build_human_model`), muscles passive."""
        model = build_human_model(path, muscles=muscles)
        return cls(model, dt=dt, accuracy=accuracy, passive_muscles=muscles)

    def _new_manager(self) -> Any:
        osim = self._osim
        manager = osim.Manager(self.model)
        manager.setWriteToStorage(False)
        manager.setPerformAnalyses(False)
        manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
        manager.setIntegratorAccuracy(self.accuracy)
        return manager

    def reset(self, x0: Sequence[float]) -> None:
        """Set the state to ``x0 = (q1, q2, q̇1, q̇2)`` at t = 0 (torques zero).

        Parameters
        ----------
        x0 : sequence of 4 floats
            Hip and knee angles (rad) and velocities (rad/s), exoctl's conventions (which
            are OpenSim's ``hip_flexion_r`` and ``knee_angle_r``).
        """
        state = self._osim.State(self._default_state)
        state.setTime(0.0)
        for coordinate, q, qd in zip(self._coords, x0[:2], x0[2:], strict=True):
            coordinate.setValue(state, float(q), False)
            coordinate.setSpeedValue(state, float(qd))
        for motor in self._motors:
            motor.overrideActuation(state, True)
            motor.setOverrideActuation(state, 0.0)
        self.model.realizePosition(state)
        if self._passive_muscles:
            muscles = self.model.getMuscles()
            for i in range(muscles.getSize()):
                muscle = muscles.get(i)
                if muscle.hasProperty("minimum_activation"):
                    floor = self._osim.PropertyHelper.getValueDouble(
                        muscle.getPropertyByName("minimum_activation")
                    )
                    muscle.setActivation(state, float(floor))
            self.model.equilibrateMuscles(state)
        self._initial = state
        self._restart()

    def _restart(self) -> None:
        if self._manager is None:
            self._manager = self._new_manager()
        self._manager.initialize(self._osim.State(self._initial))
        self.k = 0

    def _require_reset(self) -> None:
        if self._manager is None:
            raise RuntimeError("OpenSimPlant: call reset(x0) first")

    def state(self) -> X4:
        """The current ``x = (q1, q2, q̇1, q̇2)`` (rad, rad/s)."""
        self._require_reset()
        st = self._manager.getState()
        hip, knee = self._coords
        return (
            float(hip.getValue(st)),
            float(knee.getValue(st)),
            float(hip.getSpeedValue(st)),
            float(knee.getSpeedValue(st)),
        )

    @property
    def time(self) -> float:
        """Simulation time of the current state, s."""
        return float(self._manager.getState().getTime())

    def step(self, tau: Sequence[float]) -> None:
        """Hold torque ``tau = (τ_hip, τ_knee)`` (N·m) over one period and integrate it.

        The torque is set on the Manager's own state, then the Manager integrates to
        exactly ``(k + 1) T``.
        """
        self._require_reset()
        st = self._manager.getState()
        self._motors[0].setOverrideActuation(st, float(tau[0]))
        self._motors[1].setOverrideActuation(st, float(tau[1]))
        self.k += 1
        self._manager.integrate(self.k * self.dt)

    def check_timing(self, nominal: _core.Leg, probe: float = PROBE_TORQUE) -> TimingCheck:
        """Prove that the torque set at step ``k`` acts during step ``k`` (:class:`TimingCheck`).

        Runs from the state of the last :meth:`reset` and restores it afterwards.

        Parameters
        ----------
        nominal : exoctl.Leg
            The controller's leg, for :attr:`TimingCheck.expected_dqd`.
        probe : float
            Probe torque at both joints, N·m.

        Returns
        -------
        TimingCheck
        """
        self._require_reset()
        x0 = np.array(self.state())
        self.step((0.0, 0.0))
        free = np.array(self.state())
        self._restart()
        self.step((probe, probe))
        pushed = np.array(self.state())
        self._restart()
        diff = pushed - free
        dq, dqd = diff[:2], diff[2:]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = dq / (self.dt * dqd)
        expected = self.dt * np.linalg.solve(nominal.mass_matrix(x0[:2]), np.array([probe, probe]))
        ok = bool(
            np.all(np.abs(ratio - 0.5) <= TIMING_TOLERANCE)
            and np.all(dqd * expected > 0.0)
            and np.all(np.abs(dqd) >= 0.2 * np.abs(expected))
        )

        def pair(a: Array) -> tuple[float, float]:
            return (float(a[0]), float(a[1]))

        return TimingCheck((probe, probe), pair(dq), pair(dqd), pair(ratio), pair(expected), ok)

    def run(
        self,
        controller: _core.Controller,
        reference: Sequence[X4],
        disturbance: Sequence[tuple[float, float]],
    ) -> dict[str, Array]:
        """The closed loop from the current state: ``N = len(reference) - 1`` periods.

        Step ``k``: ``x = state()``, ``(u, s) = controller.step(x, reference[k],
        reference[k + 1])``, hold ``u + disturbance[k]`` over one period.

        Parameters
        ----------
        controller : exoctl.Controller
            Stepped once per period.
        reference : sequence of N + 1 tuples of 4 floats
            ``x_d(k) = (q1, q2, q̇1, q̇2)``.
        disturbance : sequence of N pairs of floats
            External torque ``ξ(k)`` added to the control torque, N·m.

        Returns
        -------
        dict
            ``t`` (N,) and ``q, qd, q_ref, qd_ref, tau, s, disturbance`` of shape (2, N),
            as ``exoctl._core.simulate`` returns them.

        Raises
        ------
        DivergenceError
            If the state, torque or sliding variable stops being finite, or OpenSim's
            integrator fails; ``partial`` holds the steps done.
        """
        self._require_reset()
        n = len(reference) - 1
        manager = self._manager
        hip, knee = self._coords
        motor_hip, motor_knee = self._motors
        step = controller.step
        dt = self.dt
        xs: list[X4] = []
        us: list[tuple[float, float]] = []
        ss: list[tuple[float, float]] = []
        k0 = self.k
        isfinite = math.isfinite
        for k in range(n):
            st = manager.getState()
            x = (hip.getValue(st), knee.getValue(st), hip.getSpeedValue(st), knee.getSpeedValue(st))
            # One sum is finite exactly when every term is (NaN and inf propagate; an
            # overflow needs values near 1e308, a divergence anyway).
            if not isfinite(x[0] + x[1] + x[2] + x[3]):
                raise self._diverged(k, xs, us, ss, reference, disturbance, "state")
            try:
                u, s = step(x, reference[k], reference[k + 1])
            except _core.NonFiniteInputError as exc:
                # The state was checked above, so the reference is not finite.
                raise self._diverged(k, xs, us, ss, reference, disturbance, str(exc)) from None
            if not isfinite(u[0] + u[1] + s[0] + s[1]):
                raise self._diverged(k, xs, us, ss, reference, disturbance, "torque")
            xs.append(x)
            us.append(u)
            ss.append(s)
            d = disturbance[k]
            motor_hip.setOverrideActuation(st, u[0] + d[0])
            motor_knee.setOverrideActuation(st, u[1] + d[1])
            try:
                manager.integrate((k0 + k + 1) * dt)
            except RuntimeError as exc:
                raise self._diverged(k + 1, xs, us, ss, reference, disturbance, str(exc)) from None
        self.k = k0 + n
        return self._arrays(xs, us, ss, reference, disturbance)

    def _arrays(
        self,
        xs: Sequence[X4],
        us: Sequence[tuple[float, float]],
        ss: Sequence[tuple[float, float]],
        reference: Sequence[X4],
        disturbance: Sequence[tuple[float, float]],
    ) -> dict[str, Array]:
        n = len(xs)
        x = np.array(xs, dtype=np.float64).reshape(n, 4).T
        r = np.array(reference[:n], dtype=np.float64).reshape(n, 4).T
        return {
            "t": np.arange(n, dtype=np.float64) * self.dt,
            "q": np.ascontiguousarray(x[:2]),
            "qd": np.ascontiguousarray(x[2:]),
            "q_ref": np.ascontiguousarray(r[:2]),
            "qd_ref": np.ascontiguousarray(r[2:]),
            "tau": np.array(us, dtype=np.float64).reshape(n, 2).T.copy(),
            "s": np.array(ss, dtype=np.float64).reshape(n, 2).T.copy(),
            "disturbance": np.array(disturbance[:n], dtype=np.float64).reshape(n, 2).T.copy(),
        }

    def _diverged(
        self,
        k: int,
        xs: Sequence[X4],
        us: Sequence[tuple[float, float]],
        ss: Sequence[tuple[float, float]],
        reference: Sequence[X4],
        disturbance: Sequence[tuple[float, float]],
        what: str,
    ) -> _core.DivergenceError:
        t = k * self.dt
        err = _core.DivergenceError(
            f"OpenSim co-simulation diverged at step {k} (t = {t:.3f} s): {what}"
        )
        err.step = k
        err.t = t
        err.partial = self._arrays(xs, us, ss, reference, disturbance)
        return err


# --------------------------------------------------------------------------- scenario


def disturbance_series(scenario: Scenario) -> list[tuple[float, float]]:
    """The external torque ``ξ(k)``, ``k = 0..N-1``, as the built-in runner applies it.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    list of (float, float)
        ``[A sin k, -A sin k]`` (``"paper"``), ``[A sin(2π f k T), -A sin(2π f k T)]``
        (``"sin_time"``) or zeros (``"none"``), N·m.
    """
    spec = scenario.disturbance
    xi = _core.disturbance_series(
        kind=spec.kind,
        amplitude=spec.amplitude,
        frequency=spec.frequency,
        steps=scenario.n_steps,
        dt=scenario.dt,
    )
    return [(float(a), float(b)) for a, b in xi.T]


def plant_for(scenario: Scenario, *, accuracy: float | None = None) -> OpenSimPlant:
    """Build the OpenSim plant a scenario names (not yet reset).

    Parameters
    ----------
    scenario : Scenario
        ``plant`` must be one of :data:`OPENSIM_PLANTS`.
    accuracy : float, optional
        Integrator accuracy; default :data:`LEG_ACCURACY` / :data:`HUMAN_ACCURACY`.

    Returns
    -------
    OpenSimPlant
    """
    if scenario.plant == "opensim-leg":
        return OpenSimPlant.leg(
            scenario.plant_leg.build(),
            dt=scenario.dt,
            accuracy=LEG_ACCURACY if accuracy is None else accuracy,
        )
    if scenario.plant == "opensim-human":
        return OpenSimPlant.human(
            dt=scenario.dt, accuracy=HUMAN_ACCURACY if accuracy is None else accuracy
        )
    raise _core.ConfigError(
        f"plant {scenario.plant!r} is not an OpenSim plant ({', '.join(OPENSIM_PLANTS)})"
    )


def simulate_opensim(
    scenario: Scenario,
    *,
    accuracy: float | None = None,
    plant: OpenSimPlant | None = None,
) -> Result:
    """Run a scenario against its OpenSim plant; :func:`exoctl.simulate` calls this.

    Parameters
    ----------
    scenario : Scenario
        ``plant`` is ``"opensim-leg"`` or ``"opensim-human"``.
    accuracy : float, optional
        Integrator accuracy; default :data:`LEG_ACCURACY` / :data:`HUMAN_ACCURACY`.
    plant : OpenSimPlant, optional
        Run against this plant instead of the one `scenario` names (e.g.
        ``OpenSimPlant.human(muscles=False)``); it is reset to the scenario's initial state.
        `accuracy` is then ignored.

    Returns
    -------
    Result
        The same arrays as the built-in plants.

    Raises
    ------
    OpenSimNotInstalledError
        If ``opensim`` cannot be imported.
    ConfigError
        For invalid controller parameters.
    ExoError
        If the start-up timing check fails.
    DivergenceError
        As :func:`exoctl.simulate`.
    """
    from exoctl.simulation import Result, reference_trajectory

    q_ref, qd_ref = reference_trajectory(scenario)
    reference: list[X4] = [
        (float(a), float(b), float(c), float(d))
        for a, b, c, d in zip(q_ref[0], q_ref[1], qd_ref[0], qd_ref[1], strict=True)
    ]
    x0 = tuple(np.asarray(reference[0]) - np.asarray(scenario.initial_error))
    leg = scenario.leg.build()
    try:
        controller = _core.Controller(
            scenario.controller, scenario.core_params(), leg=leg, dt=scenario.dt
        )
    except _core.ConfigError as exc:
        raise _core.ConfigError(f"controller {scenario.controller!r}: {exc}") from None
    if plant is None:
        plant = plant_for(scenario, accuracy=accuracy)
    plant.reset(x0)
    check = plant.check_timing(leg)
    if not check.ok:
        raise _core.ExoError(
            f"OpenSim timing self-check failed: the torque set at step k does not act over "
            f"step k as a held torque (ratio dq/(T dqd) = {check.ratio}, expected 0.5; "
            f"dqd = {check.dqd}, nominal {check.expected_dqd})"
        )
    arrays = plant.run(controller, reference, disturbance_series(scenario))
    return Result.from_arrays(scenario, arrays)
