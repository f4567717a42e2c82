"""Every error is a Python exception of its kind with the CLI's one-line message; bad input
never crashes the interpreter, never writes a partial file, never overwrites an input."""

import numpy as np
import pytest

import relight
from conftest import REPO, cli_error, run_cli


def test_the_classes_are_catchable_by_kind():
    assert issubclass(relight.NoFaceError, relight.Error) and issubclass(relight.NoFaceError, LookupError)
    assert issubclass(relight.InputError, ValueError)
    assert issubclass(relight.LightingError, relight.InputError)
    assert issubclass(relight.FileError, OSError)
    assert issubclass(relight.OutputError, FileExistsError)
    assert issubclass(relight.ModelError, RuntimeError)


def test_no_face(relighter):
    blank = np.full((200, 300, 3), 128, np.uint8)
    for call in (
        lambda: relighter.rotate(blank, yaw=10),
        lambda: relighter.estimate(blank),
        lambda: relighter.apply(blank, REPO / "docs/examples/rembrandt.json"),
        lambda: relighter.augment(blank, 2),
    ):
        with pytest.raises(relight.NoFaceError, match="^no face found in the image$"):
            call()
    assert relighter.faces(blank) == []


def test_no_such_face(relighter, astronaut):
    with pytest.raises(relight.NoFaceError, match=r"face 3 requested but the image has 1 face\(s\)"):
        relighter.rotate(astronaut, yaw=10, face=3)


@pytest.mark.parametrize(
    "image, message",
    [
        (np.zeros((10, 10, 3), np.float64), "expected a numpy array of uint8, uint16 or float32"),
        (np.zeros((10, 10, 3), np.int32), "got int32"),
        (np.zeros((10, 10, 5), np.uint8), "got shape \\[10, 10, 5\\]"),
        (np.zeros((10,), np.uint8), "got shape \\[10\\]"),
        (np.zeros((0, 10, 3), np.uint8), "the image is empty"),
        (np.full((8, 8, 3), np.nan, np.float32), "NaN or infinite"),
        ([[1, 2], [3, 4]], "expected a numpy array"),
        (np.zeros((50_000, 1, 3), np.uint8), "image too large"),
    ],
)
def test_bad_images(relighter, image, message):
    with pytest.raises(relight.InputError, match=message):
        relighter.rotate(image, yaw=10)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(region="hair"), 'region="hair": expected one of face, head, person'),
        (dict(back="front"), 'back="front": expected one of'),
        (dict(repair="maybe"), 'repair="maybe"'),
        (dict(albedo_bound=1.5), "albedo_bound=1.5"),
        (dict(highlights="remove"), 'highlights="remove": expected "relight" or "scale"'),
        (dict(folds="soft"), 'folds="soft": expected "bound" or "off"'),
        (dict(normals="smooth"), 'normals="smooth": expected "refined" or "mesh"'),
        (dict(shadows="on"), 'shadows="on": expected one of off, soft, hard'),
        (dict(gamma=0.0), "gamma 0 is not between 0.1 and 10"),
        (dict(gamma="rec709"), 'gamma="rec709"'),
        (dict(yaw=float("nan")), "rotation angles must be finite"),
        (dict(landmarks="/nonexistent/l.json"), "landmarks /nonexistent/l.json"),
    ],
)
def test_bad_options(relighter, astronaut, kwargs, message):
    with pytest.raises(relight.InputError, match=message):
        relighter.rotate(astronaut, **kwargs)


def test_bad_edits(relighter, astronaut):
    with pytest.raises(relight.InputError, match="DIR:COLOR:INTENSITY"):
        relighter.edit(astronaut, lights=["nonsense"])
    with pytest.raises(relight.InputError, match="not all zero"):
        relighter.edit(astronaut, lights=[((0, 0, 0), "white", 1)])
    with pytest.raises(relight.InputError, match="COLOR must be"):
        relighter.edit(astronaut, lights=[((0, 0, 1), "mauve", 1)])
    with pytest.raises(relight.InputError, match="ambient must be a finite number"):
        relighter.edit(astronaut, ambient=float("inf"))
    with pytest.raises(relight.InputError, match="expected 1 to 10000 variants"):
        relighter.augment(astronaut, 0)


