# Type stubs of the gonio package: everything comes from the compiled module (_gonio.pyi).
from gonio._gonio import (
    DeviceError as DeviceError,
    Error as Error,
    FitResult as FitResult,
    FormatError as FormatError,
    Material as Material,
    Samples as Samples,
    __version__ as __version__,
    acquire as acquire,
    export as export,
    fit as fit,
    read as read,
    render as render,
    synth as synth,
)
