"""An fmpy-based co-simulation master for FMI 2.0 co-simulation FMUs described by SSP 1.0."""
__version__ = "0.1.0"
