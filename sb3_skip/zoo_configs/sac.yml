# SkiP's prior-regularised SAC in skill space (docs/design.md section 6; `sb3-skip train --algo sac`).
# n_timesteps counts SKILL steps (one skill = 10 env steps): 150,000 = 1.5M env steps (SkiP's budget).
# `sb3-skip train` fills `skills` (the env wrapper's and, for sac, the algorithm's) from --skills;
# null = the embedded default skills. Usable directly too:
#   python -m rl_zoo3.train --algo ALGO --env KitchenMicrowave-v0 --gym-packages sb3_skip \
#       --conf-file zoo_configs/ALGO.yml -f logs     (stock algorithms: tqc, td3, ppo)
# target_divergence: the KL to the prior, in nats, that alpha holds the agent near (SPiRL's 5); `auto`
# uses the skills' measured prior_divergence (docs/design.md section 6), e.g. -params target_divergence:"'auto'".
# prior_std_scale: the prior's std times this, for the warm-up, the actor's start and the divergence: the
# default skills' prior is narrow (beta 1e-4), and at 1 the agent never found mk's kettle (docs/design.md section 6).
# buffer_size: n_timesteps, so a run within the budget never overwrites a row and trains as with any larger
# buffer (SB3 samples the filled rows only), in a seventh of the memory of 1M (observations are float64).

KitchenMicrowave-v0:
  n_timesteps: 150000
  policy: 'PriorSACPolicy'
  skills: null
  target_divergence: 5.0
  prior_std_scale: 2.0
  alpha_init: 1.0
  learning_rate: !!float 3e-4
  buffer_size: 150000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)"
  env_wrapper:
    - sb3_skip.wrappers.skill_env.SkillEnv:
        skills: null
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenKettle-v0:
  n_timesteps: 150000
  policy: 'PriorSACPolicy'
  skills: null
  target_divergence: 5.0
  prior_std_scale: 2.0
  alpha_init: 1.0
  learning_rate: !!float 3e-4
  buffer_size: 150000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)"
  env_wrapper:
    - sb3_skip.wrappers.skill_env.SkillEnv:
        skills: null
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenMicrowaveKettle-v0:
  n_timesteps: 150000
  policy: 'PriorSACPolicy'
  skills: null
  target_divergence: 5.0
  prior_std_scale: 2.0
  alpha_init: 1.0
  learning_rate: !!float 3e-4
  buffer_size: 150000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)"
  env_wrapper:
    - sb3_skip.wrappers.skill_env.SkillEnv:
        skills: null
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenKettleBottomBurner-v0:
  n_timesteps: 150000
  policy: 'PriorSACPolicy'
  skills: null
  target_divergence: 5.0
  prior_std_scale: 2.0
  alpha_init: 1.0
  learning_rate: !!float 3e-4
  buffer_size: 150000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)"
  env_wrapper:
    - sb3_skip.wrappers.skill_env.SkillEnv:
        skills: null
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenMicrowaveKettleBottomBurner-v0:
  n_timesteps: 150000
  policy: 'PriorSACPolicy'
  skills: null
  target_divergence: 5.0
  prior_std_scale: 2.0
  alpha_init: 1.0
  learning_rate: !!float 3e-4
  buffer_size: 150000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)"
  env_wrapper:
    - sb3_skip.wrappers.skill_env.SkillEnv:
        skills: null
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenKettleBottomBurnerSlideCabinet-v0:
  n_timesteps: 150000
  policy: 'PriorSACPolicy'
  skills: null
  target_divergence: 5.0
  prior_std_scale: 2.0
  alpha_init: 1.0
  learning_rate: !!float 3e-4
  buffer_size: 150000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)"
  env_wrapper:
    - sb3_skip.wrappers.skill_env.SkillEnv:
        skills: null
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback
