"""Counter-based Gaussian noise: the n-th draw of a seed is a pure function of (seed, n).

A run that restores a saved state repeats its noise exactly (the state holds the counter,
not a generator), and a draw needs nothing but integer arithmetic of the standard library:
SplitMix64 (Steele, Lea & Flood 2014) of (seed, n) gives two 53-bit uniforms, the
Box-Muller transform a standard normal (with :mod:`.elementary`'s log and cosine: the same
draws on every platform).
"""

from __future__ import annotations

import math

from .elementary import cos_turns, log

_MASK = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15


def _mix(x: int) -> int:
    """The SplitMix64 finaliser: a bijection of 64-bit integers that scrambles every bit."""
    x = (x + _GOLDEN) & _MASK
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK
    return x ^ (x >> 31)


def uniform(seed: int, n: int, stream: int = 0) -> float:
    """A uniform number in (0, 1): draw n of the seed's stream."""
    word = _mix(_mix((seed & 0xFFFFFFFF) << 32 | stream) ^ (n & _MASK))
    return ((word >> 11) + 0.5) / (1 << 53)


def gaussian(seed: int, n: int) -> float:
    """A standard normal number: draw n of the seed (Box-Muller on two uniforms)."""
    u1, u2 = uniform(seed, n, 0), uniform(seed, n, 1)
    return math.sqrt(-2.0 * log(u1)) * cos_turns(u2)
