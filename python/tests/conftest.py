"""Shared fixtures: the repository, the CLI built beside this package, and runs of it."""

import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BIN_DIR = Path(os.environ.get("PAC_BIN_DIR", REPO / "target" / "release"))
ORCHESTRATOR = BIN_DIR / "orchestrator"
PAPER = REPO / "scenarios" / "paper.toml"


def cli(*args, cwd=None, timeout=300):
    """Runs `orchestrator ARGS`; its completed process (text output)."""
    return subprocess.run(
        [str(ORCHESTRATOR), *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def cli_error(*args, cwd=None):
    """The message and exit code of a failing `orchestrator ARGS` (what follows `error: `)."""
    out = cli(*args, cwd=cwd)
    assert out.returncode != 0, out.stdout
    lines = [l for l in out.stderr.splitlines() if l.startswith("error: ")]
    assert lines, out.stderr
    return lines[-1][len("error: "):], out.returncode


@pytest.fixture(scope="session", autouse=True)
def the_package_under_test():
    """The package imported is the build under test (tests/python_api.rs puts it first on
    PYTHONPATH), not an older one installed in the environment."""
    import pac_cosim

    expected = os.environ.get("PAC_COSIM_UNDER_TEST")
    if expected:
        assert Path(pac_cosim.__file__).resolve().parent == Path(expected).resolve(), pac_cosim.__file__
    assert ORCHESTRATOR.exists(), f"{ORCHESTRATOR}: build it with cargo build --release --workspace"
