KitchenMicrowaveKettle-v0:
  alpha_init: 1.0
  batch_size: 256
  buffer_size: 1000000
  callback: sb3_skip.callbacks.TaskProgressCallback
  env_wrapper:
  - sb3_skip.wrappers.skill_env.SkillEnv:
      skills: /work/skills2/skills-oracle.pt
  gamma: 0.99
  gradient_steps: 1
  learning_rate: 0.0003
  learning_starts: 5000
  monitor_kwargs: dict(info_keywords=('is_success', 'subtasks_completed'))
  n_timesteps: 150000
  policy: PriorSACPolicy
  policy_kwargs: dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)
  skills: /work/skills2/skills-oracle.pt
  target_divergence: 5.0
  tau: 0.005
  train_freq: 1
