# Learning study (docs/learning.md): PPO from scratch on the ground, rewards normalised by
# VecNormalize but not clipped (clip_reward 10 caps a band exit at 10 standard deviations).
MaglevGround-v0: &ground
  n_envs: 8
  total_timesteps: 1000000
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, clip_reward: 1000000.0, gamma: 0.99}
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
  env_kwargs: {speed_kmh: 100.0, wind_speed: [0.0, 20.0], w_gap: 0.01, w_effort: 0.001}
  eval_env_kwargs: {speed_kmh: 100.0, wind_speed: 0.0}
  eval_freq: 100000
  n_eval_episodes: 3
MaglevBridge-v0:
  <<: *ground
  env_kwargs: {speed_kmh: [60.0, 140.0], wind_speed: [0.0, 25.0], w_gap: 0.01, w_effort: 0.001}
  eval_env_kwargs: {speed_kmh: 100.0, wind_speed: 20.0}
MaglevGround-v1: *ground
MaglevBridge-v1:
  <<: *ground
  env_kwargs: {speed_kmh: [60.0, 140.0], wind_speed: [0.0, 25.0], w_gap: 0.01, w_effort: 0.001}
  eval_env_kwargs: {speed_kmh: 100.0, wind_speed: 20.0}
