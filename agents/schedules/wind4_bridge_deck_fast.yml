# The bridge route's experts: wind4_fast.yml's four wind regimes (fast expert settings,
# agents/hyperparams/ppo_expert_fast.yml) trained from scratch on the bridge route (approach, bridge,
# exit) with the on-board deck observer's channels (deck_observer: the deck's deflection and rate
# under each vertical magnet, maglev_env.deck), so that each expert feels the deck and sees a
# realisable signal of its motion. Meant for 3M steps per expert.
#   python train.py --schedule agents/schedules/wind4_bridge_deck_fast.yml --total-timesteps 3000000 --seed 0 --out runs/wind4_bridge_deck_fast_seed0
algo: ppo
env_id: MaglevBridge-v1
config: agents/hyperparams/ppo_expert_fast.yml
total_timesteps: 3000000
schedule: {tau_s: 1.0}
experts:
  - name: calm
    anchor_ms: 0.0
    set:
      env_kwargs.wind_speed: 0.0
      env_kwargs.deck_observer: true
      eval_freq: 500000
      eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: 100.0, wind_speed: 0.0}
  - name: light
    anchor_ms: 1.5
    set:
      env_kwargs.wind_speed: [0.0, 6.0]
      env_kwargs.deck_observer: true
      eval_freq: 500000
      eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: [60.0, 140.0], wind_speed: [1.0, 6.0]}
      n_eval_episodes: 4
  - name: moderate
    anchor_ms: 5.0
    set:
      env_kwargs.wind_speed: [5.0, 14.0]
      env_kwargs.deck_observer: true
      eval_freq: 500000
      eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: [60.0, 140.0], wind_speed: [5.0, 14.0]}
      n_eval_episodes: 4
  - name: strong
    anchor_ms: 18.0
    set:
      env_kwargs.wind_speed: [12.0, 25.0]
      env_kwargs.deck_observer: true
      eval_freq: 500000
      eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: [60.0, 140.0], wind_speed: [12.0, 25.0]}
      n_eval_episodes: 4
scenarios: "bridge:100:20,bridge:60:0,bridge:140:10,bridge:100:30"
