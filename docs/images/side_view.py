"""Render the side view of ``MaglevBridge-v1`` used on the front page (docs/images/side_view.png).

    python docs/images/side_view.py

The passive vehicle (zero actions) at 100 km/h in a 20 m/s mean wind, seed 0, drawn by the
environment's ``render_mode="rgb_array"`` when it is near the middle of the main span.
"""

from pathlib import Path

import gymnasium
import matplotlib.image
import numpy as np

import maglev_env  # noqa: F401  (registers the environments)

OUT = Path(__file__).with_name("side_view.png")
STEPS = 1_600  # 16 s at 100 km/h: 100 m of approach, then 345 m of the 660 m bridge

env = gymnasium.make("MaglevBridge-v1", render_mode="rgb_array", speed_kmh=100, wind_speed=20)
env.reset(seed=0)
for _ in range(STEPS):
    env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    frame = env.render()  # every step: the cabin acceleration history under the side view
matplotlib.image.imsave(OUT, frame)
env.close()
print(f"wrote {OUT}")
