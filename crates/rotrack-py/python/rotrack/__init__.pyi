from ._rotrack import (
    RotrackError as RotrackError,
    Tracker as Tracker,
    __version__ as __version__,
    components as components,
    evaluate as evaluate,
    simulate as simulate,
)

__all__ = ["RotrackError", "Tracker", "components", "evaluate", "simulate", "__version__"]
