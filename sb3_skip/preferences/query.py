"""Which segment pairs to ask the teacher about: uniform, ensemble-disagreement or entropy sampling.

Lee, Smith, Abbeel, "PEBBLE", ICML 2021 (section 4.2 and appendix): disagreement sampling ranks
pairs by the standard deviation over ensemble members of P[seg1 > seg0], entropy sampling by the
entropy of that prediction; both pick the top ``batch`` pairs of a uniform pool of
``pool_factor x batch`` pairs (10x). Wang et al., "Skill Preferences" (SkiP), CoRL 2021: the pairs
are state-skill segments. Here the entropy score is the mean over members of each member's binary
entropy.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sb3_skip.feedback.segment import Segment
from sb3_skip.preferences.segments import SegmentBuffer

#: The query selection schemes.
SAMPLING_SCHEMES: tuple[str, ...] = ("uniform", "disagreement", "entropy")


class PreferencePredictor(Protocol):
    """Anything that gives each member's P[seg1 > seg0] for a batch of pairs (a RewardEnsemble)."""

    def preference_probabilities(self, obs0, skills0, obs1, skills1) -> np.ndarray: ...


@dataclass
class Query:
    """A pair of segments to ask about, with its selection score (NaN for uniform sampling).

    :param seg0: the first segment
    :param seg1: the second segment
    :param score: disagreement or entropy score (higher = more informative)
    """

    seg0: Segment
    seg1: Segment
    score: float = float("nan")


def pair_identity(seg0: Segment, seg1: Segment) -> str:
    """The question a pair asks, whatever the order of its segments (to avoid asking it twice)."""
    return "|".join(sorted((seg0.key, seg1.key)))


def check_scheme(scheme: str) -> str:
    """``scheme`` if it is one of :data:`SAMPLING_SCHEMES`, else a ``ValueError`` listing them."""
    if scheme not in SAMPLING_SCHEMES:
        raise ValueError(f"Unknown query sampling scheme {scheme!r}; valid schemes are {list(SAMPLING_SCHEMES)}.")
    return scheme


def _check_probabilities(probabilities: np.ndarray) -> np.ndarray:
    probabilities = np.asarray(probabilities, dtype=np.float64)
    if probabilities.ndim != 2:
        raise ValueError(f"Member probabilities must have shape (n_members, n_pairs), got {probabilities.shape}.")
    return probabilities


def disagreement_scores(probabilities: np.ndarray) -> np.ndarray:
    """Std over members of P[seg1 > seg0]; ``probabilities`` is ``(n_members, n_pairs)``."""
    return _check_probabilities(probabilities).std(axis=0)


def entropy_scores(probabilities: np.ndarray) -> np.ndarray:
    """Mean over members of the binary entropy of P[seg1 > seg0] (nats)."""
    p = np.clip(_check_probabilities(probabilities), 1e-12, 1.0 - 1e-12)
    return (-(p * np.log(p) + (1.0 - p) * np.log(1.0 - p))).mean(axis=0)


def score_pairs(pairs: list[tuple[Segment, Segment]], model: PreferencePredictor, scheme: str) -> np.ndarray:
    """The score of each pair under ``scheme`` (``"disagreement"`` or ``"entropy"``)."""
    check_scheme(scheme)
    if scheme == "uniform":
        return np.full(len(pairs), np.nan)
    obs0 = np.stack([a.obs for a, _ in pairs])
    skills0 = np.stack([a.skills for a, _ in pairs])
    obs1 = np.stack([b.obs for _, b in pairs])
    skills1 = np.stack([b.skills for _, b in pairs])
    probabilities = model.preference_probabilities(obs0, skills0, obs1, skills1)
    return disagreement_scores(probabilities) if scheme == "disagreement" else entropy_scores(probabilities)


def top_pairs(pairs: list[tuple[Segment, Segment]], scores: np.ndarray, batch_size: int) -> list[Query]:
    """The ``batch_size`` highest-scoring distinct pairs, best first (ties keep pool order)."""
    chosen: list[Query] = []
    seen: set[str] = set()
    for i in np.argsort(-np.asarray(scores), kind="stable"):
        identity = pair_identity(*pairs[i])
        if identity in seen:
            continue
        seen.add(identity)
        chosen.append(Query(pairs[i][0], pairs[i][1], float(scores[i])))
        if len(chosen) == batch_size:
            break
    return chosen


def _fresh_pairs(
    buffer: SegmentBuffer, n: int, rng: np.random.Generator, exclude: Collection[str], tries: int = 10
) -> list[tuple[Segment, Segment]]:
    """Up to ``n`` distinct pairs never asked before (a few redraws per pair, then it gives up)."""
    pairs, seen = [], set(exclude)
    for _ in range(n):
        for _ in range(tries):
            pair = buffer.sample_pairs(1, rng)[0]
            identity = pair_identity(*pair)
            if identity not in seen and pair[0].key != pair[1].key:
                seen.add(identity)
                pairs.append(pair)
                break
    return pairs


def select_queries(
    buffer: SegmentBuffer,
    model: PreferencePredictor,
    batch_size: int,
    scheme: str = "disagreement",
    rng: np.random.Generator | None = None,
    pool_factor: int = 10,
    exclude: Collection[str] = (),
) -> list[Query]:
    """Draw up to ``batch_size`` queries from the buffer's recent episodes.

    Pairs are distinct, of two different segments, and not among ``exclude`` (the
    :func:`pair_identity` of the pairs asked before); with few segments fewer queries may come back.

    :param buffer: the segment buffer
    :param model: the reward ensemble (unused for uniform sampling)
    :param batch_size: queries wanted
    :param scheme: one of :data:`SAMPLING_SCHEMES`
    :param rng: randomness of the draws
    :param pool_factor: the pool holds ``pool_factor * batch_size`` uniform pairs
    :param exclude: identities of pairs already asked
    """
    check_scheme(scheme)
    if batch_size < 1 or pool_factor < 1:
        raise ValueError(f"batch_size and pool_factor must be >= 1, got {batch_size} and {pool_factor}.")
    rng = rng if rng is not None else np.random.default_rng()
    if scheme == "uniform":
        return [Query(a, b) for a, b in _fresh_pairs(buffer, batch_size, rng, exclude)]
    pool = _fresh_pairs(buffer, batch_size * pool_factor, rng, exclude)
    if not pool:
        return []
    return top_pairs(pool, score_pairs(pool, model, scheme), batch_size)
