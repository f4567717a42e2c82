"""Fixtures of the Python tests: the repository, the reference data (../shared, or
$RELIGHT_SHARED; with RELIGHT_REQUIRE_SHARED=1 its absence fails instead of skipping, as in the
Rust tests), the CLI binary to compare with, and one shared Relighter."""

import os
import pathlib
import subprocess

import pytest

import relight

REPO = pathlib.Path(__file__).resolve().parents[3]
# The extensions `relight batch` picks up in folders (crates/cli/src/cmd/batch.rs).
PHOTO_EXTENSIONS = {".jpg", ".jpeg", ".png", ".webp", ".tif", ".tiff", ".pnm", ".pgm", ".ppm", ".pbm", ".gif"}


def shared_dir():
    return pathlib.Path(os.environ.get("RELIGHT_SHARED", REPO.parent / "shared"))


def need_shared(*parts):
    """A path in the reference data; skips (or fails under RELIGHT_REQUIRE_SHARED=1) without it."""
    p = shared_dir().joinpath(*parts)
    if not p.exists():
        msg = f"needs the reference data: {p} (../shared beside the repository, or $RELIGHT_SHARED)"
        if os.environ.get("RELIGHT_REQUIRE_SHARED") == "1":
            pytest.fail(msg)
        pytest.skip(msg)
    return p


@pytest.fixture(scope="session")
def repo():
    return REPO


@pytest.fixture(scope="session")
def relight_bin():
    """The CLI whose outputs the module must equal: $RELIGHT_BIN, else target/release or target/debug."""
    env = os.environ.get("RELIGHT_BIN")
    candidates = [pathlib.Path(env)] if env else [REPO / "target/release/relight", REPO / "target/debug/relight"]
    for c in candidates:
        if c.is_file():
            return c
    pytest.fail(f"no relight binary at {', '.join(map(str, candidates))}: build it (cargo build -p relight-cli) or set RELIGHT_BIN")


@pytest.fixture(scope="session")
def relighter():
    return relight.Relighter()


@pytest.fixture(scope="session")
def astronaut():
    return relight.read(REPO / "data/astronaut.png")


def run_cli(relight_bin, *args, check=True):
    """Runs the CLI; returns the completed process (stderr as text)."""
    p = subprocess.run([str(relight_bin), *map(str, args)], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"relight {' '.join(map(str, args))} failed ({p.returncode}): {p.stderr}")
    return p


def cli_error(relight_bin, *args):
    """The one-line message the CLI prints for a failing command, without `relight: `."""
    p = run_cli(relight_bin, *args, check=False)
    assert p.returncode != 0, f"relight {args} succeeded"
    lines = [l for l in p.stderr.splitlines() if l.startswith("relight: ")]
    assert lines, p.stderr
    return p.returncode, lines[-1][len("relight: "):]
