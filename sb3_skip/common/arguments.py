"""Command-line argument types shared by ``sb3-skip`` and the benchmark scripts (argparse only, no torch)."""

from __future__ import annotations

import argparse


def noise_std(text: str) -> float:
    """argparse type of an action noise's standard deviation: a number in [0, 1]."""
    value = float(text)
    if not 0 <= value <= 1:  # also refuses nan
        raise argparse.ArgumentTypeError(f"must be a standard deviation in [0, 1] (actions lie in [-1, 1]), got {text}")
    return value


def add_action_noise_argument(
    parser: argparse.ArgumentParser,
    default: float | None,
    help: str = "the demonstrations' action noise: the training dataset's (default: %(default)s)",
) -> None:
    """``--action-noise``: the Gaussian noise on the scripted expert's actions in fresh demonstrations.

    :param parser: the script's parser
    :param default: the noise when the option is not given (``DEMO_ACTION_NOISE``, or ``None`` to decide later)
    :param help: the option's help text
    """
    parser.add_argument("--action-noise", type=noise_std, default=default, help=help)


def subtask_pair(text: str) -> tuple[str, str]:
    """argparse type of an ordered pair of kitchen subtasks, ``FIRST,SECOND`` (two different ones)."""
    from sb3_skip.envs.kitchen import SUBTASKS

    pair = tuple(name.strip() for name in text.split(","))
    if len(pair) != 2 or not set(pair) <= set(SUBTASKS) or pair[0] == pair[1]:
        raise argparse.ArgumentTypeError(f"takes FIRST,SECOND, two different subtasks of {list(SUBTASKS)}; got {text!r}")
    return pair


class KeyValueDict(argparse.Action):
    """argparse action of RL Zoo's ``--env-kwargs KEY:VALUE ...``: a dict of Python literals.

    The zoo evaluates each value as Python; here only literals are taken (numbers, strings, lists,
    dicts, True / None), which is what a kitchen env's keyword arguments are.
    """

    def __call__(self, parser, namespace, values, option_string=None):
        import ast

        result = {}
        for item in values:
            key, sep, value = item.partition(":")
            if not sep or not key:
                parser.error(f"{option_string} takes KEY:VALUE items, e.g. \"subtasks:['kettle']\"; got {item!r}")
            try:
                result[key] = ast.literal_eval(value)
            except (ValueError, SyntaxError):
                parser.error(f"{option_string} {key}: {value!r} is not a Python literal (quote strings: \"{key}:'text'\")")
        setattr(namespace, self.dest, result)
