"""gonio: measure, store, fit and export BRDFs from Python.

The compiled module gonio._gonio holds the bindings of gonio's C++ libraries; this package
re-exports them. See docs/python.md for the API and README.md for examples.
"""
from gonio._gonio import (  # noqa: F401
    DeviceError,
    Error,
    FitResult,
    FormatError,
    Material,
    Samples,
    __version__,
    acquire,
    export,
    fit,
    read,
    render,
    synth,
)

__all__ = [
    "DeviceError",
    "Error",
    "FitResult",
    "FormatError",
    "Material",
    "Samples",
    "__version__",
    "acquire",
    "export",
    "fit",
    "read",
    "render",
    "synth",
]
