"""The reward terms of the task, declared once for both paths.

The numpy path (``SuspensionTask.step``) returns the terms by name; the compiled one
(``physics._kernel._task_post``) writes them as the columns of its ``terms`` output, in the
order of :data:`REWARD_NAMES`, and reads its weights from the ``weights`` vector, in the order
of :data:`REWARD_WEIGHTS`. Both orders are derived here as constants (``TERM.gap`` is the gap
term's column, ``WEIGHT.w_gap`` its weight's place), so that the kernel indexes by name and a
new term adds no shape or index anywhere else. The formulas are in ``maglev_env.task``'s
docstring.
"""

from __future__ import annotations

from collections import namedtuple

# The terms reported in ``info`` (reward = their sum).
REWARD_NAMES = ("reward_comfort", "reward_gap", "reward_effort", "reward_termination")

# The TaskConfig fields the terms read, packed in this order for the compiled path.
REWARD_WEIGHTS = (
    "w_comfort",
    "w_comfort_lateral",
    "comfort_ref_m_s2",
    "w_gap",
    "w_effort",
    "termination_cost",
)

# Column of each term (the name without ``reward_``) and place of each weight: tuples of ints,
# which the compiled code holds as constants.
TERM = namedtuple("TermColumns", [n.removeprefix("reward_") for n in REWARD_NAMES])(
    *range(len(REWARD_NAMES))
)
WEIGHT = namedtuple("WeightPlaces", REWARD_WEIGHTS)(*range(len(REWARD_WEIGHTS)))
