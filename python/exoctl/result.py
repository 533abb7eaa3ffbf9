"""The samples of one closed-loop run (:class:`Result`) and what each series means.

:data:`SIGNALS` is the one table of series names, units and meanings: the column labels
of :meth:`Result.to_pandas`, the labels of :meth:`Result.to_control` and the axis
labels of :mod:`exoctl.plots` come from it.

pandas and python-control are optional (``pip install "exoctl[pandas]"``,
``pip install "exoctl[control]"``); they are imported by the method that needs them, and
their absence raises :class:`MissingExtraError` naming the command that installs them.
"""

from __future__ import annotations

import html
import importlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import IO, TYPE_CHECKING, Any, ClassVar, NamedTuple

import numpy as np
from numpy.typing import NDArray

from exoctl import _core, metrics
from exoctl._io import atomic_writer, file_path
from exoctl._validate import choice, config_error, readonly
from exoctl.scenario import Scenario

if TYPE_CHECKING:
    import control
    import pandas

__all__ = [
    "COLUMNS",
    "JOINTS",
    "SERIES",
    "SIGNALS",
    "STO_KINDS",
    "MissingExtraError",
    "Result",
    "Signal",
]

#: The per-step series of a run, each of shape (2, N), in this order.
SERIES = ("q", "qd", "q_ref", "qd_ref", "tau", "s", "disturbance")

#: Row ``j`` of every (2, N) series is joint ``JOINTS[j]``.
JOINTS = ("hip", "knee")

Array = NDArray[np.float64]


class Signal(NamedTuple):
    """What one series of a :class:`Result` is."""

    #: SI unit, e.g. ``"rad/s"``.
    unit: str
    #: Short name with its symbol, for axis labels, e.g. ``"torque u"``.
    label: str
    #: One line, for documentation.
    meaning: str

    def axis_label(self, joint: str) -> str:
        """Axis label of this series at `joint`, e.g. ``"hip torque u (N·m)"``."""
        return f"{joint} {self.label} ({self.unit})"


#: Name -> :class:`Signal` of ``Result.t``, every :data:`SERIES` and the derived errors.
#: Every sliding variable contains the velocity error with coefficient 1 (eqs. 15, 50,
#: 52), so ``s`` is in rad/s for all three controllers.
SIGNALS: Mapping[str, Signal] = MappingProxyType(
    {
        "t": Signal("s", "time t", "time of sample k, t = k dt"),
        "q": Signal("rad", "angle q", "joint angle; hip flexion > 0, knee flexion < 0"),
        "qd": Signal("rad/s", "velocity q̇", "joint angular velocity"),
        "q_ref": Signal("rad", "reference q_ref", "reference joint angle"),
        "qd_ref": Signal("rad/s", "reference q̇_ref", "reference joint angular velocity"),
        "tau": Signal("N·m", "torque u", "control torque u(k), held from t_k to t_k+1"),
        "s": Signal("rad/s", "sliding variable s", "the controller's own sliding variable s(k)"),
        "disturbance": Signal("N·m", "disturbance ξ", "external torque ξ(k) added to u(k)"),
        "e": Signal("rad", "error e", "tracking error e = q_ref - q"),
        "ed": Signal("rad/s", "velocity error ė", "velocity tracking error q̇_ref - q̇"),
    }
)


class MissingExtraError(_core.ConfigError, ImportError):
    """An optional dependency is not installed; the message says which extra installs it."""


