!!python/object/apply:collections.OrderedDict
- - - alpha_init
    - 1.0
  - - batch_size
    - 256
  - - buffer_size
    - 1000000
  - - callback
    - - sb3_skip.callbacks.TaskProgressCallback
      - sb3_skip.preferences.callback.PreferenceCallback:
          answer_poll_every: 500
          answer_wait_timeout: null
          first_session: null
          hidden: 256
          label_budget: 1000
          learning_rate: 0.0003
          max_episodes: 100
          max_epochs: 200
          min_answers: 0
          min_episodes: 2
          n_layers: 3
          n_members: 3
          pool_factor: 10
          query_batch: 128
          reward_model_path: /work/main/experiments/results/2026-12-24-brisk-skills-rl/kb-brisk-seed0-300k/preferences/sac_KitchenKettleBottomBurner-v0_seed0/reward_model.pt
          reward_offset: -1.0
          reward_seed: 0
          sampling: disagreement
          seed: 0
          segment_length: 5
          session_every: 3333
          state_dir: /work/main/experiments/results/2026-12-24-brisk-skills-rl/kb-brisk-seed0-300k/preferences/sac_KitchenKettleBottomBurner-v0_seed0
          subtasks:
          - kettle
          - bottom burner
          target_accuracy: 0.97
          task: KitchenKettleBottomBurner-v0
          teacher: scripted
          train_batch_size: 128
          verbose: 1
  - - env_wrapper
    - - sb3_skip.wrappers.skill_env.SkillEnv:
          skills: /work/main/experiments/results/2026-12-23-brisk-skills/skills-brisk-refit.pt
      - sb3_skip.preferences.reward_wrapper.PreferenceRewardWrapper:
          hidden: 256
          n_layers: 3
          n_members: 3
          reward_model_path: /work/main/experiments/results/2026-12-24-brisk-skills-rl/kb-brisk-seed0-300k/preferences/sac_KitchenKettleBottomBurner-v0_seed0/reward_model.pt
          reward_offset: -1.0
          seed: 0
  - - gamma
    - 0.99
  - - gradient_steps
    - 1
  - - learning_rate
    - 0.0003
  - - learning_starts
    - 5000
  - - monitor_kwargs
    - dict(info_keywords=('is_success', 'subtasks_completed'))
  - - n_timesteps
    - 150000
  - - policy
    - PriorSACPolicy
  - - policy_kwargs
    - dict(net_arch=dict(pi=[], qf=[256, 256, 256, 256, 256, 256]), activation_fn=nn.LeakyReLU)
  - - prior_std_scale
    - 2.0
  - - skills
    - /work/main/experiments/results/2026-12-23-brisk-skills/skills-brisk-refit.pt
  - - target_divergence
    - 5.0
  - - tau
    - 0.005
  - - train_freq
    - 1
