"""gyromj: a gyroscope-stabilised platform on the elastic launcher of a self-propelled anti-aircraft
missile system, simulated in MuJoCo (Koruba, Dziopa & Krzysztofik 2010).

The notebook API::

    import gyromj
    scenario = gyromj.load_scenario("bump", overrides=["vehicle.speed=5"])
    scene = gyromj.build(scenario)            # compiled MjModel + operating point
    result = gyromj.run(scenario)             # one headless run: RunResult (typed summary, final state)
    summary = gyromj.run_study(scenario)      # the run with its companions, as `gyromj run` prints it
    summary.to_dict()                         # the --summary-json content
    sys = gyromj.linearize(scene)             # control.StateSpace of the engine's linearisation
    plant = gyromj.linearize_platform(scene)  # the gyro platform on a prescribed base (the LQR's model)

``run`` and ``run_study`` are thin wrappers (no lifecycle of their own) of the one run entry point,
``gyromj.study.run_scenario``: a scenario's run with its companions and its logs.

Names are imported on first use, so that ``import gyromj`` (and ``gyromj --help``) stays quick.
"""

from __future__ import annotations

from importlib import import_module

TYPE_CHECKING = False  # (typing's own, without importing typing: the command's start is this module's import)

__version__ = "0.1.0"

# public name -> (module, attribute)
_LAZY = {
    "ArgumentTypeError": ("gyromj.errors", "ArgumentTypeError"),
    "ConfigError": ("gyromj.errors", "ConfigError"),
    "PhysicsError": ("gyromj.errors", "PhysicsError"),
    "Scene": ("gyromj.model", "Scene"),
    "build": ("gyromj.model", "build"),
    "Scenario": ("gyromj.scenario", "Scenario"),
    "bundled_scenarios": ("gyromj.scenario", "bundled_scenarios"),
    "load_scenario": ("gyromj.scenario", "load"),
    "RunResult": ("gyromj.simulate", "RunResult"),
    "RunSummary": ("gyromj.summary", "RunSummary"),
    "run": ("gyromj.study", "run"),
    "run_study": ("gyromj.study", "run_study"),
}

if TYPE_CHECKING:
    from gyromj.errors import ArgumentTypeError, ConfigError, PhysicsError
    from gyromj.model import Scene, build
    from gyromj.scenario import Scenario, bundled_scenarios
    from gyromj.scenario import load as load_scenario
    from gyromj.simulate import RunResult
    from gyromj.study import run, run_study
    from gyromj.summary import RunSummary


def __getattr__(name: str):
    if name in _LAZY:
        module, attribute = _LAZY[name]
        value = getattr(import_module(module), attribute)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'gyromj' has no attribute {name!r}")


def __dir__() -> list[str]:  # the API, though its names are imported on first use
    return sorted({*__all__, "__version__"})


def _scene(scene):
    """A Scene, built from a Scenario; anything else refused naming the argument."""
    from gyromj.errors import ArgumentTypeError
    from gyromj.model import Scene, build
    from gyromj.scenario import Scenario

    if isinstance(scene, Scenario):
        return build(scene)
    if not isinstance(scene, Scene):
        raise ArgumentTypeError(f"scene must be a gyromj.Scene or a gyromj.Scenario, got {type(scene).__name__}")
    return scene


def linearize(scene, **options):
    """The engine's continuous-time linearisation at the operating point, as a ``control.StateSpace``
    (state: joint angles and rates, spin joints left out; inputs: the correction motors). scene: a Scene
    or a Scenario. Options go to :func:`gyromj.controllers.linearize.linearize` (joints, actuators,
    data, eps)."""
    from gyromj.controllers.linearize import linearize as engine_linearization

    scene = _scene(scene)
    return engine_linearization(scene, **options).statespace()


def linearize_platform(scene):
    """The gyro platform's model on a base with prescribed motion (the paper's, used for the LQR) as a
    ``control.StateSpace``: states gyro gimbal and platform angles and rates (14), inputs the seven
    correction motors followed by the base motion (angles, rates, accelerations of the mount's joints)."""
    import control
    import numpy as np

    from gyromj.controllers.linearize import controlled_subsystem

    scene = _scene(scene)
    lin = controlled_subsystem(scene)
    b = np.hstack([lin.B, lin.meta["E"]])
    n = lin.A.shape[0]
    return control.ss(
        lin.A, b, np.eye(n), np.zeros((n, b.shape[1])),
        states=lin.state_names, inputs=lin.input_names + lin.meta["disturbance_names"], outputs=lin.state_names,
    )  # fmt: skip


__all__ = [
    "ArgumentTypeError",
    "linearize",
    "linearize_platform",
    "ConfigError",
    "PhysicsError",
    "RunResult",
    "RunSummary",
    "Scenario",
    "Scene",
    "build",
    "bundled_scenarios",
    "load_scenario",
    "run",
    "run_study",
]