def _optional(module: str, extra: str, what: str) -> Any:
    """Import `module`, or raise :class:`MissingExtraError` naming ``exoctl[extra]``."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(
            f'{what} needs the optional dependency {module!r}: pip install "exoctl[{extra}]"'
        ) from exc


def _column(name: str, joint: str) -> str:
    return f"{name}_{joint} [{SIGNALS[name].unit}]"


#: Labels of a run's table (:meth:`Result.as_array`): ``"t [s]"``, then
#: ``"<series>_<joint> [<unit>]"`` for every :data:`SERIES`, hip before knee. The columns of
#: :meth:`Result.to_pandas` (the first is its index) and the header of ``exoctl``'s
#: ``timeseries_<controller>.csv``.
COLUMNS: tuple[str, ...] = (
    f"t [{SIGNALS['t'].unit}]",
    *(_column(name, joint) for name in SERIES for joint in JOINTS),
)

#: What :meth:`Result.to_sto` writes: the states (coordinate values and speeds) or the
#: controls (the exoskeleton actuators' torques).
STO_KINDS = ("states", "controls")


#: Rows of a table formatted at once when a run is written: a run of MAX_STEPS steps as
#: one string was 3 GB (and its table one more copy of every series).
TABLE_ROWS = 65_536


def write_table(
    f: IO[str], t: Array, columns: Sequence[Array], *, delimiter: str, header: Sequence[str]
) -> None:
    """Write `header`, then one row per sample (``t`` first), every float64 repr-exact
    (``%.17g``), :data:`TABLE_ROWS` rows at a time so that memory stays O(block)."""
    f.write(delimiter.join(header) + "\n")
    for start in range(0, t.shape[0], TABLE_ROWS):
        block = np.column_stack([c[start : start + TABLE_ROWS] for c in (t, *columns)])
        np.savetxt(f, block, fmt="%.17g", delimiter=delimiter)


def _write_sto(
    f: IO[str], name: str, labels: Sequence[str], t: Array, columns: Sequence[Array]
) -> None:
    """An OpenSim storage file (version 1 header, tab-separated, time first)."""
    head = [name, "version=1", f"nRows={t.shape[0]}", f"nColumns={len(labels) + 1}"]
    f.write("\n".join([*head, "inDegrees=no", "endheader"]) + "\n")
    write_table(f, t, columns, delimiter="\t", header=("time", *labels))


@dataclass(frozen=True, eq=False, repr=False)
class Result:
    """The samples of one closed-loop run. Time is the last axis; arrays are read-only.

    Sample ``k`` is at time ``t[k] = k * dt``, ``k = 0..N-1``. The class attribute
    :attr:`SIGNALS` gives each series' unit and meaning.

    Raises
    ------
    ValueError
        If ``t`` is not 1-D or a series does not have shape ``(2, len(t))``.

    Attributes
    ----------
    scenario : Scenario
        The scenario that was run.
    t : ndarray, shape (N,)
        Time, s.
    q, qd : ndarray, shape (2, N)
        Joint angles (rad) and velocities (rad/s): ``[0]`` hip, ``[1]`` knee.
    q_ref, qd_ref : ndarray, shape (2, N)
        Reference angles and velocities.
    tau : ndarray, shape (2, N)
        Control torque ``u(k)`` applied from ``t_k`` to ``t_{k+1}``, N·m.
    s : ndarray, shape (2, N)
        The controller's sliding variable ``s(k)``, rad/s.
    disturbance : ndarray, shape (2, N)
        External torque ``xi(k)`` added to the plant input, N·m.

    Examples
    --------
    >>> import exoctl
    >>> res = exoctl.simulate(exoctl.Scenario.paper())
    >>> res  # doctest: +ELLIPSIS
    Result(controller='afoftsmc', plant='continuous', 3000 steps, 3 s, RMSE hip ... rad)
    >>> exoctl.Result.SIGNALS["s"].unit
    'rad/s'
    """

    #: Name -> :class:`Signal` (unit, label, meaning); see :data:`exoctl.result.SIGNALS`.
    SIGNALS: ClassVar[Mapping[str, Signal]] = SIGNALS

    scenario: Scenario
    t: Array
    q: Array
    qd: Array
    q_ref: Array
    qd_ref: Array
    tau: Array
    s: Array
    disturbance: Array

    def __post_init__(self) -> None:
        t = np.ascontiguousarray(self.t, dtype=np.float64)
        if t.ndim != 1:
            raise ValueError(f"Result.t must be 1-D, got shape {t.shape}")
        object.__setattr__(self, "t", readonly(t))
        for name in SERIES:
            a = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            if a.shape != (2, t.shape[0]):
                raise ValueError(f"Result.{name} must have shape (2, {t.shape[0]}), got {a.shape}")
            object.__setattr__(self, name, readonly(a))

    @classmethod
    def from_arrays(cls, scenario: Scenario, arrays: Mapping[str, Array]) -> Result:
        """Wrap the dict returned by ``exoctl._core.simulate`` (or a ``.partial`` one).

        Parameters
        ----------
        scenario : Scenario
            The scenario that produced the arrays.
        arrays : mapping
            Keys ``"t"`` and :data:`SERIES`; other keys are ignored.

        Returns
        -------
        Result

        Raises
        ------
        ValueError
            If a key is missing or a shape is wrong.
        """
        missing = [k for k in ("t", *SERIES) if k not in arrays]
        if missing:
            raise config_error(
                f"Result.from_arrays: the arrays lack {', '.join(missing)} (keys needed: "
                f"{', '.join(('t', *SERIES))})"
            )
        return cls(scenario, arrays["t"], *(arrays[k] for k in SERIES))

    @property
    def n_steps(self) -> int:
        """Number of samples N."""
        return int(self.t.shape[0])

    @property
    def e(self) -> Array:
        """Tracking error ``q_ref - q``, shape (2, N), rad."""
        return self.q_ref - self.q

    @property
    def ed(self) -> Array:
        """Velocity tracking error ``qd_ref - qd``, shape (2, N), rad/s."""
        return self.qd_ref - self.qd

    @property
    def controller(self) -> str:
        """Name of the controller that was run."""
        return self.scenario.controller

    # ------------------------------------------------------------------ summaries

    def __repr__(self) -> str:
        # Metrics, not arrays: a notebook cell or a log line stays one line.
        head = (
            f"Result(controller={self.controller!r}, plant={self.scenario.plant!r}, "
            f"{self.n_steps} steps, {self.n_steps * self.scenario.dt:g} s"
        )
        if self.n_steps == 0:
            return head + ")"
        r = metrics.rmse(self.e)
        return head + f", RMSE hip {r[0]:.3g} rad, knee {r[1]:.3g} rad)"

    def _repr_html_(self) -> str:
        """A small HTML table of the metrics (Jupyter's rich display)."""
        caption = html.escape(
            f"exoctl Result: {self.controller} on plant {self.scenario.plant}, "
            f"{self.n_steps} steps ({self.n_steps * self.scenario.dt:g} s)"
        )
        rows = []
        if self.n_steps >= 2:
            row = metrics.summarize(self).as_dict()
            # metrics.HEADS titles metrics.COLUMNS[1:] ("hip RMSE" for "hip_rmse"): one
            # table row per metric, one column per joint.
            by_metric: dict[str, dict[str, float]] = {}
            titles: dict[str, str] = {}
            for column, head in zip(metrics.COLUMNS[1:], metrics.HEADS, strict=True):
                joint, metric = column.split("_", 1)
                titles[metric] = head.split(" ", 1)[1]
                by_metric.setdefault(metric, {})[joint] = row[column]
            for metric, values in by_metric.items():
                unit = metrics.UNITS[f"{JOINTS[0]}_{metric}"]
                cells = "".join(f"<td>{values[j]:.4g}</td>" for j in JOINTS)
                rows.append(
                    f"<tr><th>{html.escape(titles[metric])}</th>{cells}"
                    f"<td>{html.escape(unit)}</td></tr>"
                )
        heads = "".join(f"<th>{j}</th>" for j in JOINTS)
        return (
            f"<table><caption>{caption}</caption>"
            f"<thead><tr><th>metric</th>{heads}<th>unit</th></tr></thead>"
            f"<tbody>{''.join(rows)}</tbody></table>"
        )

    # ------------------------------------------------------------------ adapters

    def as_array(self) -> Array:
        """The run as one table: a new ``(N, 15)`` float64 array, columns :data:`COLUMNS`.

        Returns
        -------
        ndarray
            Column 0 is ``t``; then each :data:`SERIES` at the hip and at the knee.
        """
        return np.column_stack(
            [self.t, *(getattr(self, name)[j] for name in SERIES for j in (0, 1))]
        )

    def to_sto(self, path: str | Path, kind: str = "states") -> Path:
        """Write the run as an OpenSim storage file (``.sto``), for the OpenSim GUI and API.

        ``kind="states"``: the hip and knee coordinates' values (rad) and speeds (rad/s),
        labelled with their state-variable paths, e.g.
        ``/jointset/hip_r/hip_flexion_r/value`` and ``.../speed`` (the labels of
        OpenSim's own states files; the model's coordinate and joint names for
        ``opensim-human``, the ``opensim-leg`` model's for every other plant; see
        :func:`exoctl.plants.opensim.storage_labels`). ``kind="controls"``: the two
        exoskeleton actuators' controls, labelled with their names
        (``hip_flexion_r_exo``, ``knee_angle_r_exo``), each the torque the actuator
        applied: ``tau + disturbance`` in N·m (the plant's input; ``tau`` alone is in
        :attr:`tau`). Both have a ``time`` column (s), ``inDegrees=no`` and every
        float64 written exactly; ``opensim.TimeSeriesTable(path)`` reads them.

        Parameters
        ----------
        path : str or Path
            The file to write (atomically: complete or absent).
        kind : {"states", "controls"}

        Returns
        -------
        Path
            `path`.

        Raises
        ------
        ConfigError
            For an unknown `kind`.
        OpenSimNotInstalledError
            For an ``opensim-human`` run without ``opensim`` (the labels come from the
            model file).
        """
        from exoctl.plants.opensim import storage_labels

        choice("Result.to_sto kind", kind, STO_KINDS)
        coordinates, actuators = storage_labels(self.scenario)
        if kind == "states":
            labels = [f"{c}/value" for c in coordinates] + [f"{c}/speed" for c in coordinates]
            columns = [self.q[0], self.q[1], self.qd[0], self.qd[1]]
        else:
            labels = list(actuators)
            applied = self.tau + self.disturbance
            columns = [applied[0], applied[1]]
        path = file_path(path, "Result.to_sto path")
        with atomic_writer(path) as f:
            _write_sto(f, f"exoctl {self.controller} {kind}", labels, self.t, columns)
        return path

    def to_pandas(self) -> pandas.DataFrame:
        """Every series as a DataFrame indexed by time.

        Columns are ``"<series>_<joint> [<unit>]"`` (e.g. ``"q_hip [rad]"``,
        ``"tau_knee [N·m]"``) in :data:`SERIES` order, hip before knee; the index is
        ``"t [s]"``. ``df.attrs`` holds ``units`` (column -> unit), ``controller``,
        ``plant`` and ``dt``. The data are copies (writable).

        Returns
        -------
        pandas.DataFrame

        Raises
        ------
        MissingExtraError
            If pandas is not installed (``pip install "exoctl[pandas]"``).
        """
        pd = _optional("pandas", "pandas", "Result.to_pandas()")
        table = self.as_array()
        index = pd.Index(table[:, 0], name=COLUMNS[0])
        df = pd.DataFrame(table[:, 1:], index=index, columns=list(COLUMNS[1:]))
        df.attrs["units"] = {
            _column(name, joint): SIGNALS[name].unit for name in SERIES for joint in JOINTS
        }
        df.attrs["controller"] = self.controller
        df.attrs["plant"] = self.scenario.plant
        df.attrs["dt"] = self.scenario.dt
        return df

    def to_control(self) -> control.TimeResponseData:
        """The run as python-control's ``TimeResponseData``.

        Outputs are the joint angles ``q``, states ``[q, qd]`` (the plant state ``x``),
        inputs the control torques ``tau`` (the disturbance is not an input here; it is
        in :attr:`disturbance`). Labels are ``q_hip``, ``qd_knee``, ``tau_hip`` etc.

        Returns
        -------
        control.TimeResponseData

        Raises
        ------
        MissingExtraError
            If python-control is not installed (``pip install "exoctl[control]"``).
        """
        ct = _optional("control", "control", "Result.to_control()")

        def labels(name: str) -> list[str]:
            return [f"{name}_{joint}" for joint in JOINTS]

        response: control.TimeResponseData = ct.TimeResponseData(
            np.array(self.t),
            np.array(self.q),
            states=np.vstack([self.q, self.qd]),
            inputs=np.array(self.tau),
            output_labels=labels("q"),
            state_labels=labels("q") + labels("qd"),
            input_labels=labels("tau"),
            sysname=f"exoctl {self.controller}",
            title=f"exoctl {self.controller} on plant {self.scenario.plant}",
        )
        return response
