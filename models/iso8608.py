"""ISO 8608 random road profiles as sums of sinusoids (docs/physics.md §6).

The one-sided displacement PSD Gd(n) = Gd(n0)(n/n0)^−2, n0 = 0.1 cycles/m, with the class
centres Gd(n0) = 16, 64, 256, … × 10⁻⁶ m³ for classes A, B, C, …; a profile is
h(x) = Σ √(2 Gd(nᵢ) Δnᵢ) cos(2π nᵢ x + φᵢ). ``models.road`` drives it at a speed.
"""
from __future__ import annotations

import numpy as np

#: ISO 8608 class centres Gd(n0), m³, at n0 = 0.1 cycles/m (one-sided PSD).
ISO_CLASSES = {c: 16e-6 * 4**i for i, c in enumerate("ABCDEFGH")}

#: Reference spatial frequency of ISO 8608, cycles/m.
N0 = 0.1


def iso8608_psd(n, iso_class="C"):
    """ISO 8608 one-sided displacement PSD Gd(n) = Gd(n0)(n/n0)^−2, m³.

    Parameters
    ----------
    n : float or array_like
        Spatial frequency, cycles/m.
    iso_class : str
        Road class "A" .. "H".
    """
    return _class_gd0(iso_class) * (np.asarray(n, dtype=float) / N0) ** -2


def _class_gd0(iso_class):
    try:
        return ISO_CLASSES[str(iso_class).upper()]
    except KeyError:
        raise ValueError(f"road: iso_class '{iso_class}' is not one of A..H") from None


