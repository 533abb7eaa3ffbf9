"""OpenSim plants: exoctl's Rust controllers driving an OpenSim model, one period at a time.

Two plants, chosen by :attr:`exoctl.Scenario.plant` (registered in :mod:`exoctl.plants`):

- ``"opensim-leg"``: a model built in code from the scenario's plant leg
  (:attr:`Scenario.plant_leg`): ground, a pelvis welded to it (a suspended swing leg, as on
  treadmill rehabilitation robots), the thigh ``femur_r`` on the hip ``PinJoint``
  (coordinate ``hip_flexion_r``) and the shank + foot ``tibia_r`` on the knee ``PinJoint``
  (``knee_angle_r``). Each body's COM lies at ``lc`` along its body frame's -y axis, its
  inertia about the COM is ``i`` about z, and the knee frame sits at ``l1`` along the thigh's
  -y axis: the same model as exo-core's :class:`exoctl.LegParams`, so this plant checks the
  co-simulation loop against the built-in plant.
- ``"opensim-human"``: the OpenSim model :attr:`Scenario.model` names (an
  :class:`exoctl.ModelSpec`: file, side or coordinate names), by default OpenSim's
  subject01 (gait10dof18musc, 72.6 kg, the paper's subject; bundled as
  ``exoctl/data/subject01.osim``), right leg. The pelvis and every coordinate except the
  driven hip and knee are locked at their default values; the muscles (subject01: 18
  Millard muscles) are kept, with zero excitation (passive). The plant leg's ``scale`` and
  ``exo`` change the model (:func:`scale_model`, :func:`add_exo_links`): the "true" plant.
  subject01's knee is a ``CustomJoint`` whose centre translates with the knee angle, and
  its segments are not the controller's two rods: real model mismatch, whatever the
  nominal leg (Winter's by default; :func:`model_leg` extracts the model's, documented in
  ``docs/opensim.md``).

Both get two ``CoordinateActuator``\\ s as the exoskeleton motors (optimal force 1, so the
control value is the joint torque in N·m), driven by ``overrideActuation`` on the Manager's
own state.

An :class:`OpenSimPlant` is a plant object (``reset(x0)``, ``step(tau) -> x``) that the Rust
runner drives like its own plants, so safety limits, divergence checks, the joint-range
stop, partial results and Ctrl-C are the same. Every period ``T`` the runner computes the
torque in Rust and calls :meth:`OpenSimPlant.step`, which sets the two torques (control
plus disturbance) on the Manager's state, integrates to exactly ``(k + 1) T`` with one
persistent ``Manager`` (storage, analyses and OpenSim's logger off) and returns ``q`` and
``q̇``. The torque is held over the period (zero-order hold, as the built-in plants).
At every :meth:`OpenSimPlant.reset` of a plant built for a scenario
(:func:`plant_for`), :meth:`OpenSimPlant.check_timing` proves from the initial state that
the torque set at step ``k`` acts during step ``k``.

``opensim`` is an optional dependency (``pip install "exoctl[opensim]"``); it is imported
only when an OpenSim plant is built, and its absence raises
:class:`OpenSimNotInstalledError`.
"""

from __future__ import annotations

import functools
import math
import os
import stat
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from exoctl import _core
from exoctl._core import LegParams

if TYPE_CHECKING:
    from exoctl.scenario import ExoLinks, LegScale, Scenario

__all__ = [
    "HUMAN_ACCURACY",
    "INSTALL_HINT",
    "LEG_ACCURACY",
    "OPENSIM_PLANTS",
    "LegExtraction",
    "OpenSimNotInstalledError",
    "OpenSimPlant",
    "TimingCheck",
    "add_exo_links",
    "build_human_model",
    "build_leg_model",
    "extract_leg",
    "human_model_path",
    "model_leg",
    "plant_for",
    "scale_model",
    "storage_labels",
    "subject01_leg",
]

