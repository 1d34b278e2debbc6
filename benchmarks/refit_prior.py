"""Refit a skill checkpoint's prior on another dataset, keeping its posterior and decoder.

Usage: python benchmarks/refit_prior.py --dataset DATA --out SKILLS.pt [--skills BASE.pt] [--steps 40000]
       [--batch-size 128] [--seed 0]

An experiment on SkiP's skill prior p(z | s_0) (Wang et al., CoRL 2021; SPiRL's prior, Pertsch et al.,
CoRL 2020): the prior is fitted to the detached posterior, so the skills themselves (posterior,
decoder, normaliser, skill box) need not come from the data the prior learns from. Skills of
uniform-order data are precise (every fidelity bound of the embedded default) but their prior never
goes from the microwave to the kettle; skills of chained-order data reach the kettle after the
microwave but miss fidelity bounds. This script keeps the base checkpoint's skills, draws a new prior
of the same kind (``prior_components``), and fits it on ``--dataset``'s windows encoded by the frozen
posterior, each window weighted by the base checkpoint's own classifier exactly as extraction does
(``--sampling weighted``: trajectories drawn in proportion to their score, importance-corrected). No
new labels: the classifier judges the new data's trajectories. RAdam, cosine decay to 0, one posterior
draw per window, as in extraction.

Written: a skill checkpoint whose posterior and decoder equal the base's tensor for tensor (checked
before saving), its ``prior_divergence`` measured on the new data, and ``info["prior_refit"]``.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import torch as th
from tqdm.auto import tqdm

from sb3_skip.data.dataset import load_offline_dataset
from sb3_skip.skills import SkillCheckpoint
from sb3_skip.skills.classifier import trajectory_scores
from sb3_skip.skills.defaults import default_skills_path
from sb3_skip.skills.extraction import SkillExtractor
from sb3_skip.skills.windows import WindowSampler


def window_batches(checkpoint: SkillCheckpoint, sampler: WindowSampler, rng: np.random.Generator, batch_size: int):
    """Yield (normalised states, actions, weights) batches drawn as extraction's weighted sampling draws them."""
    classifier = checkpoint.classifier
    if classifier is None:
        while True:
            states, actions, _ = sampler.sample(batch_size, rng)
            yield checkpoint.normalizer(states), actions, th.ones(batch_size)
    classifier_normalizer = checkpoint.classifier_normalizer or checkpoint.normalizer
    scores = trajectory_scores(classifier, sampler, classifier_normalizer)
    weights = np.maximum(scores, SkillExtractor.MIN_TRAJECTORY_WEIGHT)
    p = weights / weights.sum()
    while True:
        states, actions, chosen = sampler.sample(batch_size, rng, probabilities=p)
        with th.no_grad():
            w = classifier(classifier_normalizer(states), actions)
        yield checkpoint.normalizer(states), actions, w * th.as_tensor(1.0 / weights[chosen], dtype=th.float32)


def classifier_accuracy(checkpoint: SkillCheckpoint, sampler: WindowSampler) -> float | None:
    """Share of the new data's trajectories that the base classifier judges as their source says."""
    if checkpoint.classifier is None:
        return None
    scores = trajectory_scores(checkpoint.classifier, sampler, checkpoint.classifier_normalizer or checkpoint.normalizer)
    truth = np.array([source == "expert" for source in sampler.sources])
    return float(((scores > 0.5) == truth).mean())


