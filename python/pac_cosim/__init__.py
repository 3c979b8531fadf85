"""pac_cosim: active pantograph control in co-simulation, from Python.

The same tool as the ``orchestrator`` command line, called in-process: a scenario is designed
(the controller and observer LMIs, the sampled-loop certificate) and run with the same library
code, so a run from Python gives the CLI's run table and recorded bytes.

>>> import pac_cosim as pc
>>> s = pc.Scenario.load("scenarios/paper.toml").with_({"observer.gamma": 10})
>>> d = pc.design(s)                       # gains as numpy arrays, report, certificate
>>> r = pc.run(s, record="paper.mcap")     # r.table: one row per step; r.summary: a dict
>>> pc.compare([s], speeds=[250, 300])     # the `orchestrator compare` table
>>> pc.sweep(s, speeds=[150, 300], gammas=[10, 20])
>>> table, meta = pc.read_recording("paper.mcap")

Errors are exceptions of one class per kind (:class:`ScenarioError`, :class:`DesignError`,
:class:`RunError`, :class:`RecordingError`, all :class:`PacError`), carrying the CLI's message
and ``exit_code``. Ctrl-C stops a run at its next step (its recording is closed, complete up to
there) and raises ``KeyboardInterrupt``.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import pandas as pd

from . import _native
from ._native import (
    CSV_HEADER,
    CSV_UNITS,
    PROTOCOL_VERSION,
    DesignError,
    PacError,
    RecordingError,
    RunError,
    Scenario,
    ScenarioError,
    __version__,
    bin_dir,
)

__all__ = [
    "Scenario",
    "Design",
    "RunResult",
    "design",
    "run",
    "compare",
    "sweep",
    "read_recording",
    "PacError",
    "ScenarioError",
    "DesignError",
    "RunError",
    "RecordingError",
    "UNITS",
    "PROTOCOL_VERSION",
    "bin_dir",
    "__version__",
]

PathLike = Union[str, "os.PathLike[str]"]
Progress = Union[None, bool, Callable[[int, int], Any]]

#: The unit of each run-table column (the CSV's columns: ``t,s,k,y,u,z1..z4,zhat1..zhat4,w``).
UNITS: Dict[str, str] = dict(zip(CSV_HEADER.split(","), CSV_UNITS))

# A progress bar appears only when the work is still going after this long (tqdm's `delay`).
_BAR_DELAY_S = 1.0


@dataclass(frozen=True)
class Design:
    """A scenario's design: what every participant is instantiated with, and its checks.

    ``K`` is the state feedback on [ẑ1, ẑ2, ẑ3, ẑ4, w]; ``L`` the observer gain in the form's
    structure (paper: rows L1, L2; normalized: one row; instrumented: the 4 × 5 matrix whose
    column j multiplies the innovation of kinematic channel j).
    """

    K: np.ndarray
    K_actuator: Optional[float]
    resonators: List[Dict[str, Any]]
    observer_form: str
    L: np.ndarray
    k_min: float
    k_max: float
    #: The design report, as ``orchestrator design --json`` writes it.
    report: Dict[str, Any]
    #: The sampled loop's certificate at the scenario's step (``certified``, ``contraction``,
    #: ``spectral_radius``, ``method``, ``text``, ...).
    certificate: Dict[str, Any]
    #: The check at rest on a finite-element line (None for the other fidelities).
    at_rest: Optional[Dict[str, Any]]
    solve_ms: float


@dataclass(frozen=True)
class RunResult:
    """A run: its table (one row per step, the CSV's columns; units in ``table.attrs``) and
    summary. Unpacks as ``table, summary = run(...)``."""

    table: pd.DataFrame
    summary: Dict[str, Any]
    #: How it ran: ``in-process`` or ``distributed (plant on HOST, ...)``.
    mode: str
    #: The recording written, if one was asked for.
    recording: Optional[str]
    certificate: Dict[str, Any] = field(repr=False)
    at_rest: Optional[Dict[str, Any]] = field(repr=False)
    solve_ms: float = field(repr=False)

    def __iter__(self) -> Iterator[Any]:
        return iter((self.table, self.summary))


def design(scenario: Scenario) -> Design:
    """Solve the controller and observer LMIs of ``scenario``, certify its sampled loop at the
    scenario's step and check it at rest on an FE line: ``orchestrator design``.

    Raises :class:`DesignError` when the LMIs are infeasible. A loop that is not certified is
    reported in ``certificate`` (``run`` refuses it unless ``uncertified=True``).
    """
    d = _native.design(scenario)
    g = d["gains"]
    form = g["observer"]["form"]
    L = np.array(g["observer"]["l"], dtype=float)
    if form == "instrumented":
        L = L.T  # stored as five columns of four
    elif form == "normalized":
        L = L[0]
    return Design(
        K=np.array(g["controller"]["k"], dtype=float),
        K_actuator=g["controller"]["k_actuator"],
        resonators=[
            {"omega": r["omega"], "k": np.array(r["k"], dtype=float)}
            for r in g["controller"]["resonators"]
        ],
        observer_form=form,
        L=L,
        k_min=g["k_min"],
        k_max=g["k_max"],
        report=json.loads(d["report_json"]),
        certificate=d["certificate"],
        at_rest=d["at_rest"],
        solve_ms=d["solve_ms"],
    )


def run(
    scenario: Scenario,
    mode: str = "in-process",
    record: Optional[PathLike] = None,
    csv: Optional[PathLike] = None,
    uncertified: bool = False,
    progress: Progress = None,
) -> RunResult:
    """Design, check and run ``scenario``: ``orchestrator run``.

    ``mode`` is ``"in-process"`` (the reference semantics) or ``"distributed"`` (plant,
    observer and controller as three processes over Zenoh on loopback; the binaries are looked
    up in :func:`bin_dir`). ``record`` writes the MCAP recording the CLI's ``--record`` would
    (the same messages, byte for byte); ``csv`` the CLI's ``--csv``. ``uncertified`` runs a
    loop that is not certified at its step. ``progress``: None shows a tqdm bar (when tqdm is
    installed) for a run still going after a second, False none, or a callable
    ``progress(step, steps)``.

    The interpreter is released while the run steps; Ctrl-C stops it at its next step, closes
    its recording, and raises ``KeyboardInterrupt``.
    """
    steps = scenario.steps
    with _progress(progress, steps, "steps") as report:
        r = _native.run(
            scenario,
            mode,
            record=_path(record),
            csv=_path(csv),
            uncertified=uncertified,
            progress=report,
        )
    return RunResult(
        table=_table(r["columns"], 0),
        summary=json.loads(r["summary_json"]),
        mode=r["mode"],
        recording=_path(r["recording"]),
        certificate=r["certificate"],
        at_rest=r["at_rest"],
        solve_ms=r["solve_ms"],
    )


def compare(
    scenarios: Union[Scenario, Sequence[Scenario]],
    speeds: Optional[Sequence[float]] = None,
    progress: Progress = None,
) -> pd.DataFrame:
    """Each scenario with its controller and with a passive pantograph: the rows of
    ``orchestrator compare``'s table, at full precision (one row per scenario, speed and
    pantograph). ``speeds`` (km/h) runs each at those constant speeds over the same stretch of
    line. The full rows (bands, the actuator's reach and floor) are in ``df.attrs["rows"]``.
    ``progress`` as for :func:`run`, counted in compared scenarios; Ctrl-C stops before the
    next one and raises ``KeyboardInterrupt``.
    """
    if isinstance(scenarios, Scenario):
        scenarios = [scenarios]
    scenarios = list(scenarios)
    total = len(scenarios) * (1 if speeds is None else len(speeds))
    with _progress(progress, total, "rows") as report:
        lines, rows = _native.compare(scenarios, None if speeds is None else [float(v) for v in speeds], report)
    df = pd.DataFrame(json.loads(lines))
    df.attrs["rows"] = json.loads(rows)
    return df


def sweep(
    scenario: Scenario,
    speeds: Sequence[float],
    gammas: Optional[Sequence[float]] = None,
    jobs: int = 2,
    connect: Optional[Sequence[str]] = None,
    timeout: Optional[float] = None,
    progress: Progress = None,
) -> pd.DataFrame:
    """Every speed (km/h) × observer gamma, each with its own design, run distributed, at
    most ``jobs`` at a time: ``orchestrator sweep``. The runs go to the participant services
    at ``connect`` (Zenoh endpoints); without it, the three services are started on loopback
    for the sweep and stopped after it. ``timeout`` (s, default 30) bounds each run's wait for a
    peer, as the CLI's ``--timeout``. One row per grid point, speed-major: the columns of
    the CLI's table (``speed_kmh``, ``gamma``, ``mean``, ``std``, ``max``, ``min``,
    ``contact_loss_percent``, ``steps_per_s``) and the rest of each run's summary.
    """
    cases = len(speeds) * (1 if gammas is None else len(gammas))
    with _progress(progress, cases, "runs") as report:
        rows = json.loads(
            _native.sweep(
                scenario,
                [float(v) for v in speeds],
                None if gammas is None else [float(g) for g in gammas],
                jobs,
                None if connect is None else list(connect),
                timeout,
                report,
            )
        )
    flat = []
    for r in rows:
        row = {"speed_kmh": r["speed_kmh"], "gamma": r["gamma"]}
        row.update(r["summary"])
        row["steps_per_s"] = r["steps_per_s"]
        flat.append(row)
    first = ["speed_kmh", "gamma", "mean", "std", "max", "min", "contact_loss_percent", "steps_per_s"]
    df = pd.DataFrame(flat)
    return df[first + [c for c in df.columns if c not in first]] if flat else df


def read_recording(path: PathLike) -> Tuple[pd.DataFrame, Dict[str, Any]]:
    """The run table of any recording (complete, cut short, or a resumed run's steps) and what
    it says about its run: ``scenario_toml``, ``design`` (the report), ``mode``,
    ``first_step``, ``resumed_from``, ``complete``, and the ``summary`` of its steps."""
    r = _native.read_recording(os.fspath(path))
    meta = {
        "scenario_toml": r["scenario_toml"],
        "design": None if r["design_json"] is None else json.loads(r["design_json"]),
        "mode": r["mode"],
        "blas_kernel": r["blas_kernel"],
        "first_step": r["first_step"],
        "resumed_from": r["resumed_from"],
        "complete": r["complete"],
        "summary": json.loads(r["summary_json"]),
    }
    return _table(r["columns"], r["first_step"]), meta


def _path(p: Optional[PathLike]) -> Optional[str]:
    return None if p is None else os.fspath(p)


def _table(columns: Dict[str, bytes], first_step: int) -> pd.DataFrame:
    data = {name: np.frombuffer(columns[name], dtype=np.float64) for name in CSV_HEADER.split(",")}
    n = len(data["t"])
    df = pd.DataFrame(data, index=pd.RangeIndex(first_step, first_step + n, name="step"))
    df.attrs["units"] = dict(UNITS)
    return df


class _progress:
    """The progress callback for a call: the caller's, a tqdm bar, or none."""

    def __init__(self, progress: Progress, total: int, unit: str):
        self.bar = None
        self.callback: Optional[Callable[[int, int], Any]] = None
        if callable(progress):
            self.callback = progress
        elif progress is None or progress is True:
            try:
                from tqdm.auto import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self.bar = tqdm(total=total, unit=unit, delay=0.0 if progress else _BAR_DELAY_S)
                self.callback = self._update

    def _update(self, done: int, total: int) -> None:
        assert self.bar is not None
        self.bar.update(done - self.bar.n)

    def __enter__(self) -> Optional[Callable[[int, int], Any]]:
        return self.callback

    def __exit__(self, *exc: Any) -> None:
        if self.bar is not None:
            self.bar.close()
