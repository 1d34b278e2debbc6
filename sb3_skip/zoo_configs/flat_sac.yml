# The paper's *Flat Prior* baseline (docs/design.md section 9): SAC in the ATOMIC action space
# (9-dim joint velocities, true task reward) regularised toward a single-step Gaussian behaviour-
# cloning prior p(a|s) fitted to the expert data, target divergence delta = 1. No skill env wrapper.
# n_timesteps counts ENV steps (one action = one env step): 1.5M = SkiP's budget.
# `skills` is the flat prior, filled from --skills (required; there is no embedded flat prior):
#   sb3-skip extract --model flat --expert-only --weighting none --dataset data/kitchen-noisy-v0 --out flat.pt
#   sb3-skip train --algo flat_sac --env KitchenMicrowave-v0 --skills flat.pt
# Warm-up actions (learning_starts) are drawn from the prior, and the actor starts as a copy of it.

KitchenMicrowave-v0:
  n_timesteps: !!float 1.5e6
  policy: 'PriorSACPolicy'
  skills: null
  target_divergence: 1.0
  alpha_init: 1.0
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)"
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenKettle-v0:
  n_timesteps: !!float 1.5e6
  policy: 'PriorSACPolicy'
  skills: null
  target_divergence: 1.0
  alpha_init: 1.0
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)"
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenMicrowaveKettle-v0:
  n_timesteps: !!float 1.5e6
  policy: 'PriorSACPolicy'
  skills: null
  target_divergence: 1.0
  alpha_init: 1.0
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)"
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenKettleBottomBurner-v0:
  n_timesteps: !!float 1.5e6
  policy: 'PriorSACPolicy'
  skills: null
  target_divergence: 1.0
  alpha_init: 1.0
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)"
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenMicrowaveKettleBottomBurner-v0:
  n_timesteps: !!float 1.5e6
  policy: 'PriorSACPolicy'
  skills: null
  target_divergence: 1.0
  alpha_init: 1.0
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)"
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenKettleBottomBurnerSlideCabinet-v0:
  n_timesteps: !!float 1.5e6
  policy: 'PriorSACPolicy'
  skills: null
  target_divergence: 1.0
  alpha_init: 1.0
  learning_rate: !!float 3e-4
  buffer_size: 1000000
  batch_size: 256
  learning_starts: 10000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)"
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback
