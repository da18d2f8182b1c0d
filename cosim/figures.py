"""Writing a matplotlib figure to a path the user gave (``--plot``)."""
from __future__ import annotations

from pathlib import Path

from .errors import writing


def save(fig, path, dpi: int = 110) -> None:
    """Write ``fig`` to ``path`` (parents made) and close it; an OSError is the
    :class:`~cosim.errors.OutputError` naming ``path``."""
    import matplotlib.pyplot as plt

    try:
        with writing(path):
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)
