"""An fmpy-based co-simulation master for FMI 2.0 co-simulation FMUs described by SSP 1.0."""
__version__ = "0.1.0"

from .errors import CosimError  # noqa: E402
from .system import System  # noqa: E402
from .api import CosimWarning, Results, load, save, simulate, study  # noqa: E402

__all__ = ["CosimError", "CosimWarning", "Results", "System", "load", "save", "simulate", "study", "__version__"]
