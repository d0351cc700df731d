"""The two 3-axis load cells on the gripper jaws (thesis §4.3; DESIGN §1 channels and scales).

Channels ``Lz Lx Ly Rz Rx Ry``.  Each reports the force the environment exerts on its jaw in
the gripper frame (``z_g`` up, ``x_g`` radial, ``y_g`` the grip axis), as raw signed 16-bit
ADC counts: z and x 40 counts/g over 500 g, y 10 counts/g over 2000 g, clipped at 110 %.

What a reading contains, in grams-force, before the ADC:

* half the tool force on each jaw (the tool is held symmetrically, so ``L + R`` is the tool
  force per axis),
* the grip squeeze along y: ``+F_grip`` on the left jaw, ``-F_grip`` on the right (it cancels
  in ``Ly + Ry``),
* half the weight of the gripped object on each z channel,
* a power-up zero offset per channel (seeded, :data:`~.constants.CELL_BIAS_G` rms),
* a grip offset: every time an object is gripped a new misalignment is drawn (jaws not
  parallel, object not square: thesis §4.3) and each channel picks up its own fraction of
  the grip force (:data:`~.constants.GRIP_OFFSET_PER_N` rms).  These do not cancel in
  ``L + R``: the host must null the cells after every grip,
* a compressive nonlinearity of 1 % of reading at full scale,
* white noise, :data:`~.constants.CELL_NOISE_G` rms, from a seeded generator.
"""

from __future__ import annotations

import math

import numpy as np

from .constants import (
    CELL_BIAS_G,
    CELL_CHANNELS,
    CELL_COUNTS_PER_G,
    CELL_NOISE_G,
    CELL_NONLINEARITY,
    CELL_RANGE_G,
    CELL_SATURATION,
    GRAMS_PER_N,
    GRIP_OFFSET_PER_N,
)

__all__ = ["LoadCells"]

_BLOCK = 6 * 1024  # noise samples drawn per refill (numpy, amortised off the hot path)
_RUN_BEFORE_CHUNK = 16
"""Equal-input calls of :meth:`LoadCells.raw` before the next samples are computed ahead in numpy."""
_SCALE = np.array(CELL_COUNTS_PER_G)  # counts per gram, channel order (40 40 10 40 40 10)


