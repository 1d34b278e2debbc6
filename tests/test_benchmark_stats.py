"""The per-seed comparison used by the extraction benchmark (sb3_skip.benchmark.stats)."""

from __future__ import annotations

import numpy as np
import pytest

import sb3_skip.benchmark.stats as stats
from sb3_skip.benchmark.stats import compare_runs


def test_separated_groups_are_significant_and_the_p_value_is_exact():
    result = compare_runs([0.5, 0.6, 0.7, 0.8], [0.1, 0.2, 0.3, 0.4])
    assert result["superiority"] == 1.0
    assert result["difference"] == pytest.approx(0.4)
    # Only the observed split (1 of C(8, 4) = 70) is at least as extreme.
    assert result["p_value"] == pytest.approx(1 / 70)
    assert result["runs"] == (4, 4)


def test_reversed_groups_and_ties():
    assert compare_runs([0.1, 0.2, 0.3], [0.5, 0.6, 0.7])["p_value"] == 1.0
    tied = compare_runs([0.2, 0.2], [0.2, 0.2])
    assert tied["superiority"] == 0.5 and tied["p_value"] == 1.0


def test_same_distribution_is_not_significant_and_sampled_matches_exact(monkeypatch):
    # Interleaved scores: neither group is better.
    a, b = np.arange(0, 16, 2) / 16, np.arange(1, 16, 2) / 16
    exact = compare_runs(a, b)
    assert 0.5 < exact["p_value"] < 0.95 and exact["superiority"] < 0.5
    monkeypatch.setattr(stats, "EXACT_LIMIT", 10)  # force sampling of relabellings
    sampled = compare_runs(a, b, samples=20_000, seed=1)
    assert sampled["p_value"] == pytest.approx(exact["p_value"], abs=0.02)


def test_needs_two_runs_per_group():
    with pytest.raises(ValueError, match="at least two runs per group"):
        compare_runs([0.3], [0.1, 0.2])
