# A wind schedule of four PPO experts, from scratch on the on-board estimate behind the LQG
# shield (agents/hyperparams/ppo_expert.yml), each trained over the benchmark's speeds in its own
# band of mean wind so that the blend has an expert near every wind: calm air, light (0-6 m/s),
# moderate (5-14 m/s) and strong (12-25 m/s). Trained on the bridge route (approach, bridge,
# exit), so that every expert feels the deck, with the on-board deck observer's channels in its
# observation (TaskConfig.deck_observer, maglev_env.deck).
#   python train.py --schedule agents/schedules/wind4_deck.yml --seed 0 --out runs/wind4_deck_seed0
algo: ppo
env_id: MaglevBridge-v1
config: agents/hyperparams/ppo_expert.yml
total_timesteps: 1000000
schedule: {tau_s: 1.0}
experts:
  - name: calm
    anchor_ms: 1.0
    set:
      env_kwargs.deck_observer: true
      env_kwargs.wind_speed: 0.0
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: 100.0, wind_speed: 0.0}
  - name: light
    anchor_ms: 3.5
    set:
      env_kwargs.deck_observer: true
      env_kwargs.wind_speed: [0.0, 6.0]
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: [60.0, 140.0], wind_speed: [1.0, 6.0]}
      n_eval_episodes: 4
  - name: moderate
    anchor_ms: 9.0
    set:
      env_kwargs.deck_observer: true
      env_kwargs.wind_speed: [5.0, 14.0]
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: [60.0, 140.0], wind_speed: [5.0, 14.0]}
      n_eval_episodes: 4
  - name: strong
    anchor_ms: 18.0
    set:
      env_kwargs.deck_observer: true
      env_kwargs.wind_speed: [12.0, 25.0]
      eval_freq: 250000
      eval_env_kwargs: {observation: estimate, deck_observer: true, speed_kmh: [60.0, 140.0], wind_speed: [12.0, 25.0]}
      n_eval_episodes: 4
scenarios: "bridge:100:20,bridge:60:0,bridge:140:10,bridge:100:30,ground:100:20,ground:60:0,ground:140:10,ground:100:30,ground:100:0"