#: The plant names this module serves (registered in :mod:`exoctl.plants`).
OPENSIM_PLANTS = ("opensim-leg", "opensim-human")
#: How to get the optional dependency.
INSTALL_HINT = 'pip install "exoctl[opensim]"  (installs opensim==4.6 from PyPI)'
#: Relative accuracy of OpenSim's Runge-Kutta-Merson integrator for ``opensim-leg``: the
#: zero-torque swing then agrees with the built-in RK4 plant to ~1e-10 rad over 1 s.
LEG_ACCURACY = 1e-10
#: Integrator accuracy for ``opensim-human`` (muscle states make it ~50x costlier per step;
#: the choice and its convergence are measured in ``docs/opensim.md``).
HUMAN_ACCURACY = 1e-8
#: The two driven coordinates of ``opensim-leg`` and the default ones of ``opensim-human``
#: (:class:`exoctl.ModelSpec` names others), in exoctl's joint order.
COORDINATES = ("hip_flexion_r", "knee_angle_r")
#: Probe torque of the start-up timing check, N·m at each joint.
PROBE_TORQUE = 10.0
#: Allowed deviation of :attr:`TimingCheck.ratio` from 1/2.
TIMING_TOLERANCE = 0.02

_BUNDLED_MODEL = "subject01.osim"
#: The ``opensim-leg`` model's hip and knee joints.
_LEG_JOINTS = ("hip_r", "knee_r")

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


