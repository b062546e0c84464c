# The main job (route14): a route schedule. On the rigid guideway four PPO experts (calm 0-3,
# light 0-6, moderate 5-14, strong 12-25 m/s; the calm one fading to the passive suspension over
# estimated winds of 8-14 m/s), blended by the estimated mean crosswind; the light, moderate and
# strong ones the best of three candidates each (seeds S, S + 1000, S + 2000) on 12 validation
# crossings of their own training ranges (agents/candidates.py); fast expert settings
# (agents/hyperparams/ppo_expert_fast.yml), 3M steps each. On the bridge route two linear
# residuals trained by ARS with paired crossings (agents.training.paired_ars,
# agents/hyperparams/ars.yml), with the on-board deck observer's channels and no shield, 9.6M
# steps each: one x0.3 on the LQG scheduled on the measured speed and the estimated wind, over
# winds of 0-14 m/s, alone below 12 m/s; one on skyhook over 12-25 m/s, anchored at 16 m/s and
# gated by the measured speed (its share goes to the first from 80 km/h on, all of it from
# 100 km/h), so trained at the speeds where it acts, 60-100 km/h. It runs with the on-board
# estimate's filter settled 10 s on each crossing's first sensor frame (run_with; its experts
# train from the zero start, and every controller of its benchmark starts alike). Chosen on
# the development grid: docs/learning.md, "Route schedules" to "Paired random search on the
# bridge" and "The skyhook residual at its own speeds".
#   python train.py --schedule agents/schedules/wind4_route.yml --seed 0 --out runs/wind4_route_seed0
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
      env_kwargs.speed_kmh: [60.0, 100.0]
      eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: [60.0, 100.0], wind_speed: [12.0, 25.0]}
scenarios: "bridge:100:20,bridge:60:0,bridge:140:10,bridge:100:30,ground:100:20,ground:60:0,ground:140:10,ground:100:30,ground:100:0"
