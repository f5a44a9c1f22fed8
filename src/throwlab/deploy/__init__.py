"""Deploy an exported throwing policy: the contract (``metadata.json``) and a safe 50 Hz runtime.

This package needs only numpy, onnxruntime and (for its flight recorder) mcap (no torch, no
MuJoCo; a test runs it where neither can be imported), so it runs on a robot's computer as it is. The simulated robot it is tested on
(``MujocoRobot``), sim-to-sim and open-loop replay live in :mod:`throwlab.sim2sim`.
"""

from throwlab.deploy.contract import METADATA_FILE, PolicyContract, load_contract
from throwlab.deploy.flight_log import FlightLog, FlightRecorder, read_flight_log
from throwlab.deploy.robot import RobotInterface, RobotState, SteppedRobot
from throwlab.deploy.runtime import OnnxPolicy, ThrowController, load_exported, run_loop
from throwlab.deploy.safety import FAULT_KINDS, Fault, SafetyCfg

__all__ = [
    "FAULT_KINDS",
    "METADATA_FILE",
    "Fault",
    "FlightLog",
    "FlightRecorder",
    "OnnxPolicy",
    "PolicyContract",
    "RobotInterface",
    "RobotState",
    "SafetyCfg",
    "SteppedRobot",
    "ThrowController",
    "load_contract",
    "load_exported",
    "read_flight_log",
    "run_loop",
]
