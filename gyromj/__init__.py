"""gyromj: a gyroscope-stabilised platform on the elastic launcher of a self-propelled anti-aircraft
missile system, simulated in MuJoCo (Koruba, Dziopa & Krzysztofik 2010).

The notebook API::

    import gyromj
    scenario = gyromj.load_scenario("bump", overrides=["vehicle.speed=5"])
    scene = gyromj.build(scenario)          # compiled MjModel + operating point
    result = gyromj.run(scenario)           # headless run, returns a RunResult (summary, final state)
    sys = gyromj.linearize(scene)           # control.StateSpace of the engine's linearisation
    plant = gyromj.linearize_platform(scene)  # the gyro platform on a prescribed base (the LQR's model)
"""

from gyromj.model import Scene, build
from gyromj.scenario import ConfigError, Scenario, bundled_scenarios
from gyromj.scenario import load as load_scenario
from gyromj.simulate import PhysicsError, RunResult, run


def linearize(scene: Scene | Scenario, **options):
    """The engine's continuous-time linearisation at the operating point, as a ``control.StateSpace``
    (state: joint angles and rates, spin joints left out; inputs: the correction motors). Options go to
    :func:`gyromj.controllers.linearize.linearize` (joints, actuators, data, eps)."""
    from gyromj.controllers.linearize import linearize as engine_linearization

    if isinstance(scene, Scenario):
        scene = build(scene)
    return engine_linearization(scene, **options).statespace()


def linearize_platform(scene: Scene | Scenario):
    """The gyro platform's model on a base with prescribed motion (the paper's, used for the LQR) as a
    ``control.StateSpace``: states gyro gimbal and platform angles and rates (14), inputs the seven
    correction motors followed by the base motion (angles, rates, accelerations of the mount's joints)."""
    import control
    import numpy as np

    from gyromj.controllers.linearize import controlled_subsystem

    if isinstance(scene, Scenario):
        scene = build(scene)
    lin = controlled_subsystem(scene)
    b = np.hstack([lin.B, lin.meta["E"]])
    n = lin.A.shape[0]
    return control.ss(
        lin.A, b, np.eye(n), np.zeros((n, b.shape[1])),
        states=lin.state_names, inputs=lin.input_names + lin.meta["disturbance_names"], outputs=lin.state_names,
    )  # fmt: skip


__all__ = [
    "linearize",
    "linearize_platform",
    "ConfigError",
    "PhysicsError",
    "RunResult",
    "Scenario",
    "Scene",
    "build",
    "bundled_scenarios",
    "load_scenario",
    "run",
]
__version__ = "0.1.0"
