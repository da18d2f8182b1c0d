"""User-facing errors. The command line prints their message on one line, exits 2."""


class CosimError(Exception):
    """Base of every error a user can cause; its message names the file, component or variable."""


class SystemDescriptionError(CosimError):
    """A malformed or inconsistent system description (SSD/SSP/SSV, or one built in code)."""


class FmuLoadError(CosimError):
    """An FMU that is missing, unreadable or not an FMI 2.0 co-simulation FMU."""


class IncompatibleConnectionError(CosimError):
    """A connection that cannot be made: output to output, type mismatch, incompatible units."""


class SimulationError(CosimError):
    """A failure during a run: an FMU returned error/discard, a loop did not converge."""
