"""Packaging for sb3-skip: Skill Preferences (SkiP, CoRL 2021) on Stable-Baselines3."""

import os

from setuptools import find_packages, setup

with open(os.path.join(os.path.dirname(__file__), "sb3_skip", "version.txt")) as f:
    __version__ = f.read().strip()

# A short description for the package index; the README is the repository's guide.
long_description = """
# sb3-skip

Skill Preferences (SkiP; Wang et al., CoRL 2021) for Stable-Baselines3: robot skills and rewards learned from
human feedback on the Franka kitchen. Skill extraction from a noisy offline dataset weighted by a teacher's
trajectory labels; a Gymnasium skill env and prior-regularised SAC acting in skill space, trained through RL Zoo;
a reward learned from preferences (an SB3 wrapper and callback); a labelling web app; the paper's baselines and a
benchmark grid. Install the CPU build of torch first (`pip install torch==2.13.0`), then this package;
`sb3-skip quickstart` runs SkiP end to end.
"""

setup(
    name="sb3_skip",
    version=__version__,
    description="Skill Preferences (SkiP): skills and rewards learned from human feedback, on Stable-Baselines3",
    long_description=long_description,
    long_description_content_type="text/markdown",
    packages=[package for package in find_packages() if package.startswith("sb3_skip")],
    package_data={"sb3_skip": ["version.txt", "py.typed", "assets/*.pt", "assets/*.md", "zoo_configs/*.yml",
                               "labelling/static/*"]},
    python_requires=">=3.10",
    install_requires=[
        "stable-baselines3>=2.3,<3",
        "sb3-contrib>=2.3,<3",
        "gymnasium>=1.0,<2",
        "gymnasium-robotics>=1.3,<2",
        # mujoco 3.12+ breaks FrankaKitchen-v1 of gymnasium-robotics 1.4.2 (get_joint_qpos assertion).
        "mujoco>=3.2,<3.12",
        # A range, not a pin: CI installs the CPU build torch==2.13.0 first, which satisfies it.
        "torch>=2.3",
        "minari[hdf5]>=0.5,<0.6",
        "numpy>=1.24",
        "tqdm",
        "rich",
        "tensorboard",
        "rl_zoo3>=2.3,<3",
        "imageio-ffmpeg",
        "matplotlib",
        # The labelling app (sb3-skip label).
        "fastapi>=0.110",
        "uvicorn>=0.29",
    ],
    extras_require={
        "test": [
            "pytest>=7",
            "pytest-timeout",
            # The labelling app's tests: the in-process API client and the browser test (it drives
            # Debian's chromium, installed by .ci/run; Playwright's own browsers are not needed).
            "httpx",
            "playwright",
            # Lint and format check of .ci/run; pinned, since the formatter's output moves between versions.
            "ruff==0.17.7",
        ],
        # `sb3-skip benchmark --ray-address ...`: the grid on a Ray cluster.
        "ray": ["ray>=2.9"],
    },
    entry_points={"console_scripts": ["sb3-skip=sb3_skip.cli.main:main"]},
    license="MIT",
    classifiers=[
        "Programming Language :: Python :: 3",
        "Topic :: Scientific/Engineering :: Artificial Intelligence",
    ],
)
