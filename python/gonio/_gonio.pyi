# Type stubs of the compiled gonio module (python/src/*.cpp); gonio/__init__.pyi re-exports them.
from os import PathLike
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import numpy.typing as npt

_Path = str | PathLike[str]
_F64 = npt.NDArray[np.float64]

__version__: str

class Error(RuntimeError):
    """A failure gonio reports that is not a bad argument, file or device problem."""

class FormatError(ValueError):
    """A file gonio cannot read (malformed, truncated); names the file and why."""

class DeviceError(RuntimeError):
    """A device failure (timeout, disconnect, over range...); names the device."""

class Samples:
    """BRDF samples: geometry (degrees) and f_r (1/sr); read-only arrays."""
    def __init__(
        self,
        theta_i: _F64,
        phi_i: _F64,
        theta_o: _F64,
        phi_o: _F64,
        values: _F64,
        sigma: _F64 | None = None,
        channels: Sequence[str] | None = None,
    ) -> None: ...
    def __len__(self) -> int: ...
    @property
    def channels(self) -> list[str]: ...
    @property
    def wavelengths_nm(self) -> list[float | None]: ...
    @property
    def notes(self) -> list[str]: ...
    @property
    def theta_i(self) -> _F64: ...
    @property
    def phi_i(self) -> _F64: ...
    @property
    def theta_o(self) -> _F64: ...
    @property
    def phi_o(self) -> _F64: ...
    @property
    def theta_i_rad(self) -> _F64: ...
    @property
    def phi_i_rad(self) -> _F64: ...
    @property
    def theta_o_rad(self) -> _F64: ...
    @property
    def phi_o_rad(self) -> _F64: ...
    @property
    def values(self) -> _F64: ...
    @property
    def sigma(self) -> _F64 | None: ...
    def channel_values(self, channel: int) -> _F64: ...
    def channel_sigma(self, channel: int) -> _F64 | None: ...
    def save(self, path: _Path, precision: float | None = None) -> list[str]: ...

class Material:
    """A material: an analytic model from a material or fit JSON, or a tabulated one."""
    @staticmethod
    def load(path: _Path) -> Material: ...
    @staticmethod
    def from_json(text: str) -> Material: ...
    def eval(self, wi: _F64, wo: _F64) -> _F64: ...
    @property
    def model(self) -> str: ...
    @property
    def channels(self) -> list[str]: ...
    @property
    def params(self) -> dict[str, _F64] | None: ...
    def to_json(self) -> str: ...
    def save(self, path: _Path) -> None: ...

class FitResult:
    """The result of gonio.fit."""
    @property
    def params(self) -> dict[str, _F64]: ...
    @property
    def stddev(self) -> dict[str, _F64]: ...
    @property
    def parameter_names(self) -> list[str]: ...
    @property
    def covariance(self) -> _F64: ...
    @property
    def cost(self) -> float: ...
    @property
    def converged(self) -> bool: ...
    @property
    def iterations(self) -> int: ...
    @property
    def warnings(self) -> list[str]: ...
    @property
    def goodness(self) -> dict[str, Any]: ...
    @property
    def material(self) -> Material: ...
    def to_json(self) -> str: ...
    def save(self, path: _Path) -> None: ...

def read(path: _Path) -> Samples: ...
def fit(
    samples_or_path: Samples | _Path,
    model: str = "phong",
    variant: str = "classic",
    loss: str | None = None,
    robust: str | None = None,
    max_theta: float | None = None,
    ns: str = "shared",
    fix: Mapping[str, float] | None = None,
    ns_range: tuple[float, float] | None = None,
    threads: int = 0,
) -> FitResult: ...
def synth(
    material: Material | FitResult | _Path,
    plan: str = "random:5000",
    noise: float = 0.0,
    seed: int = 1,
) -> Samples: ...
def export(
    source: Material | FitResult | Samples | _Path,
    to: str,
    path: _Path,
    name: str = "gonio_material",
    obj: _Path | None = None,
) -> dict[str, Any]: ...
def render(
    source: Material | FitResult | _Path,
    shading: str = "phong",
    mesh: str = "sphere",
    width: int = 512,
    height: int = 512,
    lights: Sequence[str] | None = None,
    ambient: float = 0.05,
    shadows: bool = True,
    floor: bool = False,
    yaw: float | None = None,
    pitch: float | None = None,
    threads: int = 0,
) -> npt.NDArray[np.float32]: ...
def acquire(
    device: str,
    plan: str | None,
    session: _Path,
    resume: bool = False,
    progress: Callable[[int, int], object] | None = None,
    output: _Path | None = None,
    pack: bool = True,
    plan_seed: int = 0,
    realtime: bool = False,
    calibration: str = "absolute",
    reflectance: float = 0.99,
) -> dict[str, Any]: ...
