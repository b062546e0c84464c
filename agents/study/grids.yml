# The scenario grids of the held-out study (docs/learning.md, "Held-out conditions"), fixed
# before any of its configurations was trained. Each is `python -m agents.benchmark --grid N
# --grid-seed SEED` (agents/benchmark/grid.py: ground and bridge in turn, 60-140 km/h, 0-25 m/s).
# Configurations are developed and compared on the development grid only; the held-out grid is
# run once per configuration that is reported, never to choose between settings. A fresh seed,
# drawn when the study ends, is reported beside it.
development: {n: 24, seed: 1}
heldout: {n: 24, seed: 8675309}
# Drawn on 2026-12-24 with secrets.randbelow(2**31), before any learned controller rode it.
fresh: {n: 24, seed: 1727103425}
# Drawn on 2026-12-24 with secrets.randbelow(2**31) for the paired-ARS bridge expert
# (docs/learning.md, "Paired random search on the bridge"), before any controller rode it:
# `fresh` had been ridden once, by the main job before it.
fresh2: {n: 24, seed: 1759944198}
# Drawn on 2026-12-24 with secrets.randbelow(2**31) for route14, the main job with the skyhook
# residual trained at its gate's speeds (docs/learning.md, "The skyhook residual at its own
# speeds"), before any controller rode it: `fresh2` had been ridden by route13.
fresh3: {n: 24, seed: 212218639}
