"""Collection throughput: the same episodes collected with 1 and with 2 worker processes.

Usage: python benchmarks/bench_collect.py [--expert 24] [--random 24]

Both runs happen in this process one after the other and produce identical episodes (seeds do
not depend on the worker count), so the ratio is the parallel speed-up. The full default dataset
is timed with the CLI instead:
``/usr/bin/time -v sb3-skip collect --out data/kitchen-noisy-v0`` (see docs/benchmarks.md, Collection).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

from sb3_skip.data.collect import collect_episodes  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--expert", type=int, default=24)
    parser.add_argument("--random", type=int, default=24)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    timings = {}
    for workers in (1, 2):
        start = time.perf_counter()
        records = collect_episodes(args.expert, args.random, workers=workers, seed=args.seed, progress=False)
        timings[workers] = time.perf_counter() - start
        steps = sum(len(r) for r in records)
        print(
            f"{workers} worker(s): {args.expert} expert + {args.random} random episodes, {steps} steps in "
            f"{timings[workers]:.1f} s ({steps / timings[workers]:.0f} steps/s)"
        )
    print(f"speed-up with 2 workers: {timings[1] / timings[2]:.2f}x")


if __name__ == "__main__":
    main()