def build_leg_model(leg: LegParams) -> Any:
    """Build the ``opensim-leg`` model: exo-core's two-link leg as an OpenSim model.

    Parameters
    ----------
    leg : exoctl.LegParams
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
    hip = osim.PinJoint(_LEG_JOINTS[0], pelvis, zero, zero, thigh, zero, zero)
    knee = osim.PinJoint(_LEG_JOINTS[1], thigh, vec(0.0, -leg.l1, 0.0), zero, shank, zero, zero)
    for joint, coordinate in zip((hip, knee), COORDINATES, strict=True):
        joint.updCoordinate().setName(coordinate)
        model.addJoint(joint)
    _add_motors(osim, model)
    return model


def build_human_model(
    path: str | Path | None = None,
    *,
    coordinates: tuple[str, str] = COORDINATES,
    muscles: bool = True,
    scale: LegScale | None = None,
    exo: ExoLinks | None = None,
) -> Any:
    """Build the ``opensim-human`` model from an ``.osim`` file: a swing leg of the model.

    Parameters
    ----------
    path : str or Path, optional
        The model file; default :func:`human_model_path` (subject01).
    coordinates : (str, str)
        The hip and knee coordinates to drive (the leg's side), e.g.
        ``("hip_flexion_l", "knee_angle_l")``.
    muscles : bool
        Keep the muscles (the ``opensim-human`` plant). ``False`` removes them, leaving the
        skeleton alone: used to separate the muscles' share of the model mismatch.
    scale : exoctl.LegScale, optional
        Factors on the leg's segments (:func:`scale_model`): the plant a heavier, taller
        or otherwise built subject than the file.
    exo : exoctl.ExoLinks, optional
        Exoskeleton links welded to the thigh and the shank (:func:`add_exo_links`),
        added after the scale.

    Returns
    -------
    opensim.Model
        The model with every coordinate except the two locked at its default value (so
        the pelvis is fixed), its muscles kept (or removed), the leg scaled, the links
        welded on and the two exoskeleton actuators ``<coordinate>_exo`` added.

    Raises
    ------
    OpenSimNotInstalledError
        If ``opensim`` cannot be imported.
    ConfigError
        If the file is missing, or its hip and knee are not a chain of two bodies
        (:func:`extract_leg`), or `scale` cannot be applied.
    """
    osim = _opensim()
    model = _load_model(path)
    _chain(model, coordinates)  # refuses a model whose hip and knee are not a leg
    # Extracted only when needed: it initialises the whole model's system.
    if scale is not None:
        scale_model(model, _extract(model, coordinates), scale)
    if exo is not None:
        add_exo_links(model, _extract(model, coordinates), exo)
    coordinate_set = model.getCoordinateSet()
    for i in range(coordinate_set.getSize()):
        if coordinate_set.get(i).getName() not in coordinates:
            coordinate_set.get(i).set_locked(True)
    if not muscles:
        forces = model.updForceSet()
        for i in reversed(range(forces.getSize())):
            if osim.Muscle.safeDownCast(forces.get(i)) is not None:
                forces.remove(i)
    _add_motors(osim, model, coordinates)
    return model


def _model_file(path: Path) -> None:
    """Refuse a model path that is not a regular file, saying what it is (a FIFO, a
    directory and /dev/zero were all "no such file"; OpenSim would block on a FIFO or
    read /dev/zero for ever)."""
    from exoctl._io import _kind
    from exoctl._validate import shown

    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise _core.ConfigError(f"OpenSim model {shown(str(path))}: no such file") from None
    except OSError as exc:
        raise _core.ConfigError(
            f"OpenSim model {shown(str(path))}: cannot be read: {exc.strerror or exc}"
        ) from None
    if not stat.S_ISREG(mode):
        raise _core.ConfigError(
            f"OpenSim model {shown(str(path))}: {_kind(mode)}, not a regular file (name an "
            ".osim file)"
        )


def _load_model(path: str | Path | None) -> Any:
    path = human_model_path() if path is None else Path(path)
    _model_file(path)
    osim = _opensim()
    try:
        return osim.Model(str(path))
    except RuntimeError as exc:  # OpenSim's parse errors
        raise _core.ConfigError(f"OpenSim model {str(path)!r} does not load: {exc}") from None


def _add_motors(osim: Any, model: Any, coordinates: tuple[str, str] = COORDINATES) -> None:
    for coordinate in coordinates:
        motor = osim.CoordinateActuator(coordinate)
        motor.setName(f"{coordinate}_exo")
        motor.setOptimalForce(1.0)  # control value = torque in N·m
        motor.setMinControl(-math.inf)
        motor.setMaxControl(math.inf)
        model.addForce(motor)


def scale_model(model: Any, leg: LegExtraction, scale: LegScale) -> None:
    """Scale a model's leg in place as :meth:`exoctl.LegParams.scaled` scales a leg.

    Every body of the thigh and the shank + foot (:attr:`LegExtraction.thigh_bodies`,
    :attr:`LegExtraction.shank_bodies`) is scaled by ``scale.length`` in all three
    directions with OpenSim's own ``Model.scale`` (body frames, joint offsets, the knee's
    translation functions, COMs, muscle paths; inertias by ``length**2``); masses are
    then multiplied by ``scale.mass`` and inertias by ``scale.mass`` again. The
    ``scale.inertia`` factor scales the segment's inertia about its COM, parallel-axis
    terms of the lumped bodies included: the segment's own body (``femur``, ``tibia``)
    takes the difference, its whole inertia tensor multiplied by one factor. So
    :func:`extract_leg` of the scaled model is ``extract_leg(...).params.scaled(...)``
    (to rounding).

    Parameters
    ----------
    model : opensim.Model
    leg : LegExtraction
        :func:`extract_leg` of `model` (before scaling).
    scale : exoctl.LegScale

    Raises
    ------
    ConfigError
        If ``scale.inertia`` would make a body's inertia negative.
    """
    osim = _opensim()
    bodies = model.getBodySet()
    names = (*leg.thigh_bodies, *leg.shank_bodies)
    if scale.length != 1.0:
        scales = osim.ScaleSet()
        for name in names:
            s = osim.Scale()
            s.setSegmentName(name)
            s.setScaleFactors(osim.Vec3(scale.length))
            s.setApply(True)
            scales.cloneAndAppend(s)
        # preserveMassDist: masses stay, inertias scale by length**2 (set below).
        if not model.scale(model.initSystem(), scales, True, -1.0):
            raise _core.ConfigError("OpenSim could not scale the model")
    for name in names:
        body = bodies.get(name)
        body.setMass(float(body.getMass()) * scale.mass)
        body.setInertia(_scaled_inertia(osim, body.getInertia(), scale.mass))
    if scale.inertia != 1.0:
        lengthened = leg.params.scaled(mass=scale.mass, length=scale.length)
        for main, segment_i in (
            (leg.thigh_bodies[0], lengthened.i1),
            (leg.shank_bodies[0], lengthened.i2),
        ):
            body = bodies.get(main)
            izz = float(body.getInertia().getMoments().get(2))
            factor = 1.0 + (scale.inertia - 1.0) * segment_i / izz
            if factor <= 0.0:
                raise _core.ConfigError(
                    f"LegScale.inertia = {scale.inertia:g} would give body {main!r} a negative "
                    "inertia (its segment's inertia is mostly other bodies' parallel-axis terms)"
                )
            body.setInertia(_scaled_inertia(osim, body.getInertia(), factor))


def _scaled_inertia(osim: Any, inertia: Any, factor: float) -> Any:
    mo, pr = inertia.getMoments(), inertia.getProducts()
    return osim.Inertia(
        *(float(mo.get(i)) * factor for i in range(3)),
        *(float(pr.get(i)) * factor for i in range(3)),
    )


def add_exo_links(model: Any, leg: LegExtraction, exo: ExoLinks) -> None:
    """Weld exoskeleton link bodies to a model's thigh and shank, in place.

    Each link with a mass is a body ``<segment body>_exo`` (e.g. ``femur_r_exo``) with
    its COM at its origin and inertia ``(i, i, i)`` about it, on a ``WeldJoint`` at
    ``com`` metres from the proximal joint centre along the segment line (hip centre →
    knee centre, knee centre → ankle centre, at zero joint angles): where
    :meth:`exoctl.LegParams.with_exo` puts it.

    Parameters
    ----------
    model : opensim.Model
    leg : LegExtraction
        :func:`extract_leg` of `model` (after any scaling).
    exo : exoctl.ExoLinks
    """
    osim = _opensim()
    bodies = model.getBodySet()
    links = (
        (leg.thigh_bodies[0], leg.hip_in_thigh, leg.knee_in_femur, exo.thigh_mass, exo.thigh_com,
         exo.thigh_inertia),
        (leg.shank_bodies[0], leg.knee_in_tibia, leg.ankle_in_tibia, exo.shank_mass,
         exo.shank_com, exo.shank_inertia),
    )  # fmt: skip
    for segment, proximal, distal, mass, com, inertia in links:
        if mass == 0.0:
            continue
        start, end = np.array(proximal), np.array(distal)
        at = start + com * (end - start) / np.linalg.norm(end - start)
        link = osim.Body(
            f"{segment}_exo", mass, osim.Vec3(0.0), osim.Inertia(inertia, inertia, inertia)
        )
        model.addBody(link)
        zero = osim.Vec3(0.0)
        weld = osim.WeldJoint(
            f"{segment}_exo_weld",
            bodies.get(segment),
            osim.Vec3(float(at[0]), float(at[1]), 0.0),
            zero,
            link,
            zero,
            zero,
        )
        model.addJoint(weld)
    model.finalizeConnections()


# --------------------------------------------------------------------------- extraction


@dataclass(frozen=True)
class LegExtraction:
    """The controller's nominal two-link leg read from an OpenSim model, with the details.

    All positions are in the sagittal (x forward, y up) plane of the named body frame,
    with the hip and knee coordinates at 0 and every other coordinate at its default
    value (the pose the plant locks it in); the z components (mediolateral) are dropped.
    For subject01 the thigh body is ``femur_r`` and the shank body ``tibia_r`` (``_l`` for
    the left leg).

    Attributes
    ----------
    params : LegParams
        ``m1, lc1, i1``: the thigh bodies lumped; ``m2, lc2, i2``: the shank bodies
        lumped; ``l1`` hip → knee centre, ``l2`` knee centre → ankle, ``g`` the model's
        gravity.
    knee_in_femur : tuple of 2 floats
        Knee centre (the knee joint's child frame, where the knee's translation functions
        put it at knee angle 0) in the thigh body's frame, m.
    thigh_com : tuple of 2 floats
        Lumped thigh COM in the thigh body's frame, m.
    shank_com : tuple of 2 floats
        Lumped shank + foot COM in the shank body's frame, m.
    ankle_in_tibia : tuple of 2 floats
        Ankle centre (the parent frame of the joint distal to the shank body) in the
        shank body's frame, m.
    thigh_com_angle, shank_com_angle : float
        Angle of the COM from the segment line (hip → knee, knee → ankle), rad, positive
        forward: the offsets the two-rod model leaves out.
    hip_in_thigh, knee_in_tibia : tuple of 2 floats
        Hip centre in the thigh body's frame, knee centre in the shank body's frame, m.
    thigh_bodies : tuple of str
        The thigh body (the hip joint's child) and the bodies welded to it.
    shank_bodies : tuple of str
        The shank body (the knee joint's child) and every body distal to it (the foot),
        lumped with their joints at their default values.
    joints : (str, str)
        The joints of the hip and knee coordinates.
    """

    params: LegParams
    knee_in_femur: tuple[float, float]
    thigh_com: tuple[float, float]
    shank_com: tuple[float, float]
    ankle_in_tibia: tuple[float, float]
    thigh_com_angle: float
    shank_com_angle: float
    hip_in_thigh: tuple[float, float]
    knee_in_tibia: tuple[float, float]
    thigh_bodies: tuple[str, ...]
    shank_bodies: tuple[str, ...]
    joints: tuple[str, str]


def _xy(v: Any) -> Array:
    return np.array([float(v.get(0)), float(v.get(1))])


def _pair(a: Array) -> tuple[float, float]:
    return (float(a[0]), float(a[1]))


def _angle_from(line: Array, point: Array) -> float:
    """Angle from `line` to `point` (both from the same origin), positive counter-clockwise
    about z, i.e. forward for vectors that point down."""
    cross = line[0] * point[1] - line[1] * point[0]
    return float(math.atan2(cross, float(line @ point)))


def extract_leg(
    path: str | Path | None = None, *, coordinates: tuple[str, str] = COORDINATES
) -> LegExtraction:
    """Extract the nominal two-link leg of one side of an OpenSim model.

    The chain is found from the coordinates: the thigh is the hip coordinate's joint's
    child body, the knee coordinate's joint must join it to the shank body, and the
    ankle is the joint (not a ``WeldJoint``) whose parent is the shank body.

    Thigh: the thigh body and the bodies welded to it lumped (for subject01: ``femur_r``
    alone). Shank + foot: the shank body and every body distal to it (``tibia_r``,
    ``talus_r``, ``calcn_r``, ``toes_r``) lumped. Lumped: total mass, combined COM, and
    Izz about that COM by the parallel-axis theorem (each body's inertia rotated into the
    segment body's frame first). ``l1`` is the distance from the hip centre to the knee
    centre, ``l2`` from the knee centre to the ankle centre; ``lc1``/``lc2`` are COM
    distances from the hip/knee centre.

    Parameters
    ----------
    path : str or Path, optional
        The model file; default :func:`human_model_path` (subject01).
    coordinates : (str, str)
        Hip and knee coordinate names; ``("hip_flexion_l", "knee_angle_l")`` for
        subject01's left leg.

    Returns
    -------
    LegExtraction

    Raises
    ------
    OpenSimNotInstalledError
        If ``opensim`` cannot be imported.
    ConfigError
        If the file is missing or not a regular file, lacks a coordinate, or the
        coordinates are not a thigh-shank chain with an ankle.
    """
    return _extract(_load_model(path), coordinates)


def _joints_by_parent(model: Any) -> dict[str, list[tuple[Any, str]]]:
    """Parent body name -> [(joint, child body name)]."""
    out: dict[str, list[tuple[Any, str]]] = {}
    joints = model.getJointSet()
    for i in range(joints.getSize()):
        j = joints.get(i)
        parent = j.getParentFrame().findBaseFrame().getName()
        out.setdefault(parent, []).append((j, j.getChildFrame().findBaseFrame().getName()))
    return out


def _chain(model: Any, coordinates: tuple[str, str]) -> tuple[Any, Any, Any, list[str], list[str]]:
    """(hip joint, knee joint, ankle joint, thigh bodies, shank bodies) of a model's leg."""
    coordinate_set = model.getCoordinateSet()
    missing = [c for c in coordinates if not coordinate_set.contains(c)]
    if missing:
        raise _core.ConfigError(f"the OpenSim model has no coordinate {missing[0]!r}")
    hip = coordinate_set.get(coordinates[0]).getJoint()
    knee = coordinate_set.get(coordinates[1]).getJoint()
    thigh = hip.getChildFrame().findBaseFrame().getName()
    if knee.getParentFrame().findBaseFrame().getName() != thigh:
        raise _core.ConfigError(
            f"the OpenSim model's knee joint {knee.getName()!r} ({coordinates[1]}) does not "
            f"hang from the hip joint's child body {thigh!r} ({coordinates[0]})"
        )
    shank = knee.getChildFrame().findBaseFrame().getName()
    children = _joints_by_parent(model)

    def welded(body: str) -> list[str]:
        out = [body]
        for j, child in children.get(body, []):
            if j.getConcreteClassName() == "WeldJoint":
                out += welded(child)
        return out

    def subtree(body: str) -> list[str]:
        out = [body]
        for _, child in children.get(body, []):
            out += subtree(child)
        return out

    ankles = [j for j, _ in children.get(shank, []) if j.getConcreteClassName() != "WeldJoint"]
    if not ankles:
        raise _core.ConfigError(
            f"the OpenSim model has no joint distal to the shank body {shank!r} (an ankle, "
            "for the shank length l2)"
        )
    return hip, knee, ankles[0], welded(thigh), subtree(shank)


def _lump(state: Any, bodies: Any, names: Sequence[str], frame: Any) -> tuple[float, Array, float]:
    """Total mass, COM (xy in `frame`) and Izz about that COM of the bodies `names`."""
    masses, coms, izz = [], [], []
    for name in names:
        b = bodies.get(name)
        masses.append(float(b.getMass()))
        coms.append(_xy(b.findStationLocationInAnotherFrame(state, b.getMassCenter(), frame)))
        # Keep the Transform alive while reading its rotation: SWIG's R() is a view into it.
        xform = b.findTransformBetween(state, frame)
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
    total = float(mass.sum())
    com: Array = (mass[:, None] * points).sum(axis=0) / total
    # Parallel-axis theorem about the lumped COM; z offsets do not enter Izz.
    return total, com, float(np.sum(np.array(izz) + mass * ((points - com) ** 2).sum(axis=1)))


def _extract(model: Any, coordinates: tuple[str, str]) -> LegExtraction:
    osim = _opensim()
    hip_joint, knee_joint, ankle_joint, thigh_names, shank_names = _chain(model, coordinates)
    state = model.initSystem()
    coordinate_set = model.getCoordinateSet()
    for name in coordinates:
        coordinate_set.get(name).setValue(state, 0.0, False)
    model.realizePosition(state)
    bodies = model.getBodySet()
    femur, tibia = bodies.get(thigh_names[0]), bodies.get(shank_names[0])
    origin = osim.Vec3(0.0)

    def at(frame: Any, body: Any) -> Array:
        return _xy(frame.findStationLocationInAnotherFrame(state, origin, body))

    hip = at(hip_joint.getChildFrame(), femur)
    knee = at(knee_joint.getChildFrame(), femur)
    knee_in_tibia = at(knee_joint.getChildFrame(), tibia)
    ankle = at(ankle_joint.getParentFrame(), tibia)
    m1, com1, i1 = _lump(state, bodies, thigh_names, femur)
    m2, com2, i2 = _lump(state, bodies, shank_names, tibia)
    gravity = model.getGravity()
    g = math.sqrt(sum(float(gravity.get(i)) ** 2 for i in range(3)))

    params = LegParams(
        m1=m1,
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
        knee_in_femur=_pair(knee),
        thigh_com=_pair(com1),
        shank_com=_pair(com2),
        ankle_in_tibia=_pair(ankle),
        thigh_com_angle=_angle_from(knee - hip, com1 - hip),
        shank_com_angle=_angle_from(ankle - knee_in_tibia, com2 - knee_in_tibia),
        hip_in_thigh=_pair(hip),
        knee_in_tibia=_pair(knee_in_tibia),
        thigh_bodies=tuple(thigh_names),
        shank_bodies=tuple(shank_names),
        joints=(hip_joint.getName(), knee_joint.getName()),
    )


@functools.lru_cache(maxsize=1)
def subject01_leg() -> LegParams:
    """The nominal leg extracted from subject01's right side: :func:`extract_leg`.

    Computed once per process (the bundled file does not change).

    Returns
    -------
    LegParams
    """
    return extract_leg().params


def model_leg(scenario: Scenario) -> LegParams:
    """The nominal leg extracted from the model a scenario's plant simulates.

    :func:`extract_leg` of ``scenario.model`` (its file and side; the bundled subject01,
    right side, when ``None``), before the plant leg's scale and exoskeleton links. Use
    it to give the controller the model's own segments:
    ``sc.replace(leg=exoctl.LegSpec(params=model_leg(sc)))``.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    LegParams
    """
    spec = scenario.model_spec
    if spec.path is None and spec.coordinates == COORDINATES:
        return subject01_leg()
    return extract_leg(spec.path, coordinates=spec.coordinates).params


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

    Build with :meth:`leg` or :meth:`human` (or :func:`plant_for` a scenario). :meth:`reset`
    sets the state, :meth:`step` applies a torque, integrates one period and returns the
    new ``x = (q1, q2, q̇1, q̇2)``, :meth:`state` reads it: the plant protocol of
    :mod:`exoctl.plants`, so ``exoctl.simulate(scenario, plant=OpenSimPlant.human())``
    runs it.

    Parameters
    ----------
    model : opensim.Model
        A model with the two `coordinates` and an actuator ``<coordinate>_exo`` on each
        (see :func:`build_leg_model`, :func:`build_human_model`).
    dt : float
        Control period ``T``, s.
    accuracy : float
        Relative accuracy of the Runge-Kutta-Merson integrator.
    passive_muscles : bool
        Start every muscle at its minimum activation (the steady state under zero
        excitation) and equilibrate fibre and tendon at each :meth:`reset`.
    nominal : exoctl.LegParams, optional
        The controller's leg: with it, every :meth:`reset` runs :meth:`check_timing` and
        raises :class:`exoctl.ExoError` if the check fails.
    coordinates : (str, str)
        The hip and knee coordinates the plant drives and reports, in exoctl's joint
        order.
    """

    def __init__(
        self,
        model: Any,
        *,
        dt: float,
        accuracy: float,
        passive_muscles: bool = False,
        nominal: LegParams | None = None,
        coordinates: tuple[str, str] = COORDINATES,
    ) -> None:
        self._osim = osim = _opensim()
        self.dt = float(dt)
        self.accuracy = float(accuracy)
        self._passive_muscles = passive_muscles
        self.model = model
        self.coordinates = coordinates
        coordinate_set, forces = model.getCoordinateSet(), model.getForceSet()
        for c in coordinates:
            if not coordinate_set.contains(c):
                raise _core.ConfigError(f"OpenSimPlant: the model has no coordinate {c!r}")
            if not forces.contains(f"{c}_exo"):
                raise _core.ConfigError(f"OpenSimPlant: the model has no actuator {c + '_exo'!r}")
        self._default_state = model.initSystem()
        self._coords = tuple(coordinate_set.get(c) for c in coordinates)
        self._motors = tuple(
            osim.CoordinateActuator.safeDownCast(forces.get(f"{c}_exo")) for c in coordinates
        )
        self._manager: Any = None
        self._initial: Any = None
        self.k = 0
        self.nominal = nominal
        #: The last start-up timing check (see :meth:`check_timing`).
        self.timing: TimingCheck | None = None

    @classmethod
    def leg(
        cls, leg: LegParams, *, dt: float = 0.001, accuracy: float = LEG_ACCURACY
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
        coordinates: tuple[str, str] = COORDINATES,
        scale: LegScale | None = None,
        exo: ExoLinks | None = None,
    ) -> OpenSimPlant:
        """The ``opensim-human`` plant (see :func:`build_human_model`), muscles passive."""
        model = build_human_model(
            path, coordinates=coordinates, muscles=muscles, scale=scale, exo=exo
        )
        return cls(
            model, dt=dt, accuracy=accuracy, passive_muscles=muscles, coordinates=coordinates
        )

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
        if self.nominal is not None:
            self.timing = check = self.check_timing(self.nominal)
            if not check.ok:
                raise _core.ExoError(
                    "OpenSim timing self-check failed: the torque set at step k does not "
                    f"act over step k as a held torque (ratio dq/(T dqd) = {check.ratio}, "
                    f"expected 0.5; dqd = {check.dqd}, nominal {check.expected_dqd})"
                )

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

    def step(self, tau: Sequence[float]) -> X4:
        """Hold torque ``tau = (τ_hip, τ_knee)`` (N·m) over one period, integrate it and
        return the new state ``(q1, q2, q̇1, q̇2)``.

        The torque is set on the Manager's own state, then the Manager integrates to
        exactly ``(k + 1) T``. OpenSim's integrator failing raises its ``RuntimeError``
        (in a run: :class:`exoctl.PlantError` with it as the cause).
        """
        manager = self._manager
        if manager is None:
            self._require_reset()
        st = manager.getState()
        hip_motor, knee_motor = self._motors
        hip_motor.setOverrideActuation(st, float(tau[0]))
        knee_motor.setOverrideActuation(st, float(tau[1]))
        self.k += 1
        manager.integrate(self.k * self.dt)
        st = manager.getState()
        hip, knee = self._coords
        return (hip.getValue(st), knee.getValue(st), hip.getSpeedValue(st), knee.getSpeedValue(st))

    def check_timing(self, nominal: LegParams, probe: float = PROBE_TORQUE) -> TimingCheck:
        """Prove that the torque set at step ``k`` acts during step ``k`` (:class:`TimingCheck`).

        Runs from the state of the last :meth:`reset` and restores it afterwards.

        Parameters
        ----------
        nominal : exoctl.LegParams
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


# --------------------------------------------------------------------------- scenario


def plant_for(scenario: Scenario, *, accuracy: float | None = None) -> OpenSimPlant:
    """Build the OpenSim plant a scenario names (the plant registry's factory).

    ``opensim-leg`` is :attr:`Scenario.plant_leg` as an OpenSim model. ``opensim-human``
    is :attr:`Scenario.model_spec`'s model (file, side, muscles) with the plant leg's
    ``scale`` and ``exo`` applied to the model's own segments (:func:`scale_model`,
    :func:`add_exo_links`); the plant leg's segments (Winter's table or ``params``) are
    the controller's business only. The plant checks its timing at every reset against
    the scenario's nominal leg.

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
    nominal = scenario.leg.build()
    if scenario.plant == "opensim-leg":
        plant = OpenSimPlant.leg(
            scenario.plant_leg.build(),
            dt=scenario.dt,
            accuracy=LEG_ACCURACY if accuracy is None else accuracy,
        )
        plant.nominal = nominal
        return plant
    if scenario.plant == "opensim-human":
        spec, true = scenario.model_spec, scenario.plant_leg
        plant = OpenSimPlant.human(
            spec.path,
            dt=scenario.dt,
            accuracy=HUMAN_ACCURACY if accuracy is None else accuracy,
            muscles=spec.muscles,
            coordinates=spec.coordinates,
            scale=true.scale,
            exo=true.exo,
        )
        plant.nominal = nominal
        return plant
    raise _core.ConfigError(
        f"plant {scenario.plant!r} is not an OpenSim plant ({', '.join(OPENSIM_PLANTS)})"
    )


@functools.lru_cache(maxsize=8)
def _coordinate_paths(path: str | None, coordinates: tuple[str, str]) -> tuple[str, str]:
    model = _load_model(path)
    hip, knee, *_ = _chain(model, coordinates)
    return (
        f"/jointset/{hip.getName()}/{coordinates[0]}",
        f"/jointset/{knee.getName()}/{coordinates[1]}",
    )


def storage_labels(scenario: Scenario) -> tuple[tuple[str, str], tuple[str, str]]:
    """The OpenSim names of a run's hip and knee: coordinate paths and actuator names.

    For ``opensim-human`` they are the model's (``/jointset/hip_l/hip_flexion_l``; read
    from the file, which needs ``opensim``); every other plant is exoctl's two-link leg,
    named as the ``opensim-leg`` model names it (:func:`build_leg_model`).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    coordinates : (str, str)
        Absolute paths of the two coordinates; a state's value is ``<path>/value``, its
        speed ``<path>/speed``.
    actuators : (str, str)
        Names of the two exoskeleton actuators, ``<coordinate>_exo``.
    """
    if scenario.plant == "opensim-human":
        spec = scenario.model_spec
        coordinates = spec.coordinates
        paths = _coordinate_paths(spec.path, coordinates)
    else:
        coordinates = COORDINATES
        paths = (
            f"/jointset/{_LEG_JOINTS[0]}/{coordinates[0]}",
            f"/jointset/{_LEG_JOINTS[1]}/{coordinates[1]}",
        )
    return paths, (f"{coordinates[0]}_exo", f"{coordinates[1]}_exo")
