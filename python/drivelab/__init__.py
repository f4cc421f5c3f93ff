"""drivelab from Python: the same run service as the ``drivelab`` command line.

- :func:`run` runs a vehicle on a drive cycle, mission or scenario and gives its summary
  (the command line's ``summary.json``, number for number) and its trace (a DataFrame).
- :class:`Simulation` steps a run yourself, so that a Python controller can read bus signals
  and hold others at its own values every step (software in the loop).
- :func:`vehicle` gives a vehicle file as a dict; :func:`run` takes such a dict back.
- :func:`sweep`, :func:`identify` and :func:`optimize` run the command line's studies;
  :mod:`drivelab.ray` runs a sweep's variants on a Ray cluster.

Keyword arguments of :func:`run` and :class:`Simulation` are the fields of the run request,
named as the command line's flags with ``_`` for ``-`` (``speed_kmh``, ``duration_s``,
``step_ms``, ``record``, ``record_hz``, ``payload_kg``, ``mode``, ``overrides``, ``faults`` …).
A misspelt one is refused, naming those expected.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Mapping, Union

import numpy as np

from . import _drivelab
from ._drivelab import DrivelabError

if TYPE_CHECKING:  # pandas is imported on first use: `import drivelab` stays quick.
    import pandas as pd

__all__ = [
    "DrivelabError",
    "Result",
    "Simulation",
    "identify",
    "optimize",
    "run",
    "sweep",
    "vehicle",
]

Vehicle = Union[str, os.PathLike, Mapping[str, Any]]
Settings = Union[Mapping[str, Any], Iterable[str], None]


def _workspace(workspace: str | os.PathLike | None) -> str:
    return str(workspace or os.environ.get("DRIVELAB_WORKSPACE", "drivelab-out"))


def _toml_file(value: Mapping[str, Any], stem: str) -> str:
    """Writes a dict (a vehicle or study) as a TOML file and returns its path."""
    text = _drivelab.toml_from_json(json.dumps(value))
    folder = Path(tempfile.mkdtemp(prefix="drivelab-"))
    path = folder / f"{stem}.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


def _settings(set: Settings) -> list[str]:
    """``{"chassis.cda_m2": 5.04}`` or ``["chassis.cda_m2=5.04", "engine.x[*]*=1.1"]``."""
    if set is None:
        return []
    if isinstance(set, Mapping):
        # A key may end in its operator: {"engine.full_load.torque_nm[*]*": 1.1} scales.
        return [f"{path}={value}" for path, value in set.items()]
    return [str(s) for s in set]


def _request(
    vehicle: Vehicle,
    cycle: str | os.PathLike | None,
    mission: str | os.PathLike | None,
    scenario: str | None,
    set: Settings,
    workspace: str | os.PathLike | None,
    out: str | os.PathLike | None,
    options: Mapping[str, Any],
) -> str:
    if isinstance(vehicle, Mapping):
        name = str(vehicle.get("name", "vehicle")).replace("/", "_") or "vehicle"
        vehicle = _toml_file(vehicle, name)
    req: dict[str, Any] = {"vehicle": os.fspath(vehicle), "workspace": _workspace(workspace)}
    if cycle is not None:
        req["cycle"] = os.fspath(cycle)
    if mission is not None:
        req["mission"] = os.fspath(mission)
    if scenario is not None:
        req["scenario"] = scenario
    if out is not None:
        req["out"] = os.fspath(out)
    req["sets"] = _settings(set)
    for key, value in options.items():
        if isinstance(value, os.PathLike):
            value = os.fspath(value)
        req[key] = value
    if isinstance(req.get("record"), (list, tuple)):
        req["record"] = ",".join(req["record"])
    return json.dumps(req)


@dataclass
class Result:
    """A finished run.

    Attributes:
        summary: the run's summary, as ``summary.json`` holds it (energy audit, fuel, following,
            scenario sections, ``settings`` …).
        arrays: the trace as numpy arrays by signal name, ``time_s`` first (no copies of the
            simulation's buffers).
        out: the run's folder where it wrote its files (``out=`` given), else ``None``.
    """

    summary: dict[str, Any]
    arrays: dict[str, np.ndarray]
    out: Path | None = None
    _trace: pd.DataFrame | None = field(default=None, repr=False)

    @property
    def trace(self) -> pd.DataFrame:
        """The trace as a DataFrame: ``time_s`` and one column per recorded signal."""
        if self._trace is None:
            import pandas as pd

            self._trace = pd.DataFrame(self.arrays, copy=False)
        return self._trace

    @staticmethod
    def _from(native: tuple) -> "Result":
        text, (names, time, columns), out = native
        arrays = {"time_s": time}
        arrays.update(zip(names, columns))
        return Result(json.loads(text), arrays, Path(out) if out else None)


def run(
    vehicle: Vehicle = "city-bus",
    *,
    cycle: str | os.PathLike | None = None,
    mission: str | os.PathLike | None = None,
    scenario: str | None = None,
    set: Settings = None,
    out: str | os.PathLike | None = None,
    workspace: str | os.PathLike | None = None,
    **options: Any,
) -> Result:
    """Runs a vehicle and returns its :class:`Result`.

    Args:
        vehicle: a preset name (``"city-bus"``), a vehicle file (TOML), a VECTO job
            (``.vecto``), a FASTSim vehicle (``.yaml``), or a vehicle file as a dict
            (:func:`vehicle` gives one).
        cycle: an embedded drive cycle (``"manhattan_bus"``) or a CSV file.
        mission: a distance-based mission (``"long_haul"``) instead of a cycle.
        scenario: ``drive-cycle`` (default), ``wot``, ``stall``, ``gradeability``,
            ``cruise``, ``coastdown`` or ``scripted``.
        set: changed values of the vehicle by their path, as ``drivelab run --set``:
            ``{"chassis.cda_m2": 5.04}`` or ``["engine.full_load.torque_nm[*]*=1.1"]``.
        out: write the run's files there (and list it in the workspace's catalog), as
            ``drivelab run --out`` does; by default nothing is written.
        workspace: the catalog's folder for ``out`` runs (default ``$DRIVELAB_WORKSPACE`` or
            ``drivelab-out``).
        **options: any other field of the run request (``speed_kmh=50``, ``mode="energy"``,
            ``record="all"``, ``record_hz=100``, ``payload_kg=5000`` …).

    Raises:
        DrivelabError: a bad vehicle, setting, cycle or option, with the reader's message.
    """
    req = _request(vehicle, cycle, mission, scenario, set, workspace, out, options)
    return Result._from(_drivelab.run(req, out is not None))


class Simulation:
    """A drive cycle or mission stepped by the caller (forward mode).

    Between steps, read any bus signal with :meth:`get` and hold any signal at your own value
    with :meth:`hold` (it stays held until :meth:`release`): a Python controller takes over
    what the vehicle's controller would write.

    Example::

        sim = drivelab.Simulation("city-bus", cycle="manhattan_bus")
        gear = sim.signal_id("GearboxCmd_Gear_1")
        while not sim.step(10):          # 10 ms at the default 1 ms step
            if sim.get("Vehicle_Speed_mps") > 10:
                sim.hold(gear, 4)
        result = sim.result()
    """

    def __init__(
        self,
        vehicle: Vehicle = "city-bus",
        *,
        cycle: str | os.PathLike | None = None,
        mission: str | os.PathLike | None = None,
        set: Settings = None,
        **options: Any,
    ) -> None:
        req = _request(vehicle, cycle, mission, None, set, None, None, options)
        self._sim = _drivelab.Simulation(req)

    def step(self, n: int = 1) -> bool:
        """Advances ``n`` model steps; whether the run has ended."""
        return self._sim.step(n)

    @property
    def time(self) -> float:
        """Simulation time, s."""
        return self._sim.time

    @property
    def step_s(self) -> float:
        """Model step, s."""
        return self._sim.step_s

    @property
    def finished(self) -> bool:
        """Whether the run has reached its end."""
        return self._sim.finished

    def signals(self) -> list[str]:
        """Every signal on the bus."""
        return self._sim.signals()

    def signal_id(self, name: str) -> int:
        """A signal's id: faster than its name in :meth:`get` and :meth:`hold` in a loop."""
        return self._sim.signal_id(name)

    def get(self, signal: str | int) -> float:
        """A signal's value as the vehicle's components see it."""
        return self._sim.get(signal)

    def hold(self, signal: str | int, value: float) -> None:
        """Holds a signal at ``value`` until :meth:`release`."""
        self._sim.hold(signal, float(value))

    def release(self, signal: str | int) -> None:
        """Gives a held signal back to its writer."""
        self._sim.release(signal)

    def result(self) -> Result:
        """Runs to the end if needed and summarises the run, as :func:`run` does."""
        return Result._from(self._sim.result())


