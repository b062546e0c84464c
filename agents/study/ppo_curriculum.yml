# Learning study (docs/learning.md): PPO from scratch on the ground, calm crossings first (the
# ride), then winds of 0-20 m/s (the gusts), from the same policy and normaliser.
MaglevGround-v1: &ground
  n_envs: 8
  total_timesteps: 1200000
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
  env_kwargs: {speed_kmh: 100.0, wind_speed: [0.0, 20.0], observation: estimate}
  stages:
    - {timesteps: 500000, env_kwargs: {wind_speed: 0.0}}
  # Calm and windy crossings (the wind drawn per crossing, the same crossings every time).
  eval_env_kwargs: {speed_kmh: 100.0, wind_speed: [0.0, 20.0]}
  eval_freq: 100000
  n_eval_episodes: 4