class SineSum:
    """Spatial profile h(x) = Σ aᵢ cos(2π nᵢ x + φᵢ), m, with slope dh/dx.

    Attributes
    ----------
    n, amplitude, phase : ndarray
        Spatial frequencies (cycles/m), amplitudes (m) and phases (rad).
    """

    _CHUNK = 4096  # points per block, to keep the (points × waves) array small

    def __init__(self, n, amplitude, phase):
        self.n = np.asarray(n, dtype=float)
        self.amplitude = np.asarray(amplitude, dtype=float)
        self.phase = np.asarray(phase, dtype=float)
        self._k = 2 * np.pi * self.n
        self._neg_ka = -self._k * self.amplitude

    def _eval(self, x, trig, weights):
        x = np.asarray(x, dtype=float)
        flat = x.ravel()
        out = np.empty(flat.size)
        for i in range(0, flat.size, self._CHUNK):
            arg = np.multiply.outer(flat[i:i + self._CHUNK], self._k) + self.phase
            out[i:i + self._CHUNK] = trig(arg) @ weights
        return out.reshape(x.shape)

    def height(self, x):
        """h(x), m, at distance x (m)."""
        return self._eval(x, np.cos, self.amplitude)

    def slope(self, x):
        """dh/dx, dimensionless, at distance x (m)."""
        return self._eval(x, np.sin, self._neg_ka)

    def height_slope(self, x):
        """h (m) and dh/dx at one distance x (m), as floats: the per-step call."""
        arg = self._k * float(x) + self.phase
        return float(np.cos(arg) @ self.amplitude), float(np.sin(arg) @ self._neg_ka)

    def sample(self, length, dx, block=1024):
        """h on the uniform grid x = 0, dx, 2dx, … < length, m; fast for long roads
        (:class:`SineGrid`, a block of points a matrix product).

        Returns
        -------
        (ndarray, ndarray)
            x in m and h(x) in m.
        """
        count = int(np.ceil(length / dx))
        grid = SineGrid(self, 0.0, dx, block=min(block, max(count, 1)))
        h = np.concatenate([grid.block_values(m)[0]
                            for m in range(-(-count // grid.block))])[:count]
        return np.arange(count) * dx, h


class SineGrid:
    """A :class:`SineSum` at the points x_j = x0 + j dx, j integer: h and dh/dx for a
    matrix-vector product per point instead of a cosine and a sine per wave.

    A wave's phasor aᵢ exp(i(kᵢ x_j + φᵢ)), kᵢ = 2π nᵢ, is its phasor at the first
    point of j's block, x_{mB} with m = j // B (computed with cos and sin, exactly as
    :meth:`SineSum.height_slope` does), rotated by exp(i kᵢ c dx), c = j − mB, from a
    table of B rows made once. So the value at x_j is a function of j alone, not of
    the points asked for before it: a state restored, a reset or a jump give it bit
    for bit, and no rounding accumulates from block to block (the rotation is within
    a few ulp of the direct sum; tests/test_road.py bounds it over 60 s of road).

    Parameters
    ----------
    profile : SineSum
    x0, dx : float
        The grid's origin and spacing, m.
    block : int
        Points per block B (the table is B × 2N doubles for N waves).
    """

    def __init__(self, profile, x0, dx, block=64):
        self.profile, self.x0, self.dx, self.block = profile, float(x0), float(dx), int(block)
        arg = np.multiply.outer(np.arange(self.block) * self.dx, profile._k)
        #: row c: cos(kᵢ c dx), then sin(kᵢ c dx)
        self._rot = np.concatenate([np.cos(arg), np.sin(arg)], axis=1)
        self._m, self._u = None, None

    def _anchor(self, m):
        """The rows (h; dh/dx) that the block's rotations are multiplied by."""
        p = self.profile
        arg = p._k * (self.x0 + m * self.block * self.dx) + p.phase
        c, s = np.cos(arg), np.sin(arg)
        # h = Σ a cos(α + β) = Σ a (cos α cos β − sin α sin β); dh/dx = Σ −ka sin(α + β)
        self._u = np.stack([np.concatenate([p.amplitude * c, -p.amplitude * s]),
                            np.concatenate([p._neg_ka * s, p._neg_ka * c])])
        self._m = m

    def height_slope(self, j):
        """h (m) and dh/dx at x_j, as floats: the per-step call."""
        m, c = divmod(j, self.block)
        if m != self._m:
            self._anchor(m)
        h, dh = np.dot(self._u, self._rot[c]).tolist()
        return h, dh

    def block_values(self, m):
        """h (m) and dh/dx at the B points of block m, as two arrays (one matrix
        product; within rounding of, not bit-identical to, :meth:`height_slope`)."""
        if m != self._m:
            self._anchor(m)
        return self._u @ self._rot.T

    # The table is a function of (profile, x0, dx, block): an FMU state shares it
    # rather than copying it (deepcopy), and a pickled state rebuilds it.
    def __deepcopy__(self, memo):
        return self

    def __reduce__(self):
        return SineGrid, (self.profile, self.x0, self.dx, self.block)


def iso8608_profile(iso_class="C", n_min=0.011, n_max=2.83, n_waves=2000, seed=0):
    """ISO 8608 random profile as a sum of sinusoids (docs/physics.md §6).

    h(x) = Σ √(2 Gd(nᵢ) Δnᵢ) cos(2π nᵢ x + φᵢ) with nᵢ log-spaced over
    [n_min, n_max] (equal cells in log n: many waves in the low, energetic octaves,
    and no short repetition period) and φᵢ uniform on [0, 2π) from
    ``numpy.random.default_rng(seed)``. Gd(nᵢ) Δnᵢ is taken as the exact integral
    of Gd over cell i, so the variance Σ aᵢ²/2 equals ∫Gd dn over the band. The
    factor 2 under the root is because Gd is the one-sided PSD: a cosine of
    amplitude a has variance a²/2.

    Returns
    -------
    SineSum
        The profile; ``.height(x)`` and ``.slope(x)`` take x in m.
    """
    if not 0 < n_min < n_max:
        raise ValueError(f"road: need 0 < n_min < n_max, got n_min={n_min}, n_max={n_max}")
    if int(n_waves) < 1:
        raise ValueError(f"road: n_waves must be at least 1, got {n_waves}")
    gd0 = _class_gd0(iso_class)
    edges = np.geomspace(n_min, n_max, int(n_waves) + 1)
    power = gd0 * N0**2 * (1 / edges[:-1] - 1 / edges[1:])  # ∫ Gd dn over each cell
    centres = np.sqrt(edges[:-1] * edges[1:])
    phase = np.random.default_rng(int(seed)).uniform(0.0, 2 * np.pi, centres.size)
    return SineSum(centres, np.sqrt(2 * power), phase)
