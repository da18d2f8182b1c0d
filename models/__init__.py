"""The paper's physics (Bhandari & Subramanian, 2010) as plain numpy/scipy code.

Knows nothing of FMI. Every import of a sibling module here is relative, so that the
FMU build can bundle this package under a name unique to the project and build.
"""
