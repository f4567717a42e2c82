"""Every function of the module on the sample photo (data/astronaut.png, committed): shapes,
dtypes, what changes and what must not, the keyword options, lightings, threads and the GIL."""

import json
import threading
import time

import numpy as np
import pytest

import relight
from conftest import REPO


def face_box(est):
    x, y, w, h = (int(round(v)) for v in est.bbox)
    return slice(y, y + h), slice(x, x + w)


def test_read_gives_the_upright_pixels(astronaut):
    assert astronaut.dtype == np.uint8 and astronaut.shape == (512, 512, 3)
    assert astronaut.flags.c_contiguous


def test_faces(relighter, astronaut):
    faces = relighter.faces(astronaut)
    assert len(faces) == 1
    f = faces[0]
    assert f.index == 0 and 0.5 < f.score <= 1.0
    assert f.landmarks.shape == (468, 3) and f.landmarks.dtype == np.float32
    x, y, w, h = f.bbox
    # The landmarks lie around the box they were found in.
    lx, ly = f.landmarks[:, 0], f.landmarks[:, 1]
    assert x - 0.2 * w < lx.mean() < x + 1.2 * w and y - 0.2 * h < ly.mean() < y + 1.2 * h
    assert "Face(index=0" in repr(f)


def test_estimate(relighter, astronaut):
    (e,) = relighter.estimate(astronaut)
    assert e.sh.shape == (9, 3) and e.sh.dtype == np.float32
    assert e.faces_found == 1 and e.back == "dark" and e.pixels > 1000
    assert np.all(e.sh[0] > 0), "a lit face has positive DC light"
    assert abs(np.linalg.norm(e.light_direction) - 1) < 1e-4
    d = e.to_dict()
    assert set(d) == {"index", "bbox", "score", "sh", "pixels", "residual", "light_direction", "back", "outlier_share"}
    assert np.array_equal(np.float32(d["sh"]), e.sh)
    assert np.array_equal(e.lighting.sh, e.sh)
    (n,) = relighter.estimate(astronaut, back="none")
    assert n.back == "none"


def test_rotate_changes_only_the_face(relighter, astronaut):
    out = relighter.rotate(astronaut, yaw=40)
    assert out.dtype == astronaut.dtype and out.shape == astronaut.shape
    changed = np.any(out != astronaut, axis=2)
    assert changed.mean() > 0.01
    (e,) = relighter.estimate(astronaut)
    ys, xs = np.nonzero(changed)
    x, y, w, h = e.bbox
    # Every changed pixel is near the face (the face's window), none in the far corners.
    assert xs.min() > x - w and xs.max() < x + 2 * w and ys.min() > y - h and ys.max() < y + 2 * h
    assert not changed[:50, :50].any() and not changed[-50:, -50:].any()
    # The input is not modified.
    assert np.array_equal(astronaut, relight.read(REPO / "data/astronaut.png"))


def test_rotate_by_zero_is_nearly_the_photo(relighter, astronaut):
    out = relighter.rotate(astronaut, yaw=0, repair="off", albedo_bound=None)
    assert np.abs(out.astype(int) - astronaut.astype(int)).max() <= 1


def test_region_head_is_the_default_and_relights_more(relighter, astronaut):
    face = np.any(relighter.rotate(astronaut, yaw=50, region="face") != astronaut, axis=2).sum()
    head = relighter.rotate(astronaut, yaw=50, region="head")
    assert np.any(head != astronaut, axis=2).sum() > 1.3 * face
    assert np.array_equal(relighter.rotate(astronaut, yaw=50), head)


def test_apply_with_every_kind_of_lighting(relighter, astronaut, tmp_path):
    path = REPO / "docs/examples/rembrandt.json"
    as_dict = json.loads(path.read_text())
    a = relighter.apply(astronaut, path)
    b = relighter.apply(astronaut, as_dict)
    lit = relight.Lighting(path)
    c = relighter.apply(astronaut, lit)
    d = relighter.apply(astronaut, lit.sh)
    for other in (b, c, d):
        assert np.array_equal(a, other)
    assert not np.array_equal(a, astronaut)
    brighter = relighter.apply(astronaut, path, intensity=3.0)
    assert brighter.astype(float).sum() > relighter.apply(astronaut, path, intensity=1.0).astype(float).sum()


def test_lighting(tmp_path):
    lit = relight.Lighting(REPO / "docs/examples/rembrandt.json")
    assert lit.sh.shape == (9, 3)
    s = lit.summary
    assert set(s) >= {"direction", "color", "mean", "ambient", "concentration", "min_radiance"}
    # The key light comes from the left (x < 0) and above (y > 0).
    assert s["direction"][0] < 0 < s["direction"][1]
    turned = lit.rotated(yaw=90)
    assert turned.summary["direction"][2] < s["direction"][2] or turned.summary["direction"][0] > s["direction"][0]
    assert np.allclose(lit.scaled(2.0).sh, 2 * lit.sh)
    assert np.allclose(lit.scaled((1, 0, 0)).sh[:, 1], 0)
    out = tmp_path / "l.json"
    lit.save(out)
    assert relight.Lighting(out) == lit
    assert json.loads(lit.to_json())["version"] == 1
    with pytest.raises(relight.OutputError):
        lit.save(out)
    lit.save(out, force=True)
    assert relight.Lighting(lit) == lit


