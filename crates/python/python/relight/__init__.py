"""relight: relight the faces in photographs.

From a single photo relight finds every face, fits a 468-point 3D face mesh to it, estimates the
face's radiance environment map (9 spherical-harmonic coefficients per colour channel, solved by
robust least squares from the face pixels and their normals) and re-renders the face under new
light with the ratio image ``I'(p) = I(p) * E'(n_p) / E(n_p)`` (Wen, Liu & Huang, *Face Relighting
with Radiance Environment Maps*). This is the Rust library behind the ``relight`` command line,
with numpy arrays in and out::

    import relight
    img = relight.read("portrait.jpg")            # uint8 H×W×3, upright (EXIF applied)
    r = relight.Relighter()                       # loads the face models once; share it
    print(r.estimate(img)[0].light_direction)
    out = r.rotate(img, yaw=30)                   # the same dtype and shape as img
    relight.write("portrait-yaw30.jpg", out, like="portrait.jpg")

Images are H×W (grey), H×W×2 (grey + alpha), H×W×3 (RGB) or H×W×4 (RGBA) arrays of ``uint8`` or
``uint16`` (sRGB unless ``gamma=`` says otherwise: a number for a pure power law, ``"srgb"`` or
``"linear"``) or ``float32`` (linear, 1.0 = white), and come back in the dtype and layout they
came in. Only the faces change: every pixel outside them is returned as it was.

Every method takes the CLI's options as keywords: ``face=`` (one face, 0 = the largest; default
all), ``region=`` (``"head"``, the default, ``"face"`` or ``"person"``), ``back=`` (``"dark"``, ``"auto"``,
``"symmetric"``, ``"none"``: the paper's §6 assumption about the light behind the face; ``"light"``: the
back one distant light with ambient gives),
``repair=`` (``"auto"``, ``"on"``, ``"off"``: the §5.1 repair), ``albedo_bound=`` (a quantile, or
None for off), ``gamma=`` and ``landmarks=`` (a landmark file instead of the detector). With
``report=True`` a relighting method returns ``(image, report)``: a dict with ``faces`` (how many
were relit), ``faces_found``, ``indices``, ``coefficients`` (each face's estimated 9×3 map, as
nested lists), ``targets`` (its new map) and ``repair_share`` (the share of its skin the §5.1
repair re-synthesized) — the fields of a ``relight batch`` report line.

Lightings (:class:`Lighting`) are 9×3 coefficients in one convention: real spherical harmonics
l ≤ 2 with Ramamoorthi & Hanrahan's constants, ordered (0,0), (1,−1), (1,0), (1,1), (2,−2),
(2,−1), (2,0), (2,1), (2,2); camera frame x to the image's right, y up, z toward the viewer;
linear intensity, 1.0 = the photo's white.

:meth:`Relighter.augment` draws its lightings as ``relight batch --augment`` does: with
environments given, half of the variants use one of them turned by a yaw drawn uniformly in
[0, 360)°; the others a key light from azimuth U(−80, 80)° and elevation U(−15, 60)°, a disc of
radius U(5, 40)° with colour temperature U(2700, 7500) K, a fill light from the other side at
U(0, 0.5) of the key and ambient U(0.05, 0.35) of the key; every variant keeps the face's mean
brightness times a gain exp(U(−0.35, 0.35)). A variant depends only on the seed, the name and
the variant number.

The module-level functions (:func:`rotate`, :func:`estimate`, ...) use one shared
:class:`Relighter`, created on first use.
"""

import threading as _threading

from ._errors import (
    Error,
    FileError,
    InputError,
    LightingError,
    ModelError,
    NoFaceError,
    OutputError,
)
from ._native import (
    Face,
    FaceEstimate,
    Lighting,
    Relighter,
    __version__,
    read,
    sphere,
    write,
)

__all__ = [
    "Error",
    "NoFaceError",
    "InputError",
    "LightingError",
    "ModelError",
    "FileError",
    "OutputError",
    "Relighter",
    "Face",
    "FaceEstimate",
    "Lighting",
    "read",
    "write",
    "sphere",
    "faces",
    "estimate",
    "rotate",
    "apply",
    "transfer",
    "edit",
    "relight",
    "augment",
    "__version__",
]

_shared = None
_shared_lock = _threading.Lock()


def _relighter():
    global _shared
    with _shared_lock:
        if _shared is None:
            _shared = Relighter()
        return _shared


def _shared_method(name):
    method = getattr(Relighter, name)

    def call(*args, **kwargs):
        return getattr(_relighter(), name)(*args, **kwargs)

    call.__name__ = name
    call.__qualname__ = name
    call.__doc__ = (method.__doc__ or "") + "\n\n(With the module's shared Relighter.)"
    return call


faces = _shared_method("faces")
estimate = _shared_method("estimate")
rotate = _shared_method("rotate")
apply = _shared_method("apply")
transfer = _shared_method("transfer")
edit = _shared_method("edit")
relight = _shared_method("relight")
augment = _shared_method("augment")
