"""Display decimation: a min/max envelope of every signal at several resolutions.

A page cannot hold a 64-car, 60 s run (60,000 samples of ~1,700 signals, 800 MB as
float64), and a browser cannot draw it. Each signal is therefore embedded as a pyramid
of levels, coarse to fine: level ``k`` splits the samples into buckets of equal count
and keeps, per bucket, its minimum and its maximum, in the order they occur, at the
bucket's first and last time (so a spike of one sample stays visible at every level,
at most one bucket away from where it was). The finest level is the samples
themselves when the page's budget allows. The page picks, at every zoom, the finest
level that draws at most a few thousand points in the visible range (the idea of
plotly-resampler, without a server).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: min/max pairs of the coarsest level: about one per pixel column of a wide panel
BASE_PAIRS = 1024
#: each level has this many times the buckets of the one above it
FACTOR = 4
#: float32 values a page embeds at most, all signals together (4 bytes each, 4/3 more as
#: base64): bounds the page of a large run near 30 MB plus the plotting library
VALUE_BUDGET = 6_000_000


@dataclass
class Level:
    """One resolution: ``time`` (float64) and ``values`` (``len(time)`` × signals,
    float32); ``pairs`` is the number of min/max buckets, ``None`` for the samples
    themselves."""

    time: np.ndarray
    values: np.ndarray
    pairs: int | None
    samples: int  # of the run, which this level summarizes


def pair_counts(n: int) -> list[int | None]:
    """The levels of ``n`` samples, coarse to fine: bucket counts, then ``None`` (the
    samples). A level is made only while it has fewer points than the samples."""
    counts, k = [], BASE_PAIRS
    while 2 * k < n:
        counts.append(k)
        k *= FACTOR
    return counts + [None]


def envelope(time: np.ndarray, values: np.ndarray, pairs: int) -> Level:
    """Min and max of ``values`` (samples × signals) over ``pairs`` buckets of equal
    sample count (the last one may be shorter), two points per bucket."""
    n = len(time)
    m = -(-n // pairs)  # samples per bucket
    full = n // m
    parts_lo, parts_hi, first, last = [], [], [], []
    if full:
        block = values[:full * m].reshape(full, m, values.shape[1])
        parts_lo.append(block.argmin(axis=1) + (np.arange(full) * m)[:, None])
        parts_hi.append(block.argmax(axis=1) + (np.arange(full) * m)[:, None])
        first.append(np.arange(full) * m)
        last.append(np.arange(full) * m + m - 1)
    if full * m < n:
        tail = values[full * m:]
        parts_lo.append(tail.argmin(axis=0)[None, :] + full * m)
        parts_hi.append(tail.argmax(axis=0)[None, :] + full * m)
        first.append(np.array([full * m]))
        last.append(np.array([n - 1]))
    i_lo, i_hi = np.concatenate(parts_lo), np.concatenate(parts_hi)
    cols = np.arange(values.shape[1])[None, :]
    v_lo, v_hi = values[i_lo, cols], values[i_hi, cols]
    lo_first = i_lo <= i_hi
    out = np.empty((2 * len(i_lo), values.shape[1]), dtype=np.float32)
    out[0::2] = np.where(lo_first, v_lo, v_hi)
    out[1::2] = np.where(lo_first, v_hi, v_lo)
    t = np.empty(2 * len(i_lo))
    t[0::2] = time[np.concatenate(first)]
    t[1::2] = time[np.concatenate(last)]
    return Level(t, out, len(i_lo), n)


def pyramid(time: np.ndarray, values: np.ndarray, budget: int = VALUE_BUDGET) -> list[Level]:
    """The levels of a run, coarse to fine, as many as ``budget`` values allow (the
    coarsest always). ``values`` is samples × signals."""
    n, signals = values.shape
    per_signal = max(budget // max(signals, 1), 1)
    levels, used = [], 0
    for pairs in pair_counts(n):
        size = n if pairs is None else 2 * min(pairs, n)
        if levels and used + size > per_signal:
            break
        if pairs is None:
            levels.append(Level(np.asarray(time, dtype=np.float64),
                                np.asarray(values, dtype=np.float32), None, n))
        else:
            levels.append(envelope(time, values, pairs))
        used += size
    return levels


def note(levels: list[Level], n: int) -> str:
    """One sentence on what the page shows of ``n`` samples (shown on the page)."""
    finest = levels[-1]
    if finest.pairs is None and len(levels) == 1:
        return f"All {n:,} samples of every signal are on the page."
    coarse = levels[0]
    text = (f"Drawn from a min/max envelope: at full view {coarse.pairs:,} pairs per signal "
            f"(one per {n / coarse.pairs:.0f} samples)")
    if finest.pairs is None:
        return text + "; zoomed in, every sample (the page holds all of them)."
    return (text + f"; zoomed in, at most {finest.pairs:,} pairs (one per "
            f"{n / finest.pairs:.0f} samples): the page's size budget holds no finer. "
            "The CSV has every sample.")
