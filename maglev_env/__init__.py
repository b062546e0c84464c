"""maglev_env: coupled maglev vehicle / suspension bridge / gusty wind simulator.

The physics follows Kwon, Lee, Moon and Kim (2008), "Dynamic interaction analysis of urban transit
maglev vehicle and guideway suspension bridge subjected to gusty wind", Engineering Structures 30,
3445-3456. The physics core (every module outside ``maglev_env.envs``) uses numpy and scipy only;
importing the package registers the Gymnasium environments ``MaglevBridge-v1`` and
``MaglevGround-v1`` (and their first versions, ``-v0``).
"""

from .bridge import BridgeFileError, ModalBridge, paper_bridge
from .control.shield import ShieldSpec
from .envs import (
    ENV_IDS,
    MaglevBridgeEnv,
    MaglevBridgeVectorEnv,
    MaglevGroundEnv,
    register_envs,
)
from .params import (
    UTM01,
    DeckParams,
    PaperBridgeParams,
    VehicleAeroParams,
    VehicleParams,
)
from .simulate import CASES, Crossing, CrossingResult, Scenario, SimulationConfig, simulate
from .task import TaskConfig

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
    "paper_bridge",
    "simulate",
]
