"""The labelling app: real human feedback for SkiP (``sb3-skip label --store labels.db``).

A local web app (FastAPI + uvicorn) that shows what the trainers have asked for: preference queries
(two skill segments' clips side by side, looping in sync; left / right / equal / can't tell) and
extraction labels (one trajectory's clip; structured / noisy). Answers go straight into the SQLite
stores the trainers read (:class:`~sb3_skip.feedback.preference_store.PreferenceStore`,
:class:`~sb3_skip.feedback.labels.TrajectoryLabelStore`), one transaction each, with the annotator.

One idea per module:

- :mod:`.instructions`: what "better" means for each task, shown with every query
- :mod:`.auth`: loopback binding, the access token, the annotator name
- :mod:`.clips`: clip ids, the clip cache, rendering clips headless from simulator states
- :mod:`.worker`: the background worker that renders the clips of open queries and requests
- :mod:`.requests`: requesting trajectory labels for a dataset's episodes
- :mod:`.export`: labels to CSV / JSON
- :mod:`.app`: the HTTP API and the static front end (``static/``)
- :mod:`.server`: running it (uvicorn, the worker process)
- :mod:`.benchmark`: clip rendering speed and answer latency
- :mod:`.demo`: demo queries from kitchen episodes, to try the app without a trainer

Prior art: rl-teacher (OpenAI, 2017) and Uni-RLHF (2024): pairwise clips, keyboard answers,
priorities, durable storage.
"""
