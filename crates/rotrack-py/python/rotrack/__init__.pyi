from ._rotrack import (
    RotrackError as RotrackError,
    Tracker as Tracker,
    __version__ as __version__,
    components as components,
    evaluate as evaluate,
    simulate as simulate,
)

from . import ablate as ablate, tune as tune

__all__ = [
    "RotrackError",
    "Tracker",
    "ablate",
    "components",
    "evaluate",
    "simulate",
    "tune",
    "__version__",
]
