"""maglev_env: coupled maglev vehicle / suspension bridge / gusty wind simulator.

The physics follows Kwon, Lee, Moon and Kim (2008), "Dynamic interaction analysis of urban transit
maglev vehicle and guideway suspension bridge subjected to gusty wind", Engineering Structures 30,
3445-3456.

Layout: ``maglev_env.physics`` is the simulator (numpy and scipy only); ``maglev_env.config``
(the task's configuration and observation channels), ``maglev_env.task`` and
``maglev_env.estimation`` the control task (observation, reward, termination, the on-board
estimate) and ``maglev_env.control`` the classical controllers, the residual base and the
shield, all free of gymnasium too; ``maglev_env.envs`` the Gymnasium environments (registered
on import: ``MaglevBridge-v1``, ``MaglevGround-v1`` and their first versions, ``-v0``);
``maglev_env.studies`` the paper's reproduction and the speed bench; ``maglev_env.cli`` the
command line. The compiled step runs on one thread unless :func:`set_num_threads` (or the
``MAGLEV_ENV_THREADS`` environment variable) asks for more.
"""

from .config import TaskConfig
from .control.shield import ShieldSpec
from .envs import (
    ENV_IDS,
    MaglevBridgeEnv,
    MaglevBridgeVectorEnv,
    MaglevGroundEnv,
    register_envs,
)
from .physics._kernel import get_num_threads, set_num_threads
from .physics.bridge import BridgeFileError, ModalBridge, paper_bridge
from .physics.params import (
    UTM01,
    DeckParams,
    PaperBridgeParams,
    VehicleAeroParams,
    VehicleParams,
)
from .physics.simulate import CASES, Crossing, CrossingResult, Scenario, SimulationConfig, simulate

__version__ = "0.1.0"

register_envs()

__all__ = [
    "CASES",
    "ENV_IDS",
    "UTM01",
    "BridgeFileError",
    "Crossing",
    "CrossingResult",
    "DeckParams",
    "MaglevBridgeEnv",
    "MaglevBridgeVectorEnv",
    "MaglevGroundEnv",
    "ModalBridge",
    "PaperBridgeParams",
    "Scenario",
    "ShieldSpec",
    "SimulationConfig",
    "TaskConfig",
    "VehicleAeroParams",
    "VehicleParams",
    "__version__",
    "get_num_threads",
    "paper_bridge",
    "set_num_threads",
    "simulate",
]
