"""gyromj: a gyroscope-stabilised platform on the elastic launcher of a self-propelled anti-aircraft
missile system, simulated in MuJoCo (Koruba, Dziopa & Krzysztofik 2010).

The notebook API::

    import gyromj
    scenario = gyromj.load_scenario("bump", overrides=["vehicle.speed=5"])
    scene = gyromj.build(scenario)          # compiled MjModel + operating point
    result = gyromj.run(scenario)           # headless run, returns a RunResult (summary, final state)
    sys = gyromj.linearize(scene)           # control.StateSpace of the engine's linearisation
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


__all__ = [
    "linearize",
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
