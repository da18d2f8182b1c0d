"""The foreign FMU's own ``models`` package (same top-level name as the project's)."""
