"""Thin PythonFMU wrappers over ``models`` and the reproducible FMU build."""
