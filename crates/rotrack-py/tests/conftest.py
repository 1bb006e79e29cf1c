"""Shared fixtures: the repository, the shared test data and the `rotrack` CLI binary.

Tests whose data or binary is missing are skipped with a `SKIP: <reason>` message (shown by
`pytest -rs`, which scripts/test-python.sh passes).
"""

import os
import pathlib
import shutil

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]


@pytest.fixture(scope="session")
def repo() -> pathlib.Path:
    return REPO


@pytest.fixture(scope="session")
def shared() -> pathlib.Path:
    root = pathlib.Path(os.environ.get("ROTRACK_SHARED", REPO.parent / "shared"))
    if not (root / "testdata" / "mot15").is_dir():
        reason = f"shared test data not found at {root} (set ROTRACK_SHARED)"
        if os.environ.get("ROTRACK_REQUIRE_SHARED") == "1":
            pytest.fail(f"{reason} (ROTRACK_REQUIRE_SHARED=1: missing shared data is a failure)")
        pytest.skip(f"SKIP: {reason}")
    return root


@pytest.fixture(scope="session")
def mot15(shared) -> pathlib.Path:
    return shared / "testdata" / "mot15"


@pytest.fixture(scope="session")
def cli() -> str:
    """The `rotrack` binary: $ROTRACK_CLI, else target/debug or target/release of this checkout."""
    env = os.environ.get("ROTRACK_CLI")
    candidates = [env] if env else [
        str(REPO / "target" / "debug" / "rotrack"),
        str(REPO / "target" / "release" / "rotrack"),
    ]
    for c in candidates:
        if c and os.access(c, os.X_OK):
            return c
    found = shutil.which("rotrack")
    if found:
        return found
    pytest.skip(
        "SKIP: no rotrack CLI binary (cargo build -p rotrack-cli, or set ROTRACK_CLI)"
    )
