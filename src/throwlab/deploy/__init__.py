"""Deploy an exported throwing policy: the contract, a safe 50 Hz runtime, a MuJoCo robot.

``throwlab.deploy.contract`` and ``throwlab.deploy.runtime`` need only numpy and onnxruntime
(no torch), so they run on a robot's computer as they are; ``throwlab.deploy.mujoco_robot`` and
``throwlab.deploy.sim2sim`` use throwlab's simulator.
"""

from throwlab.deploy.contract import METADATA_FILE, PolicyContract, load_contract
from throwlab.deploy.runtime import (
    FAULT_KINDS,
    Fault,
    OnnxPolicy,
    RobotInterface,
    RobotState,
    SafetyCfg,
    SteppedRobot,
    ThrowController,
    load_exported,
    run_loop,
)

__all__ = [
    "FAULT_KINDS",
    "METADATA_FILE",
    "Fault",
    "OnnxPolicy",
    "PolicyContract",
    "RobotInterface",
    "RobotState",
    "SafetyCfg",
    "SteppedRobot",
    "ThrowController",
    "load_contract",
    "load_exported",
    "run_loop",
]
