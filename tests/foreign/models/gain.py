"""A gain that no module of the project has: 7 u."""

GAIN = 7.0


def gain(u):
    """Return 7 u."""
    return GAIN * u
