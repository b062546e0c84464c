# wind4.yml with the throughput candidate of the expert settings (agents/hyperparams/ppo_expert_fast.yml:
# 64 members of 64 steps, 4 epochs of 1,024; the same 4,096 samples a rollout). wind4.yml:
# A wind schedule of four PPO experts, from scratch on the on-board estimate behind the LQG
# shield (agents/hyperparams/ppo_expert.yml), each trained over the benchmark's speeds in its own
# band of mean wind so that the blend has an expert near every wind: calm air, light (0-6 m/s),
# moderate (5-14 m/s) and strong (12-25 m/s). Trained on the ground route, as wind.yml.
# Anchors: the calm expert, trained in still air, acts alone only there (at 2 m/s it is louder
# than passive), the light one from 1.5 m/s, the moderate one from 5 m/s; chosen on the
# development grid (docs/learning.md, "Held-out conditions": anchors 1 / 3.5 / 9 / 18 before).
#   python train.py --schedule agents/schedules/wind4_fast.yml --seed 0 --out runs/wind4_fast_seed0
algo: ppo
env_id: MaglevGround-v1
config: agents/hyperparams/ppo_expert_fast.yml
total_timesteps: 1000000
schedule: {tau_s: 1.0}
experts:
  - name: calm
    anchor_ms: 0.0
    set:
      env_kwargs.wind_speed: 0.0
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, speed_kmh: 100.0, wind_speed: 0.0}
  - name: light
    anchor_ms: 1.5
    set:
      env_kwargs.wind_speed: [0.0, 6.0]
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, speed_kmh: [60.0, 140.0], wind_speed: [1.0, 6.0]}
      n_eval_episodes: 4
  - name: moderate
    anchor_ms: 5.0
    set:
      env_kwargs.wind_speed: [5.0, 14.0]
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, speed_kmh: [60.0, 140.0], wind_speed: [5.0, 14.0]}
      n_eval_episodes: 4
  - name: strong
    anchor_ms: 18.0
    set:
      env_kwargs.wind_speed: [12.0, 25.0]
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, speed_kmh: [60.0, 140.0], wind_speed: [12.0, 25.0]}
      n_eval_episodes: 4
scenarios: "bridge:100:20,bridge:60:0,bridge:140:10,bridge:100:30,ground:100:20,ground:60:0,ground:140:10,ground:100:30,ground:100:0"
