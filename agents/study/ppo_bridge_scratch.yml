# Learning study (docs/learning.md): PPO from scratch on the bridge route, the on-board estimate,
# the speeds and winds of the benchmark's scenarios, and a band exit costing 0.5 per control
# step left (agents/sweeps/termination_cost.yml).
MaglevBridge-v1:
  n_envs: 8
  total_timesteps: 2000000
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
  policy: MlpPolicy
  n_steps: 512
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: {log_std_init: -1.0, net_arch: {pi: [128, 128], vf: [128, 128]}}
  env_kwargs:
    speed_kmh: [60.0, 140.0]
    wind_speed: [0.0, 25.0]
    observation: estimate
    termination_cost: 0.5
  # The same crossings at every evaluation: speeds and winds drawn once from these ranges.
  eval_env_kwargs: {speed_kmh: [60.0, 140.0], wind_speed: [0.0, 20.0]}
  eval_freq: 200000
  n_eval_episodes: 4
