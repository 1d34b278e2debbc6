"""Comparing two groups of runs (e.g. extraction seeds) when the seed is what varies most.

A checkpoint's behaviour depends on its training seed far more than on the episodes it is scored
on, so two methods are compared on their per-run scores: how often a run of one beats a run of
the other, and an exact permutation test of the difference of their means.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from math import comb
from typing import Any

import numpy as np

#: Above this many relabellings the permutation test samples them instead of enumerating.
EXACT_LIMIT = 200_000


def compare_runs(a: Sequence[float], b: Sequence[float], samples: int = 100_000, seed: int = 0) -> dict[str, Any]:
    """Does group ``a`` score higher than group ``b``? One number per run in each.

    :param a: per-run scores of the first group
    :param b: per-run scores of the second group
    :param samples: relabellings drawn when there are more than :data:`EXACT_LIMIT`
    :param seed: seed of those draws
    :return: ``difference`` (mean a - mean b); ``superiority``, the share of (run of a, run of b)
        pairs in which a's run scores higher (ties count half; 0.5 means no difference); ``p_value``,
        the one-sided permutation p-value of a's mean exceeding b's by at least ``difference``
        when the group labels are exchangeable (exact when the relabellings are few enough); ``runs``,
        the two group sizes
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim != 1 or b.ndim != 1 or len(a) < 2 or len(b) < 2:
        raise ValueError(f"compare_runs needs at least two runs per group, got {a.size} and {b.size}.")
    pooled, n = np.concatenate([a, b]), len(a)
    observed = a.mean() - b.mean()
    if comb(len(pooled), n) <= EXACT_LIMIT:
        firsts = np.array(list(itertools.combinations(range(len(pooled)), n)))
    else:
        rng = np.random.default_rng(seed)
        firsts = np.array([rng.permutation(len(pooled))[:n] for _ in range(samples)])
    sums = pooled[firsts].sum(axis=1)  # of the runs relabelled "a", one row per relabelling
    differences = sums / n - (pooled.sum() - sums) / len(b)
    wins = (a[:, None] > b[None, :]).mean() + 0.5 * (a[:, None] == b[None, :]).mean()
    return {
        "difference": float(observed),
        "superiority": float(wins),
        "p_value": float((differences >= observed - 1e-12).mean()),
        "runs": (len(a), len(b)),
    }