def vehicle(name: str | os.PathLike = "city-bus") -> dict[str, Any]:
    """A vehicle (preset, file, VECTO job or FASTSim vehicle) as the dict of its full vehicle
    file; change it and give it to :func:`run`."""
    return json.loads(_drivelab.vehicle_json(os.fspath(name)))


def _study_path(study: str | os.PathLike | Mapping[str, Any], stem: str) -> str:
    if isinstance(study, Mapping):
        return _toml_file(study, str(study.get("name", stem)))
    return os.fspath(study)


def sweep(
    study: str | os.PathLike | Mapping[str, Any],
    *,
    jobs: int | None = None,
    workspace: str | os.PathLike | None = None,
    fresh: bool = False,
) -> pd.DataFrame:
    """``drivelab sweep``: runs every variant of a study (TOML file, or its dict) on ``jobs``
    threads and returns its table (what ``table.csv`` holds); ``df.attrs["folder"]`` is the
    sweep's folder. A stopped sweep resumes."""
    import pandas as pd

    folder = _drivelab.run_sweep(_study_path(study, "study"), _workspace(workspace), jobs, fresh)
    df = pd.read_csv(Path(folder) / "table.csv")
    df.attrs["folder"] = folder
    return df


def identify(
    file: str | os.PathLike,
    *,
    jobs: int | None = None,
    workspace: str | os.PathLike | None = None,
    out: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """``drivelab identify``: fits the file's parameters to its measured trace and returns
    ``identify.json`` (fitted values, confidence intervals, residuals); ``["folder"]`` is
    where the fit and the fitted vehicle file were written."""
    folder = _drivelab.run_identify(
        os.fspath(file), _workspace(workspace), jobs, os.fspath(out) if out else None
    )
    result = json.loads((Path(folder) / "identify.json").read_text(encoding="utf-8"))
    result["folder"] = folder
    return result


def optimize(
    file: str | os.PathLike,
    *,
    method: str | None = None,
    starts: int | None = None,
    seed: int | None = None,
    max_evaluations: int | None = None,
    jobs: int | None = None,
    workspace: str | os.PathLike | None = None,
    out: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """``drivelab optimize``: searches the file's parameters and trajectories and returns
    ``optimize.json`` (best point, cost, constraints, each start's search); ``["folder"]`` is
    where the search wrote its files."""
    folder = _drivelab.run_optimize(
        os.fspath(file),
        _workspace(workspace),
        method,
        starts,
        seed,
        max_evaluations,
        jobs,
        os.fspath(out) if out else None,
    )
    result = json.loads((Path(folder) / "optimize.json").read_text(encoding="utf-8"))
    result["folder"] = folder
    return result
