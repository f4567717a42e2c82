"""Type stubs of the extension module relight._native (re-exported by ``relight``)."""

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

#: An image: H×W, H×W×2, H×W×3 or H×W×4; uint8 / uint16 (sRGB unless ``gamma=``) or float32 (linear).
Image = npt.NDArray[Any]
PathLike = Union[str, "os.PathLike[str]"]
#: A lighting: a Lighting, a lighting file or .hdr/.exr path, a dict in the lighting file's format, or 9×3 numbers.
LightingLike = Union["Lighting", PathLike, Mapping[str, Any], npt.ArrayLike]
#: gamma=: None (sRGB for integer images, linear for float32), a power-law exponent, "srgb" or "linear".
Gamma = Union[None, float, str]
#: A light of edit(lights=...): "x,y,z:COLOR:INTENSITY", (direction, colour, intensity) or a dict of those.
#: What report=True returns beside the image: faces (relit), faces_found, indices, coefficients
#: (each face's estimated 9×3 map), targets (its new 9×3 map), repair_share (per face).
Report = Dict[str, Any]
LightSpec = Union[str, Tuple[Sequence[float], Union[str, Sequence[float]], float], Mapping[str, Any]]

def read(path: PathLike) -> Image:
    """Reads a photo file into an array, upright (EXIF orientation applied): uint8 for 8-bit
    files, uint16 for 16-bit ones, float32 for float TIFF, OpenEXR and Radiance HDR. Raises
    FileError, InputError (not a photo, too large)."""

def write(
    path: PathLike,
    image: Image,
    *,
    like: Optional[PathLike] = None,
    force: bool = False,
    quality: Optional[int] = None,
) -> None:
    """Writes ``image`` atomically in the format of ``path``'s extension; never over an existing
    file without ``force``, never over ``like``. ``like``: the photo it was made from (its ICC
    profile, EXIF and format are written along, as the CLI does). ``quality``: JPEG 1–100 (92)."""

def sphere(lighting: LightingLike, size: int = 256, *, latlong: bool = False) -> npt.NDArray[np.uint8]:
    """The lighting as a lit sphere, size×size×3 uint8 sRGB (or a 2·size × size lat-long picture)."""

