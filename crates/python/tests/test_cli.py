"""The module and the CLI give the same pixels, bit for bit, on the reference photos
(../shared/data/faces) and the sample photo: every command, every mode of the batch, grey,
alpha, 16-bit and float photos. The CLI's outputs are written as PNG (or TIFF for floats), so
that no lossy encoding stands between the two."""

import json

import numpy as np
import pytest

import relight
from conftest import PHOTO_EXTENSIONS, REPO, need_shared, run_cli

LIGHT = REPO / "docs/examples/rembrandt.json"


def photos():
    """The reference photos (collected when the data is there; an absent folder is one test that
    skips or, under RELIGHT_REQUIRE_SHARED=1, fails)."""
    import conftest

    d = conftest.shared_dir() / "data/faces"
    found = sorted(p for p in d.glob("*") if p.suffix.lower() in PHOTO_EXTENSIONS) if d.is_dir() else []
    return found or [None]


def photo_or_skip(p):
    if p is None:
        need_shared("data/faces")
    return p


def equal_or_both_fail(relight_bin, tmp_path, photo, cli_args, python_call):
    """Runs the CLI on `photo` into a PNG and the module on its pixels; asserts the same pixels,
    or the same kind of failure (no face: exit 3 and NoFaceError)."""
    out = tmp_path / (photo.stem + "-cli.png")
    p = run_cli(relight_bin, *cli_args(photo, out), check=False)
    img = relight.read(photo)
    if p.returncode == 3:
        with pytest.raises(relight.NoFaceError):
            python_call(img)
        return None
    assert p.returncode == 0, p.stderr
    mine = python_call(img)
    cli = relight.read(out)
    assert mine.dtype == cli.dtype and mine.shape == cli.shape
    diff = np.abs(mine.astype(np.int64) - cli.astype(np.int64))
    assert diff.max() == 0, f"{photo.name}: {np.count_nonzero(diff)} samples differ, by up to {diff.max()}"
    assert not np.array_equal(mine, img), f"{photo.name}: nothing was relit"
    return mine


@pytest.mark.parametrize("photo", photos(), ids=lambda p: p.name if p else "no-data")
def test_rotate_equals_the_cli(relight_bin, relighter, tmp_path, photo):
    photo = photo_or_skip(photo)
    equal_or_both_fail(
        relight_bin, tmp_path, photo,
        lambda ph, out: ["rotate", ph, "--yaw", "35", "--pitch", "-5", "-o", out],
        lambda img: relighter.rotate(img, yaw=35, pitch=-5),
    )


@pytest.mark.parametrize("photo", photos(), ids=lambda p: p.name if p else "no-data")
def test_apply_equals_the_cli(relight_bin, relighter, tmp_path, photo):
    photo = photo_or_skip(photo)
    equal_or_both_fail(
        relight_bin, tmp_path, photo,
        lambda ph, out: ["apply", ph, LIGHT, "-o", out],
        lambda img: relighter.apply(img, LIGHT),
    )


@pytest.mark.parametrize("photo", photos(), ids=lambda p: p.name if p else "no-data")
def test_estimate_equals_the_cli(relight_bin, relighter, tmp_path, photo):
    photo = photo_or_skip(photo)
    p = run_cli(relight_bin, "estimate", photo, check=False)
    if p.returncode == 3:
        with pytest.raises(relight.NoFaceError):
            relighter.estimate(relight.read(photo))
        return
    assert p.returncode == 0, p.stderr
    cli = json.loads(p.stdout)
    mine = relighter.estimate(relight.read(photo))
    assert len(mine) == len(cli["faces"]) and all(m.faces_found == cli["faces_found"] for m in mine)
    for m, c in zip(mine, cli["faces"]):
        d = m.to_dict()
        assert set(d) == set(c)
        for k in d:
            if isinstance(c[k], (list, float)):
                assert np.array_equal(np.float32(d[k]), np.float32(c[k])), k
            else:
                assert d[k] == c[k], k


def test_edit_and_head_region_equal_the_cli(relight_bin, relighter, tmp_path):
    photo = need_shared("data/faces/obama.jpg")
    equal_or_both_fail(
        relight_bin, tmp_path, photo,
        lambda ph, out: ["edit", ph, "--rotate", "70", "--add-light", "-1,0.3,0.5:#ffd2a0:1.0", "--ambient", "-0.2",
                         "--warmth", "0.2", "--region", "head", "-o", out],
        lambda img: relighter.edit(img, rotate=70, lights=["-1,0.3,0.5:#ffd2a0:1.0"], ambient=-0.2, warmth=0.2, region="head"),
    )


def test_transfer_equals_the_cli(relight_bin, relighter, tmp_path):
    photo = need_shared("data/faces/obama.jpg")
    ref = need_shared("data/faces/biden.jpg")
    equal_or_both_fail(
        relight_bin, tmp_path, photo,
        lambda ph, out: ["transfer", ph, "--from", ref, "--keep-colour", "-o", out],
        lambda img: relighter.transfer(img, relight.read(ref), keep_colour=True),
    )


