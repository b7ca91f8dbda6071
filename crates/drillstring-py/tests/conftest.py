"""Shared fixtures: the `drillstring` program the Python results are compared with, and short
cases that keep the suite within seconds."""

import json
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]

# A deterministic run long enough for the 100 kN stick-slip cycle to settle over its window.
SHORT_SIMULATION = """
[simulation]
duration = "120 s"
window = "50 s"
"""

# An ensemble with a short warm-up and window: the comparison is bit for bit, not physics.
SHORT_ENSEMBLE = """
[stochastic]
warmup = "20 s"
presimulation = "2 s"
duration = "10 s"
"""


@pytest.fixture(scope="session")
def cli():
    """Runs the `drillstring` program (DRILLSTRING_BIN, or the workspace's release build) and
    returns its completed process; fails when the program is missing, since every comparison
    needs it."""
    path = pathlib.Path(os.environ.get("DRILLSTRING_BIN", REPO / "target/release/drillstring"))
    if not path.is_file():
        pytest.fail(f"{path} is missing: build it with `cargo build --release` or set DRILLSTRING_BIN")

    def run(*args, check=True):
        done = subprocess.run([str(path), *map(str, args)], capture_output=True, text=True)
        if check and done.returncode != 0:
            raise AssertionError(f"drillstring {' '.join(map(str, args))}: {done.stderr}")
        return done

    return run


@pytest.fixture
def cli_json(cli):
    """The JSON a command prints with --json."""

    def run(*args):
        return json.loads(cli(*args, "--json").stdout)

    return run
