"""gyromj: a gyroscope-stabilised platform on the elastic launcher of a self-propelled anti-aircraft
missile system, simulated in MuJoCo (Koruba, Dziopa & Krzysztofik 2010).

The notebook API::

    import gyromj
    scenario = gyromj.load_scenario("bump", overrides=["vehicle.speed=5"])
    scene = gyromj.build(scenario)          # compiled MjModel + operating point
    result = gyromj.run(scenario)           # headless run, returns a RunResult (summary, final state)
"""

from gyromj.model import Scene, build
from gyromj.scenario import ConfigError, Scenario, bundled_scenarios
from gyromj.scenario import load as load_scenario
from gyromj.simulate import PhysicsError, RunResult, run

__all__ = [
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