def test_one_face_of_a_group_and_repair_options_equal_the_cli(relight_bin, relighter, tmp_path, astronaut):
    photo = REPO / "data/astronaut.png"
    equal_or_both_fail(
        relight_bin, tmp_path, photo,
        lambda ph, out: ["rotate", ph, "--yaw", "-55", "--face", "0", "--repair", "on", "--albedo-bound", "off",
                         "--back", "symmetric", "-o", out],
        lambda img: relighter.rotate(img, yaw=-55, face=0, repair="on", albedo_bound=None, back="symmetric"),
    )


def test_the_light_back_equals_the_cli(relight_bin, relighter, tmp_path):
    """`back="light"` as `--back light` (a turn of the light, where the back shows)."""
    photo = REPO / "data/astronaut.png"
    equal_or_both_fail(
        relight_bin, tmp_path, photo,
        lambda ph, out: ["rotate", ph, "--yaw", "55", "--back", "light", "-o", out],
        lambda img: relighter.rotate(img, yaw=55, back="light"),
    )


def test_highlights_and_folds_options_equal_the_cli(relight_bin, relighter, tmp_path):
    """`highlights="scale"` and `folds="off"` as `--highlights scale --folds off`; and the
    defaults change the photo (so the options are not ignored)."""
    photo = need_shared("data/faces/obama2.jpg")
    equal_or_both_fail(
        relight_bin, tmp_path, photo,
        lambda ph, out: ["apply", ph, need_shared("data/hdr/pmndrs/sunset.exr"), "--highlights", "scale",
                         "--folds", "off", "-o", out],
        lambda img: relighter.apply(img, need_shared("data/hdr/pmndrs/sunset.exr"), highlights="scale", folds="off"),
    )
    img = relight.read(photo)
    plain = relighter.apply(img, need_shared("data/hdr/pmndrs/sunset.exr"))
    off = relighter.apply(img, need_shared("data/hdr/pmndrs/sunset.exr"), highlights="scale", folds="off")
    assert (plain != off).any()


def test_normals_option_equals_the_cli(relight_bin, relighter, tmp_path, astronaut):
    """`normals="refined"` as `--normals refined` (issue 15); and it changes the photo and the
    estimate (so the option is not ignored)."""
    photo = REPO / "data/astronaut.png"
    equal_or_both_fail(
        relight_bin, tmp_path, photo,
        lambda ph, out: ["rotate", ph, "--yaw", "45", "--normals", "refined", "-o", out],
        lambda img: relighter.rotate(img, yaw=45, normals="refined"),
    )
    plain = relighter.rotate(astronaut, yaw=45)
    assert (plain != relighter.rotate(astronaut, yaw=45, normals="refined")).any()
    assert not np.array_equal(relighter.estimate(astronaut, normals="refined")[0].sh, relighter.estimate(astronaut)[0].sh)


@pytest.mark.parametrize("mode", ["soft", "hard"])
def test_shadows_option_equals_the_cli(relight_bin, relighter, tmp_path, astronaut, mode):
    """`shadows="soft"|"hard"` as `--shadows soft|hard` (issue 15); and each changes the photo and
    the estimate (so the option is not ignored)."""
    photo = REPO / "data/astronaut.png"
    equal_or_both_fail(
        relight_bin, tmp_path, photo,
        lambda ph, out: ["rotate", ph, "--yaw", "-55", "--shadows", mode, "-o", out],
        lambda img: relighter.rotate(img, yaw=-55, shadows=mode),
    )
    plain = relighter.rotate(astronaut, yaw=-55)
    assert (plain != relighter.rotate(astronaut, yaw=-55, shadows=mode)).any()
    # The astronaut's light comes from 17° off the front: its shadows (hard) fall nowhere on her
    # face and leave her estimate as it is; obama2.jpg's light casts some.
    img = astronaut if mode == "soft" else relight.read(need_shared("data/faces/obama2.jpg"))
    assert not np.array_equal(relighter.estimate(img, shadows=mode)[0].sh, relighter.estimate(img)[0].sh)


def test_landmark_files_equal_the_cli(relight_bin, relighter, tmp_path):
    """Geometry from a landmark file (`relight geometry`'s) instead of the detector."""
    photo = need_shared("data/faces/takeo.ppm")
    geo = tmp_path / "geo"
    run_cli(relight_bin, "geometry", photo, "-o", geo)
    landmarks = next(geo.glob("*landmarks*.json"))
    equal_or_both_fail(
        relight_bin, tmp_path, photo,
        lambda ph, out: ["rotate", ph, "--yaw", "30", "--landmarks", landmarks, "-o", out],
        lambda img: relighter.rotate(img, yaw=30, landmarks=landmarks),
    )


