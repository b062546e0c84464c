# A throughput candidate of the expert configuration (agents/hyperparams/ppo_expert.yml): the
# same 4,096 samples per rollout from 64 members of 64 steps, 4 epochs of minibatches of 1,024
# instead of 10 of 512. Measured for speed only (docs/performance.md, "Where the main job's
# training time goes"); whether it learns as well is not known.
MaglevGround-v1: &expert
  n_envs: 64
  total_timesteps: 1000000
  normalize: {norm_obs: true, norm_reward: true, clip_obs: 10.0, gamma: 0.99}
  policy: MlpPolicy
  n_steps: 64
  batch_size: 1024
  n_epochs: 4
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: {log_std_init: -1.0, net_arch: {pi: [128, 128], vf: [128, 128]}}
  env_kwargs: {observation: estimate, speed_kmh: [60.0, 140.0], wind_speed: [0.0, 20.0]}
  eval_env_kwargs: {observation: estimate, speed_kmh: 100.0, wind_speed: 0.0}
  eval_freq: 100000
  n_eval_episodes: 3
  shield: lqg
MaglevBridge-v1: *expert