def test_bad_lightings(relighter, astronaut, tmp_path):
    with pytest.raises(relight.LightingError, match="No such file"):
        relight.Lighting(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"version": 1, "sh": [[1, 2]]}')
    with pytest.raises(relight.LightingError, match="bad.json"):
        relighter.apply(astronaut, bad)
    with pytest.raises(relight.LightingError, match="lighting dict"):
        relight.Lighting({"version": 7})
    with pytest.raises(relight.InputError, match="expected shape \\(9, 3\\)"):
        relight.Lighting(np.zeros((9, 4)))
    with pytest.raises(relight.InputError, match="NaN or infinite"):
        relight.Lighting(np.full((9, 3), np.inf))
    with pytest.raises(relight.InputError, match="a lighting is"):
        relight.Lighting(3.5)


def test_read_errors_match_the_cli(relight_bin, tmp_path):
    missing = tmp_path / "missing.jpg"
    code, line = cli_error(relight_bin, "estimate", missing)
    with pytest.raises(relight.FileError) as e:
        relight.read(missing)
    assert str(e.value) == line and code == 1
    junk = tmp_path / "junk.jpg"
    junk.write_bytes(b"\xff\xd8\xff\xe0 this is not a jpeg")
    code, line = cli_error(relight_bin, "estimate", junk)
    with pytest.raises(relight.InputError) as e:
        relight.read(junk)
    assert str(e.value) == line
    truncated = tmp_path / "truncated.jpg"
    whole = (REPO / "crates/python/tests/data/face.jpg") if (REPO / "crates/python/tests/data/face.jpg").exists() else None
    if whole is None:
        src = tmp_path / "a.jpg"
        relight.write(src, relight.read(REPO / "data/astronaut.png"))
        whole = src
    truncated.write_bytes(whole.read_bytes()[:5000])
    code, line = cli_error(relight_bin, "estimate", truncated)
    with pytest.raises(relight.InputError) as e:
        relight.read(truncated)
    assert str(e.value) == line


def test_no_face_message_matches_the_cli(relight_bin, tmp_path):
    blank = np.full((120, 160, 3), 90, np.uint8)
    path = tmp_path / "blank.png"
    relight.write(path, blank)
    code, line = cli_error(relight_bin, "rotate", path, "--yaw", "10", "-o", tmp_path / "o.png")
    assert code == 3
    with pytest.raises(relight.NoFaceError) as e:
        relight.rotate(blank, yaw=10)
    assert line == f"no face found in {path}" and str(e.value) == "no face found in the image"


def test_write_refuses_to_overwrite(tmp_path, astronaut):
    out = tmp_path / "o.png"
    relight.write(out, astronaut)
    before = out.read_bytes()
    with pytest.raises(relight.OutputError, match=r"file exists \(pass force=True to overwrite\)"):
        relight.write(out, astronaut[::-1])
    assert out.read_bytes() == before
    relight.write(out, astronaut[::-1], force=True)
    assert np.array_equal(relight.read(out), astronaut[::-1])
    with pytest.raises(relight.OutputError, match="refusing to overwrite an input file"):
        relight.write(out, astronaut, like=out, force=True)
    with pytest.raises(relight.InputError, match="unknown output extension"):
        relight.write(tmp_path / "o.xyz", astronaut)
    with pytest.raises(relight.InputError, match="quality=0"):
        relight.write(tmp_path / "q.jpg", astronaut, quality=0)
    # Nothing partial is left behind by the failures.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.png"]


def test_write_into_a_missing_folder(tmp_path, astronaut):
    with pytest.raises(relight.FileError):
        relight.write(tmp_path / "no" / "such" / "o.png", astronaut)
