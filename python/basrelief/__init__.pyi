"""Type stubs of basrelief (the compiled basrelief._basrelief, re-exported)."""

import builtins
import os
from fractions import Fraction
from typing import Callable, Literal, NamedTuple, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

__version__: str
REPORT_SCHEMA_VERSION: int

Method = Literal["paper", "direct", "weyrich2007", "sun2009", "ji2014"]

class Error(Exception):
    """Base of the errors basrelief raises; str(error) is one line meant for the user."""

class InvalidInputError(Error, ValueError):
    """An input (an image, a mesh, an option) is not usable."""

    parameter: Optional[str]
    """The option concerned, as the library names it ('beta', 'scale.height', 'levels', ...)."""

class IOError(Error, builtins.OSError):
    """A file could not be read or written."""

class SolverError(Error, RuntimeError):
    """The linear solve did not converge or produced non-finite values."""

PathLike = Union[str, os.PathLike]
Level = Union[float, int, str, Fraction]
Mode = Literal["adaptive", "full", "error"]
NormalY = Literal["up", "down", "auto"]
Encoding = Literal["auto", "unit", "components"]
Progress = Callable[[str, float], object]
MeshLike = Union[Tuple[npt.ArrayLike, npt.ArrayLike], "Relief"]

class Relief:
    """One relief: its mesh as written, its heights over the planar mesh, and its report."""

    @property
    def vertices(self) -> npt.NDArray[np.float64]:
        """(V, 3): the relief as written, in output units, closed when solid."""
    @property
    def triangles(self) -> npt.NDArray[np.int32]:
        """(F, 3) vertex indices, counter-clockwise seen from +z / from outside."""
    @property
    def heights(self) -> npt.NDArray[np.float64]:
        """(Vp,): heights of planar_vertices in pixels (background 0)."""
    @property
    def planar_vertices(self) -> npt.NDArray[np.float64]:
        """(Vp, 2): the planar mesh in pixel units, x right, y up."""
    @property
    def planar_triangles(self) -> npt.NDArray[np.int32]:
        """(Fp, 3): triangles of planar_vertices."""
    @property
    def report(self) -> dict:
        """The report (the JSON of the command line's --report) as a dict."""
    @property
    def name(self) -> str:
        """The level's name when there are several (e.g. '5_9'), else ''."""
    @property
    def k(self) -> float: ...
    @property
    def mode(self) -> Mode: ...
    @property
    def units(self) -> Literal["px", "mm"]: ...
    @property
    def xy_scale(self) -> float: ...
    @property
    def z_scale(self) -> float: ...
    @property
    def image_shape(self) -> Tuple[int, int]: ...

@overload
def relief(
    normals: npt.ArrayLike,
    mask: Optional[npt.ArrayLike] = None,
    *,
    method: Literal["paper", "ji2014"] = "paper",
    mode: Mode = "adaptive",
    k: Level = ...,
    beta: float = 0.1,
    delta: float = 15.0,
    energy: Literal["gradient", "paper"] = "gradient",
    max_slope: float = 5.0,
    solver: Literal["auto", "mg", "dct", "direct"] = "auto",
    tolerance: float = 1e-7,
    max_iterations: int = 2000,
    cutout: bool = False,
    diagonal: Literal["rising", "falling"] = "rising",
    triangles: Optional[int] = None,
    max_error: Optional[float] = None,
    max_error_percent: Optional[float] = None,
    triangulation: Literal["data", "delaunay"] = "data",
    density_scale: float = 1.0,
    seed: int = 1,
    cvt_iterations: int = 3,
    canny_low: Optional[float] = None,
    canny_high: Optional[float] = None,
    width_mm: Optional[float] = None,
    height: Optional[float] = None,
    solid: bool = False,
    base: Optional[float] = None,
    origin: Literal["image", "bottom", "top", "center"] = "image",
    compare_full: bool = False,
    appearance: bool = False,
    normal_y: NormalY = "up",
    background: str = "auto",
    encoding: Encoding = "auto",
    max_pixels: int = 1 << 24,
    progress: Optional[Progress] = None,
) -> Relief: ...
@overload
def relief(
    normals: npt.ArrayLike,
    mask: Optional[npt.ArrayLike] = None,
    *,
    method: Literal["paper", "ji2014"] = "paper",
    mode: Mode = "adaptive",
    k: Sequence[Level],
    beta: float = 0.1,
    delta: float = 15.0,
    energy: Literal["gradient", "paper"] = "gradient",
    max_slope: float = 5.0,
    solver: Literal["auto", "mg", "dct", "direct"] = "auto",
    tolerance: float = 1e-7,
    max_iterations: int = 2000,
    cutout: bool = False,
    diagonal: Literal["rising", "falling"] = "rising",
    triangles: Optional[int] = None,
    max_error: Optional[float] = None,
    max_error_percent: Optional[float] = None,
    triangulation: Literal["data", "delaunay"] = "data",
    density_scale: float = 1.0,
    seed: int = 1,
    cvt_iterations: int = 3,
    canny_low: Optional[float] = None,
    canny_high: Optional[float] = None,
    width_mm: Optional[float] = None,
    height: Optional[float] = None,
    solid: bool = False,
    base: Optional[float] = None,
    origin: Literal["image", "bottom", "top", "center"] = "image",
    compare_full: bool = False,
    appearance: bool = False,
    normal_y: NormalY = "up",
    background: str = "auto",
    encoding: Encoding = "auto",
    max_pixels: int = 1 << 24,
    progress: Optional[Progress] = None,
) -> list[Relief]: ...