def refit_prior(
    checkpoint: SkillCheckpoint,
    sampler: WindowSampler,
    steps: int,
    batch_size: int = 128,
    lr: float = 1e-3,
    seed: int = 0,
    progress: bool = True,
) -> SkillCheckpoint:
    """Replace ``checkpoint``'s prior by one fitted on ``sampler``'s windows; the rest is left as it is.

    :param checkpoint: the skills to keep (a skill model with a prior; modified in place and returned)
    :param sampler: the windows the new prior learns from
    :param steps: gradient steps
    :param batch_size: windows per step
    :param lr: RAdam's initial learning rate (cosine decay to 0 at ``steps``)
    :param seed: seeds the new prior's initialisation and the batches
    :param progress: show a progress bar
    """
    model = checkpoint.model
    if not hasattr(model, "prior"):
        raise ValueError("The checkpoint has no skill prior (a flat behaviour prior?); refit needs a skill model.")
    horizon = checkpoint.config.horizon
    th.manual_seed(seed)
    model.prior = type(model.prior)(checkpoint.config)
    optimizer = th.optim.RAdam(model.prior.parameters(), lr=lr)
    batches = window_batches(checkpoint, sampler, np.random.default_rng(seed), batch_size)
    model.eval()
    model.prior.train()
    for step in tqdm(range(steps), desc="prior", disable=not progress):
        for group in optimizer.param_groups:
            group["lr"] = 0.5 * lr * (1.0 + math.cos(math.pi * step / steps))
        states, actions, weights = next(batches)
        with th.no_grad():
            mean_q, log_std_q = model.posterior(states[:, :horizon], actions)
            z = mean_q + log_std_q.exp() * th.randn(mean_q.shape)
        divergence = model.prior.divergence(mean_q, log_std_q, z, states[:, 0])
        loss = (weights * divergence).sum() / weights.sum().clamp_min(1e-8)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    model.prior.eval()
    return checkpoint


def measured_divergence(checkpoint: SkillCheckpoint, sampler: WindowSampler, seed: int, batches: int = 20) -> float:
    """Mean KL(q || p) over the upper half of weighted windows, as extraction's ``prior_divergence``."""
    draw = window_batches(checkpoint, sampler, np.random.default_rng(seed + 1), 256)
    divergences, weights = [], []
    for _ in range(batches):
        states, actions, w = next(draw)
        with th.no_grad():
            mean_q, log_std_q = checkpoint.model.posterior(states[:, : checkpoint.config.horizon], actions)
        divergences.append(checkpoint.model.prior_divergence(mean_q, log_std_q, states[:, 0]))
        weights.append(w)
    divergences, weights = th.cat(divergences).numpy(), th.cat(weights).numpy()
    return float(divergences[weights >= np.quantile(weights, 0.5)].mean())


def _skill_tensors(checkpoint: SkillCheckpoint) -> dict[str, th.Tensor]:
    return {k: v.clone() for k, v in checkpoint.model.state_dict().items() if not k.startswith("prior.")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--skills", default=None, help="base skill checkpoint (default: the embedded one)")
    parser.add_argument("--dataset", required=True, help="dataset folder the new prior learns from")
    parser.add_argument("--out", required=True, help="skill checkpoint to write")
    parser.add_argument("--steps", type=int, default=40_000)
    parser.add_argument("--batch-size", type=int, default=128)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.steps < 1 or args.batch_size < 1:
        parser.error("--steps and --batch-size must be >= 1")

    base = Path(args.skills) if args.skills else default_skills_path()
    checkpoint = SkillCheckpoint.load(base)
    dataset = load_offline_dataset(args.dataset)
    sampler = WindowSampler(list(dataset), checkpoint.config.horizon)
    before = _skill_tensors(checkpoint)
    accuracy = classifier_accuracy(checkpoint, sampler)
    start = time.perf_counter()
    refit_prior(checkpoint, sampler, args.steps, args.batch_size, args.lr, args.seed)
    seconds = time.perf_counter() - start
    after = _skill_tensors(checkpoint)
    if before.keys() != after.keys() or not all(th.equal(before[k], after[k]) for k in before):
        raise RuntimeError("The posterior or decoder changed during the prior's refit; nothing written.")
    old_divergence = checkpoint.prior_divergence
    checkpoint.prior_divergence = measured_divergence(checkpoint, sampler, args.seed)
    checkpoint.info = {
        **checkpoint.info,
        "prior_refit": {
            "base_skills": str(args.skills or "embedded default"),
            "dataset": str(args.dataset),
            "episodes": len(sampler),
            "steps": args.steps,
            "batch_size": args.batch_size,
            "lr": args.lr,
            "seed": args.seed,
            "classifier_accuracy": accuracy,
            "base_prior_divergence": old_divergence,
            "seconds": seconds,
        },
    }
    checkpoint.save(args.out)
    print(
        f"wrote {args.out}: prior refitted on {len(sampler)} trajectories of {args.dataset} in {seconds:.0f} s "
        f"({args.steps} steps); base classifier on them {accuracy if accuracy is None else f'{accuracy:.1%}'}; "
        f"prior_divergence {checkpoint.prior_divergence:.2f} nats (base {old_divergence})"
    )


if __name__ == "__main__":
    main()
