"""Type stubs of the Rust half of pac_cosim (the public API is re-exported by pac_cosim)."""

import os
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

_PathLike = Union[str, "os.PathLike[str]"]
_Progress = Optional[Callable[[int, int], Any]]

__version__: str
PROTOCOL_VERSION: int
CSV_HEADER: str
CSV_UNITS: List[str]

class PacError(Exception):
    """Base of the package's errors."""

    #: What the CLI exits with for the same error (2: bad input; 1: a run that failed).
    exit_code: int
    #: "scenario", "design", "run" or "recording".
    kind: str

class ScenarioError(PacError):
    """A scenario that does not parse or validate: the file, the key and the allowed range."""

class DesignError(PacError):
    """A design refused: LMIs infeasible, the sampled loop not certified, unstable at rest."""

class RunError(PacError):
    """A run that failed while stepping, or whose participants could not start."""

class RecordingError(PacError):
    """A recording, CSV or other file that cannot be read or written."""

class Scenario:
    """A loaded and validated scenario. Immutable: ``with_`` gives a new one."""

    @staticmethod
    def load(path: _PathLike) -> "Scenario":
        """Read, parse and validate a scenario file (as ``orchestrator run FILE`` does)."""
    @staticmethod
    def from_toml(text: str, path: Optional[_PathLike] = None) -> "Scenario":
        """Parse and validate scenario text; ``path`` (default "<toml>") is what messages name
        and where the files it refers to are looked for."""
    def with_(self, overrides: Mapping[str, Any]) -> "Scenario":
        """A new scenario with dotted keys set (``{"observer.gamma": 10}``); None removes a
        key. Validated as a whole, as a file would be; refused with ScenarioError."""
    @property
    def path(self) -> Path:
        """The file the scenario was read from ("<toml>" for text)."""
    @property
    def overrides(self) -> List[Tuple[str, Any]]:
        """The overrides applied, in order."""
    @property
    def step(self) -> float:
        """Communication step h, s."""
    @property
    def steps(self) -> int:
        """Number of communication steps N (the run table has N + 1 rows)."""
    def to_toml(self) -> str:
        """The scenario as the run sees it, as TOML (what a recording stores)."""

def design(scenario: Scenario) -> Dict[str, Any]: ...
def run(
    scenario: Scenario,
    mode: str,
    record: Optional[str] = None,
    csv: Optional[str] = None,
    uncertified: bool = False,
    progress: _Progress = None,
) -> Dict[str, Any]: ...
def compare(
    scenarios: Sequence[Scenario], speeds: Optional[Sequence[float]] = None, progress: _Progress = None
) -> Tuple[str, str]: ...
def sweep(
    scenario: Scenario,
    speeds: Sequence[float],
    gammas: Optional[Sequence[float]] = None,
    jobs: int = 2,
    connect: Optional[Sequence[str]] = None,
    timeout: Optional[float] = None,
    progress: _Progress = None,
) -> str: ...
def read_recording(path: _PathLike) -> Dict[str, Any]: ...
def bin_dir() -> Path:
    """Where the participant binaries are looked up: PAC_BIN_DIR, or else the release
    directory of the checkout this package was built from."""
