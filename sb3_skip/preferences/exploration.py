"""RUNE's exploration bonus: the reward ensemble's disagreement, decayed, added to the learned reward.

Liang, Shu, Lee, Abbeel, "Reward Uncertainty for Exploration in Preference-based Reinforcement
Learning" (RUNE), ICLR 2022 (rll-research/rune, ``agent/sac_explore.py``): the critic's target uses
``r_hat + beta_t * r_int``, where ``r_hat`` is the ensemble's mean reward of a transition, ``r_int``
the standard deviation over its members, both stored and relabelled with the reward model, and
``beta_t = beta_0 (1 - rho)^t`` decays with the agent's steps (RUNE: beta_0 0.05, rho 1e-5 per env
step; one skill step is 10 env steps, so 1e-4 here keeps its horizon).

:class:`~sb3_skip.preferences.replay.PreferenceReplayBuffer` keeps ``r_int`` beside the learned
reward and adds ``beta_t * r_int`` to the rewards it samples, with the ``beta_t`` of the moment (set
by the preference callback every step), so relabelling and the decay never rewrite each other's
numbers. The preference callback puts that buffer in place of the algorithm's when training starts
(``exploration_bonus`` > 0), so any off-policy SB3 algorithm gets the bonus without a setting of its own.

The bonus interacts with PriorSAC's divergence term: both reward the agent for leaving what it knows
(the prior's skills, the reward model's certainty), and the bonus is >= 0, so with a large ``beta_0``
a transition's reward can rise above 0 and the offset's promise (terminating at success pays,
:mod:`sb3_skip.preferences.reward_model`) no longer holds early in training: keep ``beta_0`` small
against the reward's scale (members' tanh outputs, their std at most 1).
"""

from __future__ import annotations

#: The info key the reward wrapper puts a transition's ensemble disagreement under.
DISAGREEMENT_KEY = "reward_disagreement"


def bonus_scale(initial: float, decay: float, agent_steps: int) -> float:
    """RUNE's ``beta_t = beta_0 (1 - rho)^t``."""
    if not initial >= 0 or not 0 <= decay < 1:
        raise ValueError(f"The exploration bonus needs beta_0 >= 0 and 0 <= decay < 1, got {initial} and {decay}.")
    return float(initial * (1.0 - decay) ** agent_steps)
