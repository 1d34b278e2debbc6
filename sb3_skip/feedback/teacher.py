"""The teacher protocol: every source of feedback, simulated or a person, is asked the same way.

Three kinds of queries get answers (docs/design.md, section 10): trajectories (structured / noisy,
for skill extraction; :class:`~sb3_skip.feedback.trajectory_teacher.SourceTeacher`), segment pairs
(preferences; :class:`~sb3_skip.preferences.teachers.PreferenceTeacher`) and single states (the
stage, for the sparse-reward ablation; :class:`~sb3_skip.preferences.sparse_reward.ScriptedStageTeacher`).
Each teacher takes a batch of its queries and returns one answer per query, and names itself as
the annotator recorded with its answers in the stores. A teacher that answers later (a person in
the labelling app) returns None now and hands the answers over through :meth:`Teacher.collect`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, Generic, TypeVar

#: The kind of query a teacher answers (a trajectory, a segment pair, a state).
QueryT = TypeVar("QueryT")
#: The kind of answer it gives (a trajectory label, a preference, a stage).
AnswerT = TypeVar("AnswerT")


class Teacher(ABC, Generic[QueryT, AnswerT]):
    """Answers feedback queries of one kind; subclasses implement :meth:`answer_batch`.

    :ivar name: the annotator recorded with every answer (``"scripted"``, ``"human"``, ...)
    :ivar asynchronous: whether answers arrive later, through :meth:`collect` (True for a person)
    """

    name: str = "teacher"
    asynchronous: bool = False

    @abstractmethod
    def answer_batch(self, queries: Sequence[QueryT]) -> list[AnswerT | None]:
        """Answer queries in the order given, one answer each.

        :param queries: the queries, all of this teacher's kind
        :return: the answers; None where the teacher skipped a query or (an asynchronous teacher)
            has no answer yet
        """

    def collect(self) -> list[Any]:
        """Answers that arrived since the last call, for queries asked earlier (none by default)."""
        return []

    def state_dict(self) -> dict[str, Any]:
        """State to save with a resumable run (none by default)."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:  # noqa: B027  (a hook: nothing to restore by default)
        """Restore :meth:`state_dict`."""
