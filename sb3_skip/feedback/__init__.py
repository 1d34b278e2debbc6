"""Human feedback: the stores shared by trainers, people and simulated teachers, and what they keep.

One idea per module:

- :mod:`.database`: the SQLite base of every store (WAL, ``synchronous=FULL``, one transaction per write)
- :mod:`.labels`: trajectory labels (structured / noisy) and label requests, for skill extraction
- :mod:`.segment`: what a preference query shows, :class:`Segment` (cut from an :class:`Episode`)
- :mod:`.preference_store`: preference queries over segment pairs and their answers
- :mod:`.state_store`: the sparse-reward ablation's state queries and answered stages
- :mod:`.teacher`: the teacher protocol every teacher implements (a name, answers to a batch of queries)
- :mod:`.trajectory_teacher`: the simulated trajectory teacher

Data flows one way: this package imports neither torch nor :mod:`sb3_skip.preferences`, which
builds on it, so the labelling app (:mod:`sb3_skip.labelling`) reads and writes every store light.
"""

from sb3_skip.feedback.database import SQLiteStore
from sb3_skip.feedback.labels import LABELS, TrajectoryLabelStore
from sb3_skip.feedback.preference_store import LABEL_VALUES, PreferenceStore, StoredQuery, check_label
from sb3_skip.feedback.segment import Episode, Segment
from sb3_skip.feedback.state_store import StateQuery, StateQueryStore
from sb3_skip.feedback.teacher import Teacher
from sb3_skip.feedback.trajectory_teacher import SourceTeacher

__all__ = [
    "LABELS",
    "LABEL_VALUES",
    "Episode",
    "PreferenceStore",
    "SQLiteStore",
    "Segment",
    "SourceTeacher",
    "StateQuery",
    "StateQueryStore",
    "StoredQuery",
    "Teacher",
    "TrajectoryLabelStore",
    "check_label",
]