def test_lighting_from_hdr_turns_with_yaw():
    from conftest import need_shared

    exr = sorted(need_shared("data/hdr/pmndrs").glob("*.exr"))[0]
    a = relight.Lighting(exr)
    b = relight.Lighting(exr, yaw=90)
    assert np.allclose(a.sh[0], b.sh[0], rtol=1e-3), "a turn keeps the DC term"
    assert not np.allclose(a.sh, b.sh)
    assert np.allclose(relight.Lighting(exr, intensity=2).sh, 2 * a.sh, rtol=1e-5)


def test_transfer(relighter, astronaut):
    turned = relighter.rotate(astronaut, yaw=60)
    out = relighter.transfer(astronaut, turned)
    assert out.shape == astronaut.shape and not np.array_equal(out, astronaut)
    kept = relighter.transfer(astronaut, turned, keep_colour=True, keep_brightness=True)
    assert not np.array_equal(kept, out)


def test_edit_lights_in_every_form(relighter, astronaut):
    a = relighter.edit(astronaut, lights=["-1,0.3,0.5:#ffd2a0:1.0"], ambient=-0.1, warmth=0.3, rotate=(20, 5))
    b = relighter.edit(astronaut, lights=[((-1, 0.3, 0.5), "#ffd2a0", 1.0)], ambient=-0.1, warmth=0.3, rotate=[20, 5, 0])
    c = relighter.edit(
        astronaut, lights=[{"direction": [-2, 0.6, 1], "color": "#ffd2a0", "intensity": 1.0}], ambient=-0.1, warmth=0.3, rotate=(20, 5)
    )
    assert np.array_equal(a, b) and np.array_equal(a, c)
    left = relighter.edit(astronaut, lights=[((-1, 0, 0.3), (1, 1, 1), 1.5)])
    right = relighter.edit(astronaut, lights=[((1, 0, 0.3), "white", 1.5)])
    (e,) = relighter.estimate(astronaut)
    ys, xs = face_box(e)
    face_l, face_r = left[ys, xs].astype(float), right[ys, xs].astype(float)
    half = face_l.shape[1] // 2
    # A light from the image's left brightens the face's left half more than a light from the right.
    assert face_l[:, :half].mean() - face_r[:, :half].mean() > face_l[:, half:].mean() - face_r[:, half:].mean()


def test_relight_to_exact_coefficients(relighter, astronaut):
    (e,) = relighter.estimate(astronaut)
    same = relighter.relight(astronaut, e.sh, repair="off", albedo_bound=None)
    assert np.abs(same.astype(int) - astronaut.astype(int)).max() <= 1
    darker = relighter.relight(astronaut, e.sh * 0.5)
    ys, xs = face_box(e)
    assert darker[ys, xs].mean() < astronaut[ys, xs].mean() - 10
    as_list = relighter.relight(astronaut, [relight.Lighting(e.sh * 0.5)])
    assert np.array_equal(as_list, darker)
    out, rep = relighter.relight(astronaut, e.sh * 0.5, report=True)
    assert np.array_equal(out, darker)
    assert rep["faces"] == 1 and rep["indices"] == [0] and len(rep["repair_share"]) == 1
    assert np.allclose(np.float32(rep["targets"][0]), e.sh * 0.5)
    assert np.array_equal(np.float32(rep["coefficients"][0]), e.sh)


def test_augment_is_reproducible(relighter, astronaut):
    a = relighter.augment(astronaut, 3, seed=7, name="x/astronaut.png")
    b = relighter.augment(astronaut, 3, seed=7, name="x/astronaut.png")
    c = relighter.augment(astronaut, 3, seed=8, name="x/astronaut.png")
    assert len(a) == 3 and all(x.shape == astronaut.shape for x in a)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not any(np.array_equal(x, y) for x, y in zip(a, c))
    assert not np.array_equal(a[0], a[1])
    imgs, rep = relighter.augment(astronaut, 2, seed=7, name="x/astronaut.png", report=True)
    assert np.array_equal(imgs[1], a[1]) and rep["faces"] == 1


def test_sphere():
    lit = relight.Lighting(REPO / "docs/examples/rembrandt.json")
    s = relight.sphere(lit, 64)
    assert s.shape == (64, 64, 3) and s.dtype == np.uint8
    # Lit from the upper left: the upper-left quadrant of the disc is the brighter.
    assert s[16:28, 16:28].mean() > s[36:48, 36:48].mean()
    assert relight.sphere(lit, 32, latlong=True).shape == (32, 64, 3)