def test_sixteen_bit_and_float_photos_equal_the_cli(relight_bin, relighter, tmp_path, astronaut):
    # 16-bit: the CLI reads a 16-bit file as linear (its default) or with --gamma.
    p16 = tmp_path / "a16.png"
    relight.write(p16, astronaut.astype(np.uint16) * 257)
    for cli_flags, gamma in (["--linear"], "linear"), (["--gamma", "2.2"], 2.2):
        out = tmp_path / f"o16-{gamma}.png"
        run_cli(relight_bin, "rotate", p16, "--yaw", "30", *cli_flags, "-o", out)
        mine = relighter.rotate(relight.read(p16), yaw=30, gamma=gamma)
        cli = relight.read(out)
        assert cli.dtype == np.uint16 and np.array_equal(mine, cli)
    # Float: a float TIFF is linear, as a float32 array is.
    lin = (astronaut.astype(np.float32) / 255) ** 2.2
    pf = tmp_path / "af.tiff"
    relight.write(pf, lin)
    back = relight.read(pf)
    assert back.dtype == np.float32 and np.array_equal(back, lin)
    out = tmp_path / "of.tiff"
    run_cli(relight_bin, "rotate", pf, "--yaw", "30", "-o", out)
    assert np.array_equal(relighter.rotate(lin, yaw=30), relight.read(out))


def test_augment_equals_relight_batch(relight_bin, relighter, tmp_path):
    src = tmp_path / "in" / "people"
    src.mkdir(parents=True)
    photo = need_shared("data/faces/obama2.jpg")
    (src / "obama2.jpg").symlink_to(photo)
    out = tmp_path / "out"
    run_cli(relight_bin, "batch", tmp_path / "in", "--augment", "3", "--seed", "11", "-o", out, "--quiet")
    mine = relighter.augment(relight.read(photo), 3, seed=11, name="people/obama2.jpg")
    for k, img in enumerate(mine):
        cli = relight.read(out / "people" / f"obama2-aug{k:02}.jpg")
        # The batch writes JPEG like its input: compare through the same encoder.
        relight.write(tmp_path / f"mine{k}.jpg", img, like=photo)
        assert (tmp_path / f"mine{k}.jpg").read_bytes() == (out / "people" / f"obama2-aug{k:02}.jpg").read_bytes()
        assert np.array_equal(relight.read(tmp_path / f"mine{k}.jpg"), cli)


def test_write_like_equals_the_cli_bytes(relight_bin, relighter, tmp_path):
    """read → rotate → write(like=) gives the very file `relight rotate` writes (EXIF, ICC, JPEG)."""
    photo = need_shared("data/faces/obama.jpg")
    out = tmp_path / "cli.jpg"
    run_cli(relight_bin, "rotate", photo, "--yaw", "20", "-o", out)
    mine = tmp_path / "mine.jpg"
    relight.write(mine, relighter.rotate(relight.read(photo), yaw=20), like=photo)
    assert mine.read_bytes() == out.read_bytes()


def with_orientation(jpeg: bytes, orientation: int) -> bytes:
    """A copy of a JPEG with an EXIF APP1 right after SOI saying `orientation` instead of its own
    EXIF (pixels untouched), as relight_photo::testing::with_orientation writes it."""
    import struct

    assert jpeg[:2] == b"\xff\xd8"
    tiff = b"MM\x00\x2a" + struct.pack(">I", 8) + struct.pack(">H", 1) + struct.pack(">HHI", 0x0112, 3, 1)
    tiff += struct.pack(">H", orientation) + b"\x00\x00" + struct.pack(">I", 0)
    app1 = b"Exif\x00\x00" + tiff
    out = jpeg[:2] + b"\xff\xe1" + struct.pack(">H", len(app1) + 2) + app1
    # The marker segments up to the start of scan, without the EXIF already there.
    i = 2
    while jpeg[i] == 0xFF and jpeg[i + 1] != 0xDA:
        (n,) = struct.unpack(">H", jpeg[i + 2:i + 4])
        seg = jpeg[i:i + 2 + n]
        if not (jpeg[i + 1] == 0xE1 and seg[4:10] == b"Exif\x00\x00"):
            out += seg
        i += 2 + n
    return out + jpeg[i:]


def test_exif_orientation_is_applied_as_the_cli_applies_it(relight_bin, relighter, tmp_path):
    photo = need_shared("data/faces/obama.jpg")
    turned = tmp_path / "turned.jpg"
    turned.write_bytes(with_orientation(photo.read_bytes(), 6))  # "rotate 90° clockwise to view"
    stored, upright = relight.read(photo), relight.read(turned)
    assert upright.shape == (stored.shape[1], stored.shape[0], 3)
    assert np.array_equal(upright, np.rot90(stored, k=-1))
    equal_or_both_fail(
        relight_bin, tmp_path, turned,
        lambda ph, out: ["rotate", ph, "--yaw", "30", "-o", out],
        lambda img: relighter.rotate(img, yaw=30),
    )
    # Written like the turned photo, the output is stored upright (its EXIF says orientation 1).
    out = tmp_path / "out.jpg"
    relight.write(out, relighter.rotate(upright, yaw=30), like=turned)
    assert relight.read(out).shape == upright.shape
