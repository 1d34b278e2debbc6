"""Preference-based reward learning over skills (SkiP's skill-execution phase).

Wang, Lee, Hakhamaneshi, Abbeel, Laskin. "Skill Preferences: Learning to Extract and Execute Robotic
Skills from Human Feedback" (SkiP), CoRL 2021. Lee, Smith, Abbeel. "PEBBLE: Feedback-Efficient
Interactive Reinforcement Learning via Relabeling Experience and Unsupervised Pre-training", ICML
2021. Lee, Smith, Dragan, Abbeel. "B-Pref: Benchmarking Preference-Based Reinforcement Learning",
NeurIPS 2021 Datasets and Benchmarks.

One idea per module:

- :mod:`.reward_model`: the ensemble r(s, z) and its Bradley-Terry training
- :mod:`.segments`: the query pool, segments of M skill transitions from the most recent complete episodes
- :mod:`.query`: uniform, disagreement and entropy query selection
- :mod:`.teachers`: the scripted teacher with B-Pref's noise models, and the human teacher
- :mod:`.reward_wrapper`: the env wrapper that rewards the agent with the learned reward only
- :mod:`.callback`: the SB3 callback running query sessions, training and relabelling
- :mod:`.subtask_classifier`: the ablation's learned sparse reward, a subtask-completion classifier
- :mod:`.sparse_reward`: the ablation's state query sampling, scripted teacher, wrapper and callback

The stores (queries, answers, state queries) and what they keep (:class:`Segment`, :class:`Episode`,
:class:`StateQuery`) live in :mod:`sb3_skip.feedback`, below this package; they are exported here too.
"""

from sb3_skip.common.lazy import lazy_getattr

#: Public names and their modules, imported on first access: the store and segments (all the
#: labelling app needs) load without torch.
_LAZY = {
    "PreferenceCallback": "sb3_skip.preferences.callback",
    "relabel_replay_buffer": "sb3_skip.preferences.callback",
    "SAMPLING_SCHEMES": "sb3_skip.preferences.query",
    "Query": "sb3_skip.preferences.query",
    "select_queries": "sb3_skip.preferences.query",
    "LearnedReward": "sb3_skip.preferences.reward_model",
    "PreferenceLabels": "sb3_skip.preferences.reward_model",
    "RewardEnsemble": "sb3_skip.preferences.reward_model",
    "TrainResult": "sb3_skip.preferences.reward_model",
    "PreferenceRewardWrapper": "sb3_skip.preferences.reward_wrapper",
    "Episode": "sb3_skip.feedback.segment",
    "EpisodeCollector": "sb3_skip.preferences.segments",
    "Segment": "sb3_skip.feedback.segment",
    "SegmentBuffer": "sb3_skip.preferences.segments",
    "kitchen_sim_state_from_obs": "sb3_skip.preferences.segments",
    "STAGE_TEACHERS": "sb3_skip.preferences.sparse_reward",
    "ScriptedStageTeacher": "sb3_skip.preferences.sparse_reward",
    "SparseRewardCallback": "sb3_skip.preferences.sparse_reward",
    "SparseRewardWrapper": "sb3_skip.preferences.sparse_reward",
    "StateQuery": "sb3_skip.feedback.state_store",
    "StateQueryStore": "sb3_skip.feedback.state_store",
    "sample_state_queries": "sb3_skip.preferences.sparse_reward",
    "PreferenceStore": "sb3_skip.feedback.preference_store",
    "StoredQuery": "sb3_skip.feedback.preference_store",
    "SubtaskClassifier": "sb3_skip.preferences.subtask_classifier",
    "SubtaskLabels": "sb3_skip.preferences.subtask_classifier",
    "TEACHER_NAMES": "sb3_skip.preferences.teachers",
    "TEACHER_PRESETS": "sb3_skip.preferences.teachers",
    "HumanTeacher": "sb3_skip.preferences.teachers",
    "PreferenceTeacher": "sb3_skip.preferences.teachers",
    "ScriptedPreferenceTeacher": "sb3_skip.preferences.teachers",
    "make_teacher": "sb3_skip.preferences.teachers",
}

__getattr__ = lazy_getattr(__name__, _LAZY)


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