@pytest.mark.parametrize("layout", ["grey", "grey1", "grey+alpha", "rgb", "rgba"])
@pytest.mark.parametrize("dtype", ["uint8", "uint16", "float32"])
def test_dtype_and_layout_round_trips(relighter, astronaut, layout, dtype):
    rgb = astronaut
    if dtype == "uint16":
        img = rgb.astype(np.uint16) * 257
    elif dtype == "float32":
        lin = rgb.astype(np.float32) / 255
        img = np.where(lin <= 0.04045, lin / 12.92, ((lin + 0.055) / 1.055) ** 2.4).astype(np.float32)
    else:
        img = rgb.copy()
    grey = img.mean(axis=2).astype(img.dtype)
    alpha = np.full(img.shape[:2], np.iinfo(img.dtype).max if img.dtype != np.float32 else 1.0, img.dtype)
    alpha[:40] = alpha[:40] // 2 if img.dtype != np.float32 else 0.5
    made = {
        "grey": grey,
        "grey1": grey[:, :, None],
        "grey+alpha": np.dstack([grey, alpha]),
        "rgb": img,
        "rgba": np.dstack([img, alpha]),
    }[layout]
    if dtype == "float32" and layout == "grey+alpha":
        with pytest.raises(relight.InputError, match="1, 3 or 4 channels"):
            relighter.rotate(made, yaw=30)
        return
    out = relighter.rotate(made, yaw=30)
    assert out.dtype == made.dtype and out.shape == made.shape
    assert not np.array_equal(out, made)
    if layout in ("grey+alpha", "rgba"):
        assert np.array_equal(out[..., -1], made[..., -1]), "alpha comes back unchanged"
    # Away from the face nothing changes.
    assert np.array_equal(out[:60, :60], made[:60, :60])


def test_uint16_and_uint8_agree(relighter, astronaut):
    a8 = relighter.rotate(astronaut, yaw=30).astype(np.float64) / 255
    a16 = relighter.rotate(astronaut.astype(np.uint16) * 257, yaw=30).astype(np.float64) / 65535
    assert np.abs(a8 - a16).max() < 3 / 255


def test_gamma_options(relighter, astronaut):
    srgb = relighter.rotate(astronaut, yaw=30)
    assert np.array_equal(srgb, relighter.rotate(astronaut, yaw=30, gamma="srgb"))
    g22 = relighter.rotate(astronaut, yaw=30, gamma=2.2)
    lin = relighter.rotate(astronaut, yaw=30, gamma="linear")
    assert not np.array_equal(srgb, g22) and not np.array_equal(srgb, lin)


def test_non_contiguous_arrays(relighter, astronaut):
    flipped = astronaut[:, ::-1]
    assert not flipped.flags.c_contiguous
    out = relighter.rotate(flipped, yaw=30)
    assert np.array_equal(out, relighter.rotate(np.ascontiguousarray(flipped), yaw=30))


def test_module_functions_share_one_relighter(astronaut):
    assert np.array_equal(relight.rotate(astronaut, yaw=25), relight.Relighter().rotate(astronaut, yaw=25))
    assert len(relight.faces(astronaut)) == 1


def test_quick_loading_gives_the_same_results(astronaut):
    assert np.array_equal(relight.Relighter(quick=True).rotate(astronaut, yaw=25), relight.Relighter().rotate(astronaut, yaw=25))


def test_threads_share_one_relighter(relighter, astronaut):
    images = [astronaut, astronaut[:, ::-1].copy(), (astronaut * 0.8).astype(np.uint8)]
    yaws = [20, -30, 45, 10, -15, 35]
    expected = [relighter.rotate(images[i % 3], yaw=y) for i, y in enumerate(yaws)]
    results = [None] * len(yaws)
    errors = []

    def work(i, y):
        try:
            results[i] = relighter.rotate(images[i % 3], yaw=y)
        except Exception as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(i, y)) for i, y in enumerate(yaws)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert all(np.array_equal(r, e) for r, e in zip(results, expected))


def test_methods_release_the_gil(relighter, astronaut):
    relighter.load_models()
    done = threading.Event()

    def work():
        for _ in range(3):
            relighter.rotate(astronaut, yaw=30, region="head")
        done.set()

    t = threading.Thread(target=work)
    t.start()
    time.sleep(0.01)
    spins = 0
    while not done.is_set():
        spins += 1  # runs only while the worker does not hold the GIL
    t.join()
    # Held throughout, the GIL would let this loop run only at the worker's few switch points.
    assert spins > 100_000, spins


def test_transfer_from_an_estimate_equals_from_the_photo(relighter, astronaut):
    turned = relighter.rotate(astronaut, yaw=60)
    (ref,) = relighter.estimate(turned, back="none")
    a = relighter.transfer(astronaut, turned, keep_colour=True)
    b = relighter.transfer(astronaut, ref, keep_colour=True)
    c = relighter.transfer(astronaut, ref.lighting, keep_colour=True)
    assert np.array_equal(a, b) and np.array_equal(a, c)


def test_lightings_pickle():
    import pickle

    lit = relight.Lighting(REPO / "docs/examples/rembrandt.json")
    assert pickle.loads(pickle.dumps(lit)) == lit
    e = relight.NoFaceError("no face found in x")
    assert str(pickle.loads(pickle.dumps(e))) == "no face found in x"
