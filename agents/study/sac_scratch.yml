# Learning study (docs/learning.md): SAC from scratch on the ground.
MaglevGround-v0: &ground
  n_envs: 4
  total_timesteps: 300000
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
  policy: MlpPolicy
  learning_rate: 3.0e-4
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 4
  gradient_steps: 4
  policy_kwargs: {log_std_init: -2.0, net_arch: [256, 256]}
  env_kwargs: {speed_kmh: 100.0, wind_speed: [0.0, 20.0], w_gap: 0.01, w_effort: 0.001}
  eval_env_kwargs: {speed_kmh: 100.0, wind_speed: 0.0}
  eval_freq: 50000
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