class LoadCells:
    """Seeded model of the two load cells.

    Parameters
    ----------
    seed
        Seed of the cells' own generator (bias, misalignment draws, noise).
    noise_g
        Noise per channel, g rms.
    """

    def __init__(self, seed: int, noise_g: float = CELL_NOISE_G) -> None:
        self._rng = np.random.Generator(np.random.PCG64(seed))
        self.noise_g = noise_g
        self.bias_g: tuple[float, ...] = tuple(float(x) for x in self._rng.normal(0.0, CELL_BIAS_G, 6))
        self.grip_coeff: tuple[float, ...] = (0.0,) * 6
        self._noise: list[float] = []
        self._noise_arr = np.empty(0)
        self._i = 0
        self._key: tuple[object, ...] = ()
        self._c: tuple[float, ...] = (0.0,) * 6
        self._run = 0
        self._pre: list[tuple[int, ...]] = []
        self._pre_lo = self._pre_hi = -1  # noise indices [lo, hi) that _pre covers
        self._limit = tuple(CELL_SATURATION * r * c for r, c in zip(CELL_RANGE_G, CELL_COUNTS_PER_G, strict=True))
        self._lim_min = min(self._limit)
        self._nl = tuple(CELL_NONLINEARITY / r for r in CELL_RANGE_G)
        self._nl_zx, self._nl_y = self._nl[0], self._nl[2]
        self.saturated_bits = 0

    def new_grip(self) -> None:
        """Draw a new misalignment: called when the jaws close on an object."""
        self.grip_coeff = tuple(float(x) for x in self._rng.normal(0.0, GRIP_OFFSET_PER_N, 6))

    def grams(self, fz_n: float, fx_n: float, fy_n: float, grip_n: float, weight_g: float) -> tuple[float, ...]:
        """Noise-free, linear per-channel forces in grams (what an ideal cell would read).

        Parameters
        ----------
        fz_n, fx_n, fy_n
            Tool force from the environment in the gripper frame, N.
        grip_n
            Grip squeeze, N (>= 0).
        weight_g
            Weight of the gripped object, g.

        Returns
        -------
        tuple of float
            ``Lz Lx Ly Rz Rx Ry`` in grams-force, including bias and grip offset.
        """
        hz = 0.5 * (fz_n * GRAMS_PER_N - weight_g)
        hx = 0.5 * fx_n * GRAMS_PER_N
        hy = 0.5 * fy_n * GRAMS_PER_N
        g = grip_n * GRAMS_PER_N
        b, k = self.bias_g, self.grip_coeff
        return (
            hz + b[0] + k[0] * g,
            hx + b[1] + k[1] * g,
            hy + g + b[2] + k[2] * g,
            hz + b[3] + k[3] * g,
            hx + b[4] + k[4] * g,
            hy - g + b[5] + k[5] * g,
        )

    def raw(self, fz_n: float, fx_n: float, fy_n: float, grip_n: float, weight_g: float) -> tuple[int, ...]:
        """Raw ADC counts for one sample (advances the noise stream).

        Parameters
        ----------
        fz_n, fx_n, fy_n, grip_n, weight_g
            As for :meth:`grams`.

        Returns
        -------
        tuple of int
            Six signed 16-bit counts; :attr:`saturated_bits` has bit i set where channel i clipped.

        Notes
        -----
        While the inputs stay the same (no contact, no grip change: the common case) the
        noise-free part of each channel is reused, and after :data:`_RUN_BEFORE_CHUNK` equal
        calls the counts of the following samples are computed ahead in one numpy pass over
        the noise block; the arithmetic is the same IEEE operations in the same order, so
        the counts are bit-identical to the sample-by-sample path.
        """
        key = (fz_n, fx_n, fy_n, grip_n, weight_g, self.bias_g, self.grip_coeff)
        i = self._i
        if i + 6 > len(self._noise):
            self._refill()
            i = 0
        self._i = i + 6
        if key == self._key:
            if self._pre_lo <= i < self._pre_hi:
                self.saturated_bits = 0
                return self._pre[(i - self._pre_lo) // 6]
            run = self._run + 1
            self._run = run
            if run >= _RUN_BEFORE_CHUNK and self._precompute(i, run):
                self.saturated_bits = 0
                return self._pre[0]
            c0, c1, c2, c3, c4, c5 = self._c
        else:  # new inputs: the noise-free, nonlinear part of each channel (before the ADC scale)
            self._key = key
            self._run = 0
            self._pre_lo = self._pre_hi = -1
            g0, g1, g2, g3, g4, g5 = self.grams(fz_n, fx_n, fy_n, grip_n, weight_g)
            a, b = self._nl_zx, self._nl_y  # z and x share a range; y has its own
            c0, c1, c2 = g0 * (1.0 - a * abs(g0)), g1 * (1.0 - a * abs(g1)), g2 * (1.0 - b * abs(g2))
            c3, c4, c5 = g3 * (1.0 - a * abs(g3)), g4 * (1.0 - a * abs(g4)), g5 * (1.0 - b * abs(g5))
            self._c = (c0, c1, c2, c3, c4, c5)
        n = self._noise
        # the DESIGN §1 scales (CELL_COUNTS_PER_G) written out for speed; a test checks them
        v0 = (c0 + n[i]) * 40.0
        v1 = (c1 + n[i + 1]) * 40.0
        v2 = (c2 + n[i + 2]) * 10.0
        v3 = (c3 + n[i + 3]) * 40.0
        v4 = (c4 + n[i + 4]) * 40.0
        v5 = (c5 + n[i + 5]) * 10.0
        fl = math.floor
        lim = self._lim_min
        if (
            -lim < v0 < lim
            and -lim < v1 < lim
            and -lim < v2 < lim
            and -lim < v3 < lim
            and -lim < v4 < lim
            and (-lim < v5 < lim)
        ):
            self.saturated_bits = 0  # the common case: nothing clips
            return fl(v0 + 0.5), fl(v1 + 0.5), fl(v2 + 0.5), fl(v3 + 0.5), fl(v4 + 0.5), fl(v5 + 0.5)
        values = [v0, v1, v2, v3, v4, v5]
        bits = 0
        for ch, limit in enumerate(self._limit):
            if values[ch] >= limit:
                values[ch] = limit
                bits |= 1 << ch
            elif values[ch] <= -limit:
                values[ch] = -limit
                bits |= 1 << ch
        self.saturated_bits = bits
        return tuple([fl(x + 0.5) for x in values])

    def _refill(self) -> None:
        """Draw the next block of noise (grams), for every channel and sample."""
        self._noise_arr = self._rng.standard_normal(_BLOCK) * self.noise_g
        self._noise = self._noise_arr.tolist()
        self._i = 0
        self._pre_lo = self._pre_hi = -1

    def _precompute(self, i: int, run: int) -> bool:
        """Counts of the samples from noise index ``i`` on for the current inputs; False if one would clip.

        The chunk grows with the run of equal inputs (64 samples, then four times the run),
        so a run that ends soon after wastes little; a chunk stops at the end of the block.
        """
        samples = min(max(64, 4 * run), (len(self._noise) - i) // 6)
        vals = (np.asarray(self._c) + self._noise_arr[i : i + 6 * samples].reshape(samples, 6)) * _SCALE
        if not bool(np.all(np.abs(vals) < self._lim_min)):
            self._run = -4 * run  # clipping at these inputs: sample by sample for a while
            return False
        self._pre = list(map(tuple, np.floor(vals + 0.5).astype(np.int64).tolist()))
        self._pre_lo, self._pre_hi = i, i + 6 * samples
        return True

    @staticmethod
    def channels() -> tuple[str, ...]:
        """Channel names in wire order."""
        return CELL_CHANNELS