class Lighting:
    """A radiance environment map: 9×3 SH coefficients (see the module docs for the convention)."""

    def __init__(self, source: LightingLike, *, yaw: float = 0.0, intensity: float = 1.0) -> None:
        """From a lighting file or .hdr/.exr (turned by ``yaw`` degrees, scaled by ``intensity``),
        a dict in the lighting file's format, a 9×3 array or another Lighting."""
    @property
    def sh(self) -> npt.NDArray[np.float32]:
        """The 9×3 coefficients (a new array each time)."""
    @property
    def summary(self) -> Dict[str, Any]:
        """direction, color, mean, ambient, concentration, min_radiance (as ``relight light``)."""
    def to_json(self) -> str:
        """The canonical lighting file (JSON text)."""
    def save(self, path: PathLike, *, force: bool = False) -> None:
        """Writes the lighting file atomically."""
    def rotated(self, yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> "Lighting":
        """This lighting turned (eq. 8), degrees."""
    def scaled(self, factor: Union[float, Sequence[float]]) -> "Lighting":
        """This lighting times a number or (r, g, b)."""

class Face:
    """A face found in a photo."""

    index: int
    bbox: Tuple[float, float, float, float]
    """(x, y, width, height) in pixels."""
    score: float
    landmarks: npt.NDArray[np.float32]
    """468×3 (x, y, z) in pixels, MediaPipe's order."""

class FaceEstimate:
    """One face's radiance environment map (eq. 16) and ``relight estimate``'s summary."""

    index: int
    faces_found: int
    bbox: Tuple[float, float, float, float]
    score: float
    sh: npt.NDArray[np.float32]
    """9×3 coefficients."""
    pixels: int
    residual: float
    light_direction: Tuple[float, float, float]
    back: str
    outlier_share: float
    @property
    def lighting(self) -> Lighting: ...
    def to_dict(self) -> Dict[str, Any]:
        """The face's entry of ``relight estimate``'s JSON."""

class Relighter:
    """The face models, loaded once (on first use); methods release the GIL; share it across threads."""

    def __init__(self, *, quick: bool = False) -> None:
        """``quick=True`` loads the models in about half the time with the same results, and
        detects a little slower (the CLI's choice for one photo)."""
    def load_models(self) -> None: ...
    def faces(
        self, image: Image, *, landmarks: Optional[PathLike] = None, gamma: Gamma = None
    ) -> List[Face]: ...
    def estimate(
        self,
        image: Image,
        *,
        face: Optional[int] = None,
        back: Optional[str] = None,
        normals: str = "mesh",
        shadows: str = "off",
        gamma: Gamma = None,
        landmarks: Optional[PathLike] = None,
    ) -> List[FaceEstimate]: ...
    def rotate(
        self,
        image: Image,
        yaw: float = 0.0,
        pitch: float = 0.0,
        roll: float = 0.0,
        *,
        face: Optional[int] = None,
        region: str = "head",
        back: Optional[str] = None,
        repair: str = "auto",
        albedo_bound: Optional[float] = 0.99,
        highlights: str = "relight",
        folds: str = "bound",
        normals: str = "mesh",
        shadows: str = "off",
        gamma: Gamma = None,
        landmarks: Optional[PathLike] = None,
        report: bool = False,
    ) -> Union[Image, Tuple[Image, Report]]: ...
    def apply(
        self,
        image: Image,
        lighting: LightingLike,
        *,
        intensity: Union[None, str, float] = None,
        face: Optional[int] = None,
        region: str = "head",
        back: Optional[str] = None,
        repair: str = "auto",
        albedo_bound: Optional[float] = 0.99,
        highlights: str = "relight",
        folds: str = "bound",
        normals: str = "mesh",
        shadows: str = "off",
        gamma: Gamma = None,
        landmarks: Optional[PathLike] = None,
        report: bool = False,
    ) -> Union[Image, Tuple[Image, Report]]: ...
    def transfer(
        self,
        image: Image,
        reference: Union[Image, FaceEstimate, Lighting],
        *,
        keep_colour: bool = False,
        keep_brightness: bool = False,
        ref_face: int = 0,
        ref_landmarks: Optional[PathLike] = None,
        face: Optional[int] = None,
        region: str = "head",
        back: Optional[str] = None,
        repair: str = "auto",
        albedo_bound: Optional[float] = 0.99,
        highlights: str = "relight",
        folds: str = "bound",
        normals: str = "mesh",
        shadows: str = "off",
        gamma: Gamma = None,
        landmarks: Optional[PathLike] = None,
        report: bool = False,
    ) -> Union[Image, Tuple[Image, Report]]: ...
    def edit(
        self,
        image: Image,
        *,
        lights: Sequence[LightSpec] = (),
        ambient: Optional[float] = None,
        warmth: Optional[float] = None,
        rotate: Union[None, float, Sequence[float]] = None,
        face: Optional[int] = None,
        region: str = "head",
        back: Optional[str] = None,
        repair: str = "auto",
        albedo_bound: Optional[float] = 0.99,
        highlights: str = "relight",
        folds: str = "bound",
        normals: str = "mesh",
        shadows: str = "off",
        gamma: Gamma = None,
        landmarks: Optional[PathLike] = None,
        report: bool = False,
    ) -> Union[Image, Tuple[Image, Report]]: ...
    def relight(
        self,
        image: Image,
        sh: Union[LightingLike, Sequence[LightingLike]],
        *,
        face: Optional[int] = None,
        region: str = "head",
        back: Optional[str] = None,
        repair: str = "auto",
        albedo_bound: Optional[float] = 0.99,
        highlights: str = "relight",
        folds: str = "bound",
        normals: str = "mesh",
        shadows: str = "off",
        gamma: Gamma = None,
        landmarks: Optional[PathLike] = None,
        report: bool = False,
    ) -> Union[Image, Tuple[Image, Report]]: ...
    def augment(
        self,
        image: Image,
        n: int,
        seed: int = 0,
        *,
        name: str = "image",
        environments: Sequence[PathLike] = (),
        face: Optional[int] = None,
        region: str = "head",
        back: Optional[str] = None,
        repair: str = "auto",
        albedo_bound: Optional[float] = 0.99,
        highlights: str = "relight",
        folds: str = "bound",
        normals: str = "mesh",
        shadows: str = "off",
        gamma: Gamma = None,
        landmarks: Optional[PathLike] = None,
        report: bool = False,
    ) -> Union[List[Image], Tuple[List[Image], Report]]: ...
