# The main job's expert settings (agents/schedules/wind4_route.yml): the expert configuration of
# agents/hyperparams/ppo_expert.yml with the same 4,096 samples per rollout from 64 members of 64
# steps and 4 epochs of minibatches of 1,024 instead of 10 of 512, so that one training process
# keeps 20,000 env steps/s and more on one thread (docs/performance.md, "Time to quality"). At
# equal steps it learns less than ppo_expert.yml; with 3M steps per expert, in less wall time,
# it learns more (docs/learning.md, "Held-out conditions").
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
