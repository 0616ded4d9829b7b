"""Seeded Monte Carlo samples of an uncertainty box.

Sample ``i`` of seed ``s`` is a pure function of (s, i) and the box: one uniform u_k per
factor of :data:`.box.FACTORS` (always all of them, in that order) from
``numpy.random.default_rng([s, i])``, and factor k = min_k + (max_k − min_k)·u_k. So

* any sample can be recomputed alone (a resumed sweep, a worker, a bug report);
* ``--samples 128`` extends ``--samples 64`` with the first 64 unchanged;
* narrowing or widening one factor's range leaves every other factor's values unchanged.

Plain Monte Carlo rather than a Latin hypercube: a hypercube's sample i depends on the
total n, which would break the last two properties.
"""
from __future__ import annotations

import numpy as np

from .box import FACTORS, Box


def check_seed(seed) -> int:
    """The seed as an int >= 0 (numpy's SeedSequence needs non-negative entropy)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    return int(seed)


def draw(box: Box, seed: int, index: int) -> dict:
    """Sample ``index``: {"sample": index, factor: value for every factor} (nominal when fixed)."""
    seed = check_seed(seed)
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or index < 0:
        raise ValueError(f"sample index must be an integer >= 0, got {index!r}")
    u = np.random.default_rng([seed, int(index)]).random(len(FACTORS))
    out: dict[str, int | float] = {"sample": int(index)}
    for f, uk in zip(FACTORS, u.tolist()):
        lo, hi = box.bounds(f.name)
        out[f.name] = lo + (hi - lo) * uk if lo < hi else lo
    return out


def draw_many(box: Box, seed: int, n: int) -> list[dict]:
    """Samples 0 .. n−1."""
    return [draw(box, seed, i) for i in range(n)]
