"""Preference-based reward learning over skills (SkiP's skill-execution phase).

Wang, Lee, Hakhamaneshi, Abbeel, Laskin. "Skill Preferences: Learning to Extract and Execute Robotic
Skills from Human Feedback" (SkiP), CoRL 2021. Lee, Smith, Abbeel. "PEBBLE: Feedback-Efficient
Interactive Reinforcement Learning via Relabeling Experience and Unsupervised Pre-training", ICML
2021. Lee, Smith, Dragan, Abbeel. "B-Pref: Benchmarking Preference-Based Reinforcement Learning",
NeurIPS 2021 Datasets and Benchmarks.

One idea per module:

- :mod:`.reward_model`: the ensemble r(s, z) and its Bradley-Terry training
- :mod:`.segments`: segments of M skill transitions from the most recent complete episodes
- :mod:`.query`: uniform, disagreement and entropy query selection
- :mod:`.teachers`: the scripted teacher with B-Pref's noise models, and the human teacher
- :mod:`.store`: the SQLite store of queries and answers shared with a labelling app
- :mod:`.reward_wrapper`: the env wrapper that rewards the agent with the learned reward only
- :mod:`.callback`: the SB3 callback running query sessions, training and relabelling
- :mod:`.subtask_classifier`: the ablation's learned sparse reward, a subtask-completion classifier
- :mod:`.sparse_reward`: the ablation's state queries, scripted teacher, store table, wrapper and callback
"""

from sb3_skip.preferences.callback import PreferenceCallback, relabel_replay_buffer
from sb3_skip.preferences.query import SAMPLING_SCHEMES, Query, select_queries
from sb3_skip.preferences.reward_model import LearnedReward, PreferenceLabels, RewardEnsemble, TrainResult
from sb3_skip.preferences.reward_wrapper import PreferenceRewardWrapper
from sb3_skip.preferences.segments import Episode, EpisodeCollector, Segment, SegmentBuffer, kitchen_sim_state_from_obs
from sb3_skip.preferences.sparse_reward import (
    STAGE_TEACHERS,
    ScriptedStageTeacher,
    SparseRewardCallback,
    SparseRewardWrapper,
    StateQuery,
    StateQueryStore,
    sample_state_queries,
)
from sb3_skip.preferences.store import PreferenceStore, StoredQuery
from sb3_skip.preferences.subtask_classifier import SubtaskClassifier, SubtaskLabels
from sb3_skip.preferences.teachers import (
    TEACHER_NAMES,
    TEACHER_PRESETS,
    HumanTeacher,
    PreferenceTeacher,
    ScriptedPreferenceTeacher,
    make_teacher,
)

__all__ = [
    "SAMPLING_SCHEMES",
    "STAGE_TEACHERS",
    "TEACHER_NAMES",
    "TEACHER_PRESETS",
    "Episode",
    "EpisodeCollector",
    "HumanTeacher",
    "LearnedReward",
    "PreferenceCallback",
    "PreferenceLabels",
    "PreferenceRewardWrapper",
    "PreferenceStore",
    "PreferenceTeacher",
    "Query",
    "RewardEnsemble",
    "ScriptedPreferenceTeacher",
    "ScriptedStageTeacher",
    "Segment",
    "SegmentBuffer",
    "SparseRewardCallback",
    "SparseRewardWrapper",
    "StateQuery",
    "StateQueryStore",
    "StoredQuery",
    "SubtaskClassifier",
    "SubtaskLabels",
    "TrainResult",
    "kitchen_sim_state_from_obs",
    "make_teacher",
    "relabel_replay_buffer",
    "sample_state_queries",
    "select_queries",
]
