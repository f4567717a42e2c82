"""The Ray Data example (examples/python/ray_batch.py) against `relight batch`.

Runs the example as a program over the reference photos (``<shared>/data/faces``, where
``<shared>`` is ``$RELIGHT_SHARED`` or the folder ``shared`` beside the repository) with two
CPUs, and checks with its ``--compare-cli`` that every output equals the CLI's byte for byte, that
its report has batch's keys and one line per photo, that the same photos fail, and that a second
run with ``--skip-existing`` rewrites nothing. Needs ``ray[data]`` and a ``relight`` binary
(``$RELIGHT_BIN``, else ``target/release/relight``, else ``target/debug/relight``).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

try:
    import pyarrow  # noqa: F401
    import ray.data  # noqa: F401
except ImportError as e:  # the test extras install them: pip install './crates/python[test,ray]'
    if os.environ.get("RELIGHT_REQUIRE_SHARED") == "1":
        raise
    pytest.skip(f"needs ray[data]: {e}", allow_module_level=True)

from conftest import PHOTO_EXTENSIONS, need_shared  # noqa: E402

REPO = Path(__file__).resolve().parents[3]
EXAMPLE = REPO / "examples" / "python" / "ray_batch.py"
LIGHT = REPO / "docs" / "examples" / "rembrandt.json"
KEYS = ["input", "outputs", "faces", "coefficients", "repair_share", "time_ms", "skipped", "error"]
# Ray starts in a few seconds; the debug CLI is the slow part.
TIMEOUT = 300


@pytest.fixture(scope="module")
def faces():
    return need_shared("data", "faces")


def photos_in(folder):
    return sorted(
        p for p in Path(folder).rglob("*") if p.is_file() and p.suffix.lower() in PHOTO_EXTENSIONS
    )


def run_example(*args):
    cmd = [sys.executable, str(EXAMPLE), "--num-cpus", "2", *map(str, args)]
    proc = subprocess.run(
        cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=TIMEOUT
    )
    return proc


def read_report(path):
    lines = [line for line in Path(path).read_text().splitlines() if line.strip()]
    return [json.loads(line) for line in lines]


def check_report(rows, n_photos):
    assert len(rows) == n_photos, f"{len(rows)} report lines for {n_photos} photos"
    assert len({r["input"] for r in rows}) == n_photos
    for r in rows:
        assert list(r) == KEYS, r
        if r["error"] is None:
            assert not r["skipped"]
            assert r["faces"] >= 1 and len(r["coefficients"]) == r["faces"]
            assert all(len(c) == 9 and all(len(rgb) == 3 for rgb in c) for c in r["coefficients"])
            assert len(r["repair_share"]) == r["faces"] and r["outputs"]
        else:
            assert isinstance(r["error"], str) and r["error"]
            assert r["faces"] == 0 and r["outputs"] == []


def failed(rows):
    return {r["input"] for r in rows if r["error"] is not None}


def assert_compared(proc):
    out = proc.stdout + proc.stderr
    assert "RESULT: MATCH" in proc.stdout, out
    assert "MISMATCH" not in proc.stdout, out


def tree_mtimes(folder):
    return {
        p: p.stat().st_mtime_ns
        for p in Path(folder).rglob("*")
        if p.is_file() and p.name != "report.jsonl"
    }


@pytest.fixture(scope="module")
def failing(tmp_path_factory):
    """Two photos that fail, given beside the folder: one without a face, one that does not
    decode (the reference photos all have a face)."""
    d = tmp_path_factory.mktemp("failing")
    (d / "blank.ppm").write_bytes(b"P6\n64 64\n255\n" + bytes([128]) * (64 * 64 * 3))
    (d / "broken.jpg").write_bytes(b"not a jpeg")
    return [d / "blank.ppm", d / "broken.jpg"]


@pytest.fixture(scope="module")
def light_run(faces, failing, relight_bin, tmp_path_factory):
    """One --light run of the whole folder (and the failing photos), compared with the CLI,
    used by two tests."""
    out = tmp_path_factory.mktemp("ray") / "relit"
    proc = run_example(faces, *failing, "--light", LIGHT, "-o", out, "--compare-cli", relight_bin)
    return out, proc


def test_light_matches_the_cli(faces, failing, light_run):
    out, proc = light_run
    rows = read_report(out / "report.jsonl")
    cli_rows = read_report(Path(str(out) + ".cli") / "report.jsonl")
    n = len(photos_in(faces)) + len(failing)
    check_report(rows, n)
    check_report(cli_rows, n)
    assert_compared(proc)
    # The photos the CLI fails on (no face, not decodable) fail here too, with an error.
    assert failed(rows) == failed(cli_rows) >= {str(p) for p in failing}
    # ... with the CLI's words.
    cli_errors = {r["input"]: r["error"] for r in cli_rows}
    for r in rows:
        assert r["error"] == cli_errors[r["input"]]
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert {r["input"] for r in rows} == {r["input"] for r in cli_rows}
    # Every output is the CLI's, named as the CLI names it.
    cli_files = sorted(p.relative_to(str(out) + ".cli") for p in tree_mtimes(str(out) + ".cli"))
    ray_files = sorted(p.relative_to(out) for p in tree_mtimes(out))
    assert cli_files == ray_files
    assert len(ray_files) == n - len(failed(rows)) > 0
    for rel in ray_files:
        assert (out / rel).read_bytes() == (Path(str(out) + ".cli") / rel).read_bytes(), rel
    # Outputs mirror the photos' paths under the folder.
    for r in rows:
        if r["error"] is None:
            assert [Path(o).relative_to(out) for o in r["outputs"]] == [
                Path(r["input"]).relative_to(faces)
            ]


def test_skip_existing_rewrites_nothing(faces, failing, light_run):
    out, first = light_run
    assert first.returncode == 1, first.stdout + first.stderr
    before = tree_mtimes(out)
    assert before
    n_lines = len(read_report(out / "report.jsonl"))
    proc = run_example(faces, *failing, "--light", LIGHT, "-o", out, "--skip-existing")
    rows = read_report(out / "report.jsonl")[n_lines:]
    photos = photos_in(faces) + failing
    failed_before = failed(read_report(out / "report.jsonl")[:n_lines])
    # Photos with outputs are skipped; those that failed have none and are tried (and fail) again.
    assert len(rows) == len(photos)
    for r in rows:
        assert list(r) == KEYS
        if r["input"] in failed_before:
            assert r["error"] is not None and not r["skipped"]
        else:
            assert r["skipped"] and r["error"] is None and r["outputs"], r
    assert tree_mtimes(out) == before
    assert proc.returncode == (1 if failed_before else 0), proc.stdout + proc.stderr


def test_yaw_matches_the_cli(faces, failing, relight_bin, tmp_path):
    # A manifest of a few photos and one that fails, by paths with `..`: batch mirrors those
    # as their file names.
    photos = photos_in(faces)
    manifest = tmp_path / "lists" / "photos.txt"
    manifest.parent.mkdir()
    chosen = photos[:3] + failing[:1]
    lines = ["# a few reference photos", ""] + [
        os.path.relpath(p, manifest.parent) + "  # by a relative path" for p in chosen
    ]
    manifest.write_text("\n".join(lines) + "\n")
    out = tmp_path / "turned"
    proc = run_example("--manifest", manifest, "--yaw", "-25", "-o", out, "--compare-cli",
                       relight_bin)
    assert_compared(proc)
    rows = read_report(out / "report.jsonl")
    cli_rows = read_report(Path(str(out) + ".cli") / "report.jsonl")
    check_report(rows, len(chosen))
    assert failed(rows) == failed(cli_rows) == {r["input"] for r in rows if "blank" in r["input"]}
    assert proc.returncode == 1, proc.stdout + proc.stderr
    for r in rows:
        if r["error"] is None:
            assert r["outputs"] == [str(out / Path(r["input"]).name)]
