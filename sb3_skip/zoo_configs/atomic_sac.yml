# RL Zoo hyperparameters for SkiP's kitchen tasks in the ATOMIC action space (9-dim joint
# velocities): SB3 SAC, no skills. n_timesteps counts ENV steps (one action = one env step):
# 1.5M = SkiP's budget (SkiP's own configs count skill steps, 150,000 x 10 env steps).
# - The plain-RL reference (true reward, the paper: fails on these tasks), usable directly too
#   (the ids are registered by --gym-packages sb3_skip):
#     python -m rl_zoo3.train --algo sac --env KitchenMicrowave-v0 --gym-packages sb3_skip \
#         --conf-file zoo_configs/atomic_sac.yml -f logs
# - The paper's *Atomic Preferences* baseline (PEBBLE): the actor pre-trained by behaviour cloning on
#   the dataset's expert transitions (BehaviourCloningCallback; `dataset` filled from --bc-dataset,
#   null = no pre-training), preferences over 50-env-step atomic segments (preferences.yml, block
#   `atomic`), reward model r(s, a) over the atomic action:
#     sb3-skip train --algo atomic_sac --env KitchenMicrowave-v0 --reward preferences \
#         --teacher scripted --label-budget 1000 --bc-dataset data/kitchen-noisy-v0

KitchenMicrowave-v0:
  n_timesteps: !!float 1.5e6
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[256, 256])"
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback:
    - sb3_skip.callbacks.TaskProgressCallback
    - sb3_skip.algos.behaviour_cloning.BehaviourCloningCallback:
        dataset: null             # --bc-dataset
        gradient_steps: 10000     # --bc-steps; Adam steps before the first env step
        batch_size: 256
        learning_rate: !!float 1e-3
        target_log_std: -2.0      # pre-tanh log-std the actor is pulled toward (std 0.14)

KitchenKettle-v0:
  n_timesteps: !!float 1.5e6
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[256, 256])"
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback:
    - sb3_skip.callbacks.TaskProgressCallback
    - sb3_skip.algos.behaviour_cloning.BehaviourCloningCallback:
        dataset: null             # --bc-dataset
        gradient_steps: 10000     # --bc-steps; Adam steps before the first env step
        batch_size: 256
        learning_rate: !!float 1e-3
        target_log_std: -2.0      # pre-tanh log-std the actor is pulled toward (std 0.14)

KitchenMicrowaveKettle-v0:
  n_timesteps: !!float 1.5e6
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[256, 256])"
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback:
    - sb3_skip.callbacks.TaskProgressCallback
    - sb3_skip.algos.behaviour_cloning.BehaviourCloningCallback:
        dataset: null             # --bc-dataset
        gradient_steps: 10000     # --bc-steps; Adam steps before the first env step
        batch_size: 256
        learning_rate: !!float 1e-3
        target_log_std: -2.0      # pre-tanh log-std the actor is pulled toward (std 0.14)

KitchenKettleBottomBurner-v0:
  n_timesteps: !!float 1.5e6
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[256, 256])"
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback:
    - sb3_skip.callbacks.TaskProgressCallback
    - sb3_skip.algos.behaviour_cloning.BehaviourCloningCallback:
        dataset: null             # --bc-dataset
        gradient_steps: 10000     # --bc-steps; Adam steps before the first env step
        batch_size: 256
        learning_rate: !!float 1e-3
        target_log_std: -2.0      # pre-tanh log-std the actor is pulled toward (std 0.14)

KitchenMicrowaveKettleBottomBurner-v0:
  n_timesteps: !!float 1.5e6
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[256, 256])"
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback:
    - sb3_skip.callbacks.TaskProgressCallback
    - sb3_skip.algos.behaviour_cloning.BehaviourCloningCallback:
        dataset: null             # --bc-dataset
        gradient_steps: 10000     # --bc-steps; Adam steps before the first env step
        batch_size: 256
        learning_rate: !!float 1e-3
        target_log_std: -2.0      # pre-tanh log-std the actor is pulled toward (std 0.14)

KitchenKettleBottomBurnerSlideCabinet-v0:
  n_timesteps: !!float 1.5e6
  policy: 'MlpPolicy'
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  ent_coef: 'auto'
  policy_kwargs: "dict(net_arch=[256, 256])"
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback:
    - sb3_skip.callbacks.TaskProgressCallback
    - sb3_skip.algos.behaviour_cloning.BehaviourCloningCallback:
        dataset: null             # --bc-dataset
        gradient_steps: 10000     # --bc-steps; Adam steps before the first env step
        batch_size: 256
        learning_rate: !!float 1e-3
        target_log_std: -2.0      # pre-tanh log-std the actor is pulled toward (std 0.14)
