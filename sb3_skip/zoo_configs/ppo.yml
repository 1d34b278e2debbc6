# SB3 PPO acting in SkiP's skill space (no prior regularisation).
# n_timesteps counts SKILL steps (one skill = 10 env steps): 150,000 = 1.5M env steps (SkiP's budget).
# `sb3-skip train` fills `skills` (the env wrapper's and, for sac, the algorithm's) from --skills;
# null = the embedded default skills. Usable directly too:
#   python -m rl_zoo3.train --algo ALGO --env KitchenMicrowave-v0 --gym-packages sb3_skip \
#       --conf-file zoo_configs/ALGO.yml -f logs     (stock algorithms: tqc, td3, ppo)

KitchenMicrowave-v0:
  n_timesteps: 150000
  n_envs: 2
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]))"
  env_wrapper:
    - sb3_skip.wrappers.skill_env.SkillEnv:
        skills: null
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenKettle-v0:
  n_timesteps: 150000
  n_envs: 2
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]))"
  env_wrapper:
    - sb3_skip.wrappers.skill_env.SkillEnv:
        skills: null
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenMicrowaveKettle-v0:
  n_timesteps: 150000
  n_envs: 2
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]))"
  env_wrapper:
    - sb3_skip.wrappers.skill_env.SkillEnv:
        skills: null
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenKettleBottomBurner-v0:
  n_timesteps: 150000
  n_envs: 2
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]))"
  env_wrapper:
    - sb3_skip.wrappers.skill_env.SkillEnv:
        skills: null
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenMicrowaveKettleBottomBurner-v0:
  n_timesteps: 150000
  n_envs: 2
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]))"
  env_wrapper:
    - sb3_skip.wrappers.skill_env.SkillEnv:
        skills: null
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback

KitchenKettleBottomBurnerSlideCabinet-v0:
  n_timesteps: 150000
  n_envs: 2
  policy: 'MlpPolicy'
  n_steps: 512
  batch_size: 128
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]))"
  env_wrapper:
    - sb3_skip.wrappers.skill_env.SkillEnv:
        skills: null
  monitor_kwargs: "dict(info_keywords=('is_success', 'subtasks_completed'))"
  callback: sb3_skip.callbacks.TaskProgressCallback
