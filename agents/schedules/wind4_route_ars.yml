# The main job's route schedule (wind4_route.yml) with both bridge experts trained by ARS with
# paired crossings (agents.training.paired_ars, agents/hyperparams/ars.yml): a linear residual
# x0.3 on the scheduled LQG over winds of 0-14 m/s and one on skyhook over 12-25 m/s behind the
# same speed gate, 9.6M steps each, with the deck observer's channels, no shield; the four ground
# experts are wind4_route.yml's. docs/learning.md, "Paired random search on the bridge".
#   python train.py --schedule agents/schedules/wind4_route_ars.yml --seed 0 --out runs/wind4_route_ars_seed0
algo: ppo
env_id: MaglevGround-v1
config: agents/hyperparams/ppo_expert_fast.yml
total_timesteps: 3000000
schedule: {tau_s: 1.0}
run_with: {estimator_settle_s: 10.0}
experts:
  - name: calm
    anchor_ms: 0.0
    route: ground
    fade_ms: [8.0, 14.0]
    set:
      env_kwargs.wind_speed: [0.0, 3.0]
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, speed_kmh: 100.0, wind_speed: 0.0}
  - name: light
    candidates: 3
    anchor_ms: 1.5
    route: ground
    set:
      env_kwargs.wind_speed: [0.0, 6.0]
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, speed_kmh: [60.0, 140.0], wind_speed: [1.0, 6.0]}
      n_eval_episodes: 4
  - name: moderate
    candidates: 3
    anchor_ms: 5.0
    route: ground
    set:
      env_kwargs.wind_speed: [5.0, 14.0]
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, speed_kmh: [60.0, 140.0], wind_speed: [5.0, 14.0]}
      n_eval_episodes: 4
  - name: strong
    candidates: 3
    anchor_ms: 18.0
    route: ground
    set:
      env_kwargs.wind_speed: [12.0, 25.0]
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, speed_kmh: [60.0, 140.0], wind_speed: [12.0, 25.0]}
      n_eval_episodes: 4
  - name: bridge
    anchor_ms: 12.0
    route: bridge
    algo: ars
    total_timesteps: 9600000
  - name: sky
    anchor_ms: 16.0
    route: bridge
    speed_gate_kmh: [80.0, 100.0]
    algo: ars
    total_timesteps: 9600000
    set:
      base: skyhook
      env_kwargs.wind_speed: [12.0, 25.0]
      eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: [60.0, 140.0], wind_speed: [12.0, 25.0]}
scenarios: "bridge:100:20,bridge:60:0,bridge:140:10,bridge:100:30,ground:100:20,ground:60:0,ground:140:10,ground:100:30,ground:100:0"
