# Preference-based reward learning over skills (SkiP's skill execution; docs/design.md sections 7-8).
# Not a zoo config of its own: `sb3-skip train --reward preferences --teacher T --label-budget N`
# merges these settings into the algorithm's packaged entry (sac.yml, tqc.yml, td3.yml, atomic_sac.yml, flat_sac.yml): it adds
#   env_wrapper: ... + sb3_skip.preferences.reward_wrapper.PreferenceRewardWrapper (learned reward only)
#   callback:    ... + sb3_skip.preferences.callback.PreferenceCallback (sessions, training, relabelling)
# `default` applies to every task; `atomic` overrides it for algorithms acting in the atomic action
# space (no skill env: atomic_sac, flat_sac); a block named after an env id overrides some keys of both.
# Step counts are agent steps (skill steps: one skill = 10 env steps), like n_timesteps.
# --label-budget, --query-batch, --session-every, --first-session, --sampling, --pseudo-labels,
# --crop and --exploration-bonus override the values here.
# `sparse_reward` (below) holds the settings of the sparse-reward ablation, `--reward sparse`.

default:
  label_budget: 1000        # queries that may be asked in all (skipped ones count); the paper: 300-1k
  query_batch: 128          # queries per session (PEBBLE / SkiP; SkiP3x: 384)
  session_every: 3333       # = 33,330 env steps (about 46 sessions over 1.5M env steps)
  first_session: null       # null = the algorithm's learning_starts (after the prior warm-up)
  sampling: disagreement    # uniform | disagreement | entropy (top batch of a pool of pool_factor x batch)
  pool_factor: 10
  segment_length: 5         # M skill transitions = 50 env steps
  max_episodes: 100         # the query pool: the most recent complete episodes
  max_epochs: 200           # reward-model epochs per session at most ...
  target_accuracy: 0.97     # ... stopping once the training accuracy exceeds this
  train_batch_size: 128
  n_members: 3              # reward ensemble: 3 MLPs r(s, z), 3 x 256, LeakyReLU, tanh output
  hidden: 256
  n_layers: 3
  learning_rate: !!float 3e-4
  reward_seed: 0            # the initial (unlabelled) reward model, identical in every env process
  reward_offset: -1.0       # RL reward = ensemble mean - 1 <= 0, so that terminating at success pays
                            # (preferences fix r only up to a constant; sb3_skip/preferences/reward_model.py)
  min_episodes: 2           # a session waits until this many complete episodes are in the pool
  # A teacher that answers later (human, through the labelling app): training never waits for it,
  # except, if min_answers > 0, once at the first session (at most answer_wait_timeout seconds).
  answer_poll_every: 500    # agent steps between looks at the store for new answers
  min_answers: 0
  answer_wait_timeout: null
  verbose: 1                # one line per session
  # SURF (Park et al., ICLR 2022; sb3_skip/preferences/semi_supervised.py), off by default:
  pseudo_label_threshold: null  # e.g. 0.99: also train on each member's own confident labels of unlabelled pairs
  pseudo_label_weight: 1.0      # their loss's weight (SURF's lambda_u)
  unlabelled_ratio: 10          # unlabelled pairs drawn into their pool per query asked (SURF's inv_label_ratio)
  unlabelled_batch_ratio: 1     # pooled pairs per labelled pair in a training batch (SURF's mu)
  crop: 0                       # temporal cropping: up to this many skill transitions cut from a segment (e.g. 2)
  # RUNE (Liang et al., ICLR 2022; sb3_skip/preferences/exploration.py), off by default:
  exploration_bonus: 0.0        # beta_0: sampled rewards add beta_t x the ensemble's std of r(s, z) (RUNE: 0.05)
  exploration_decay: !!float 1e-4  # beta_t = beta_0 (1 - decay)^t, t in agent steps (RUNE's 1e-5 per env step)
  # QPA (Hu et al., ICLR 2024; sb3_skip/preferences/replay.py), off by default; QPA's queries are
  # sampling: uniform with max_episodes: 10 (its policy-aligned query pool):
  hybrid_replay_share: 0.0      # share of each RL batch from the most recent transitions (QPA: 0.5)
  hybrid_replay_steps: 200      # ... of the last this many agent steps (about 10 episodes of 20 skills)

# The Atomic Preferences (PEBBLE) baseline: agent steps are env steps, so the skill-step counts
# above are x10; a segment is 50 consecutive atomic transitions r(s, a), as long as SkiP's.
atomic:
  segment_length: 50        # atomic transitions = 50 env steps
  session_every: 33330      # env steps (as SkiP's 3333 skill steps)
  answer_poll_every: 5000

# The paper's ablation "SkiP with a learned sparse subtask-completion reward" (`--reward sparse`):
# the same loop and label budget, but a label is ONE state and its stage (leading subtasks completed,
# the scripted teacher reads it from the env), a classifier ensemble learns p(subtask i done | s), and
# a skill transition s -> s' earns max(0, stage(s') - stage(s)) (1 per newly completed subtask).
# It merges SparseRewardWrapper + SparseRewardCallback (sb3_skip/preferences/sparse_reward.py).
# `default` does not apply; `atomic` and the env id blocks override the keys listed here.
sparse_reward:
  label_budget: 1000        # states that may be queried in all: as many labels as the preference runs
  query_batch: 128          # states per session
  session_every: 3333       # agent steps between sessions, as for preferences
  first_session: null       # null = the algorithm's learning_starts
  end_share: 0.5            # share of queries on an episode's last state (where completions are), else
                            # the state after a uniform skill of a recent episode
  max_episodes: 100         # the query pool: the most recent complete episodes
  max_epochs: 200           # classifier epochs per session at most ...
  target_accuracy: 0.97     # ... stopping once the balanced training stage accuracy exceeds this
  train_batch_size: 128
  n_members: 3              # classifier ensemble: 3 MLPs over s, 3 x 256, LeakyReLU, one sigmoid per subtask
  hidden: 256
  n_layers: 3
  learning_rate: !!float 1e-3  # few labels, sharp boundaries: 3e-4 underfitted hand-made data in 150 epochs
  reward_seed: 0            # the initial classifier (rewards nothing), identical in every env process
  min_episodes: 2
  verbose: 1

# Per task: m, k and mk reach the success of 1,000 labels with 150 and 200 on every seed (5 sessions,
# all asked by 183k env steps; benchmarks/results/labels/); the three chained tasks keep 1,000.
KitchenMicrowave-v0:
  label_budget: 150
  query_batch: 30
KitchenKettle-v0:
  label_budget: 200
  query_batch: 40
KitchenMicrowaveKettle-v0:
  label_budget: 200
  query_batch: 40
KitchenKettleBottomBurner-v0: {}
KitchenMicrowaveKettleBottomBurner-v0: {}
KitchenKettleBottomBurnerSlideCabinet-v0: {}
