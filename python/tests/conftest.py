"""Shared helpers: the `ecodrive` binary the parity tests compare against."""

import os
import pathlib
import shutil

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def ecodrive_bin() -> str:
    """`$ECODRIVE_BIN` (`make python-test` sets it, having built it), else the workspace's
    target/{debug,release}/ecodrive or one on PATH; skipped only when none exists and
    `$ECODRIVE_BIN` is unset."""
    given = os.environ.get("ECODRIVE_BIN")
    if given:
        if not os.access(given, os.X_OK):
            pytest.fail(f"ECODRIVE_BIN={given} is not an executable")
        return given
    for p in (ROOT / "target" / "release" / "ecodrive", ROOT / "target" / "debug" / "ecodrive"):
        if os.access(p, os.X_OK):
            return str(p)
    found = shutil.which("ecodrive")
    if found is None:
        pytest.skip("no ecodrive binary: `cargo build -p ecodrive-trainer` (make python-test does)")
    return found
