# route10, the main job before route14 (wind4_route.yml): its bridge experts trained by PPO.
# A route schedule (maglev_env.control.schedule.ScheduleSpec routes): on the rigid guideway four
# ground experts (calm 0-3, light 0-6, moderate 5-14, strong 12-25 m/s; the calm one trained over
# 0-3 m/s rather than still air, and fading to the passive suspension over estimated winds of
# 8-14 m/s, so that it is not louder than passive when it acts alone in wind), blended by the
# estimated mean crosswind; on the bridge route a residual PPO policy on the LQG scheduled on the
# measured speed and the estimated wind (base lqg-scheduled, residual_scale 0.3), with the
# on-board deck observer's channels, trained there over winds of 0-14 m/s without a shield (the
# LQG shield's band would hold the scheduled LQG below the gaps it uses at 120-140 km/h), alone
# below 12 m/s, blended above it with a residual on skyhook trained over 12-25 m/s, anchored at
# 16 m/s and gated by the measured speed (its share goes to the first one from 80 km/h on, all
# of it from 100 km/h: skyhook is the better base in strong wind at low speed only). The light,
# moderate and strong ground experts train three candidates each (seeds S, S + 1000, S + 2000)
# and keep the one with the best return on 12 validation crossings of their own training ranges
# (agents/candidates.py). Fast expert settings
# (agents/hyperparams/ppo_expert_fast.yml), 3M steps per expert. Chosen on the development grid
# (docs/learning.md, "Route schedules", "Seeds, selection and the bridge expert" and
# "Candidates on the ground", "Strong wind on the bridge"). It runs with the on-board estimate's
# filter settled 10 s on each crossing's first sensor frame (run_with: the estimate of a vehicle
# that has ridden in the same wind before; its experts train from the zero start, and every
# controller of its benchmark starts alike): docs/learning.md, "Fades and robustness".
#   python train.py --schedule agents/schedules/wind4_route_ppo.yml --seed 0 --out runs/wind4_route_ppo_seed0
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
    set:
      env_kwargs.wind_speed: [0.0, 14.0]
      env_kwargs.deck_observer: true
      base: lqg-scheduled
      residual_scale: 0.3
      shield: null
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: [60.0, 140.0], wind_speed: [0.0, 14.0]}
      n_eval_episodes: 12
  - name: sky
    anchor_ms: 16.0
    route: bridge
    speed_gate_kmh: [80.0, 100.0]
    set:
      env_kwargs.wind_speed: [12.0, 25.0]
      env_kwargs.deck_observer: true
      base: skyhook
      residual_scale: 0.3
      shield: null
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: [60.0, 140.0], wind_speed: [12.0, 25.0]}
      n_eval_episodes: 12
scenarios: "bridge:100:20,bridge:60:0,bridge:140:10,bridge:100:30,ground:100:20,ground:60:0,ground:140:10,ground:100:30,ground:100:0"
