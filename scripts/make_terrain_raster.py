"""Write scenarios/data/fractal_terrain.npz: the raster of the shipped ``raster_terrain`` scenario.

A synthetic elevation model the project may ship (no third-party data), drawn so that it is *not*
a sample of the robots' model, a squared-exponential GP:

1. a fractional Brownian surface by spectral synthesis (Saupe, "Algorithms for random
   fractals", in Peitgen & Saupe (eds.), *The Science of Fractal Images*, Springer 1988,
   section 2.7): complex white noise on a 256 x 256 frequency grid, amplitude
   ``|k|^-(H + 1)`` with Hurst exponent ``H = 0.5`` and the zero frequency removed, back to space
   by an inverse FFT (real part); its spectrum is a power law, rough at every scale, with no one
   length scale (an SE field's spectrum is Gaussian and it is infinitely smooth);
2. standardised and skewed, ``z + 0.25 z^2``, then standardised again: broad valleys and
   sharper peaks, a non-Gaussian marginal as eroded terrain has;
3. the middle 160 x 160 cells kept (the synthesis is periodic; the crop removes the wrap-around)
   and stored as float32 in metres-like units (mean 300, std 40 over the whole synthesis),
   array ``elevation``.

Deterministic: seed 20261224, numpy's default generator and pocketfft; rerunning writes the same
numbers (to float32 rounding on any machine)::

    .venv/bin/python scripts/make_terrain_raster.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SEED = 20261224
SIZE = 256
KEEP = 160
HURST = 0.5
SKEW = 0.25
OUT = Path(__file__).resolve().parents[1] / "scenarios" / "data" / "fractal_terrain.npz"


def fractal_surface(size: int, hurst: float, rng: np.random.Generator) -> np.ndarray:
    """A periodic fractional Brownian surface by spectral synthesis (Saupe 1988, 2.7)."""
    k = np.fft.fftfreq(size)
    kk = np.hypot(*np.meshgrid(k, k))
    amplitude = np.zeros_like(kk)
    amplitude[kk > 0] = kk[kk > 0] ** -(hurst + 1.0)
    noise = rng.standard_normal((size, size)) + 1j * rng.standard_normal((size, size))
    return np.fft.ifft2(noise * amplitude).real


def terrain() -> np.ndarray:
    """The raster: fBm, skewed, cropped, on an elevation-like scale (float32)."""
    z = fractal_surface(SIZE, HURST, np.random.default_rng(SEED))
    z = (z - z.mean()) / z.std()
    z = z + SKEW * z**2
    z = (z - z.mean()) / z.std()
    lo = (SIZE - KEEP) // 2
    return (300.0 + 40.0 * z[lo : lo + KEEP, lo : lo + KEEP]).astype(np.float32)


def main() -> int:
    OUT.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(OUT, elevation=terrain())
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