def depth_relief(
    depth: npt.ArrayLike,
    mask: Optional[npt.ArrayLike] = None,
    *,
    method: Method = "direct",
    mode: Mode = "error",
    invert: bool = False,
    depth_scale: Optional[float] = None,
    blur: Optional[float] = None,
    gamma: float = 1.0,
    triangles: Optional[int] = None,
    max_error: Optional[float] = None,
    max_error_percent: Optional[float] = None,
    triangulation: Literal["data", "delaunay"] = "data",
    cutout: bool = False,
    width_mm: Optional[float] = None,
    height: Optional[float] = None,
    solid: bool = False,
    base: Optional[float] = None,
    origin: Literal["image", "bottom", "top", "center"] = "image",
    background: str = "auto",
    max_pixels: int = 1 << 24,
    progress: Optional[Progress] = None,
    **options: object,
) -> Union[Relief, list[Relief]]: ...

class ReliefSession:
    """A relief kept live for editing (the factorised system is kept across edits)."""

    class Update(NamedTuple):
        remeshed: bool
        refactored: bool
        seconds: float

    def __init__(
        self,
        normals: npt.ArrayLike,
        mask: Optional[npt.ArrayLike] = None,
        *,
        mode: Mode = "adaptive",
        k: Union[Level, Sequence[Level]] = ...,
        beta: float = 0.1,
        delta: float = 15.0,
        energy: Literal["gradient", "paper"] = "gradient",
        max_slope: float = 5.0,
        solver: Literal["auto", "mg", "dct", "direct"] = "auto",
        tolerance: float = 1e-7,
        max_iterations: int = 2000,
    tolerance: float = 1e-7,
    max_iterations: int = 2000,
        cutout: bool = False,
        diagonal: Literal["rising", "falling"] = "rising",
        triangles: Optional[int] = None,
        max_error: Optional[float] = None,
        max_error_percent: Optional[float] = None,
        triangulation: Literal["data", "delaunay"] = "data",
    triangulation: Literal["data", "delaunay"] = "data",
        density_scale: float = 1.0,
        seed: int = 1,
        cvt_iterations: int = 3,
        canny_low: Optional[float] = None,
        canny_high: Optional[float] = None,
        width_mm: Optional[float] = None,
        height: Optional[float] = None,
        solid: bool = False,
        base: Optional[float] = None,
        compare_full: bool = False,
        appearance: bool = False,
        normal_y: NormalY = "up",
        encoding: Encoding = "auto",
        max_pixels: int = 1 << 24,
        progress: Optional[Progress] = None,
    ) -> None: ...
    @property
    def level(self) -> Relief: ...
    def set_normals(
        self, normals: npt.ArrayLike, mask: Optional[npt.ArrayLike] = None
    ) -> Relief: ...
    def set_options(
        self,
        *,
        mode: Mode = ...,
        k: Union[Level, Sequence[Level]] = ...,
        beta: float = ...,
        delta: float = ...,
        energy: Literal["gradient", "paper"] = ...,
        max_slope: float = ...,
        solver: Literal["auto", "mg", "dct", "direct"] = ...,
        tolerance: float = ...,
        max_iterations: int = ...,
        cutout: bool = ...,
        diagonal: Literal["rising", "falling"] = ...,
        triangles: Optional[int] = ...,
        max_error: Optional[float] = ...,
        max_error_percent: Optional[float] = ...,
        triangulation: Literal["data", "delaunay"] = ...,
        density_scale: float = ...,
        seed: int = ...,
        cvt_iterations: int = ...,
        canny_low: Optional[float] = ...,
        canny_high: Optional[float] = ...,
        width_mm: Optional[float] = ...,
        height: Optional[float] = ...,
        solid: bool = ...,
        base: Optional[float] = ...,
        compare_full: bool = ...,
        progress: Optional[Progress] = ...,
    ) -> Relief: ...
    def remesh(self) -> Relief: ...
    @property
    def last_update(self) -> "ReliefSession.Update": ...

def load_normal_image(
    path: Union[PathLike, bytes, bytearray, memoryview],
    normal_y: NormalY = "auto",
    mask: Union[PathLike, bytes, bytearray, memoryview, npt.ArrayLike, None] = None,
    max_pixels: int = 1 << 24,
    background: str = "auto",
) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_], dict]: ...
def render(
    model: Union[PathLike, MeshLike],
    size: int = 1024,
    view: Literal["front", "back", "left", "right", "top", "bottom"] = "front",
    azimuth: Optional[float] = None,
    elevation: Optional[float] = None,
    up: Optional[Sequence[float]] = None,
    flat: bool = False,
    margin: float = 0.05,
) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_], npt.NDArray[np.float32]]: ...
def read_mesh(path: PathLike) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.int32]]: ...
@overload
def write_mesh(path: PathLike, vertices: npt.ArrayLike, triangles: npt.ArrayLike) -> int: ...
@overload
def write_mesh(path: PathLike, vertices: MeshLike, triangles: None = None) -> int: ...
def make_solid(
    vertices: npt.ArrayLike, triangles: npt.ArrayLike, base: float
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.int32]]: ...
@overload
def write_heightmap(path: PathLike, relief: Relief) -> float: ...
@overload
def write_heightmap(
    path: PathLike, vertices: npt.ArrayLike, triangles: npt.ArrayLike, width: int, height: int
) -> float: ...
