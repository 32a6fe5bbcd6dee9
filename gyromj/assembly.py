"""The composition root: the one place that turns a scenario into the components of its run.

``assemble`` decides which components a scenario's run has and in which order (see
:mod:`gyromj.components` for the protocol); ``run`` (``gyromj.run``) runs a scenario without its
companions, through the one run entry point, :func:`gyromj.study.run_scenario`, which builds the scene,
assembles and runs it. Adding a component touches this module and the component, nothing else.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from gyromj.components import CallableController, CallableObserver, GyroDrift, Peaks, Progress, RoadDriver
from gyromj.model import Scene
from gyromj.scenario import Scenario
from gyromj.simulate import RunResult


def assemble(
    scene: Scene,
    *,
    duration: float | None = None,
    controller: object | None = None,
    observers: Sequence[object] = (),
) -> list[object]:
    """The run's components in calling order: road, salvo, excitation, controller, statistics, the
    given observers (loggers, recorders), then after each step the peaks and the progress line.

    controller: a component, or a function controller(m, d) setting d.ctrl; None: the scenario's
    platform controller when control.mode is not none. observers: components, or functions
    observe(scene, d) called once per control period before the step."""
    from gyromj.salvo import Salvo
    from gyromj.statistics import LauncherVibration, Stabilisation

    s = scene.scenario
    parts: list[object] = [RoadDriver(scene)]
    if s.missiles.launch_count:
        parts.append(Salvo(scene))
    if s.excitation.kind == "pedestal":
        from gyromj.excitation import PedestalExcitation

        parts.append(PedestalExcitation(scene))
    if controller is None and s.control.mode != "none":
        from gyromj.controllers.feedback import PlatformController

        controller = PlatformController(scene)
    if controller is not None:
        parts.append(controller if hasattr(controller, "before_step") else CallableController(controller, scene.model))
    parts.append(Stabilisation(scene))
    if not s.fixed_base and LauncherVibration.measurable(s):
        parts.append(LauncherVibration(scene))
    parts += [o if hasattr(o, "before_step") else CallableObserver(o, scene) for o in observers]
    parts += [Peaks(scene), GyroDrift(scene)]
    if s.sim.progress:
        parts.append(Progress(s.duration if duration is None else duration))
    return parts


def run(
    scenario: Scenario,
    *,
    scene: Scene | None = None,
    controller: object | None = None,
    observers: Sequence[object] = (),
    duration: float | None = None,
    stop: Callable[[], bool] | None = None,
) -> RunResult:
    """Run a scenario headless, without its companions (no log unless an observer writes one), and
    return its summary and final state: ``gyromj.study.run_scenario(scenario, companions=False, ...)``,
    a one-line wrapper of the one run entry point with no lifecycle of its own (this is ``gyromj.run``).
    See :func:`assemble` for controller and observers; duration: run that long [s] instead of
    scenario.duration (the scene is the scenario's as given); stop(): polled once per control period,
    True ends the run early. Raises PhysicsError if the physics diverges, and gyromj.errors.Interrupted
    if stop() is True before the first step."""
    from gyromj.study import run_scenario

    options = {"scene": scene, "controller": controller, "observers": observers, "duration": duration, "stop": stop}
    return run_scenario(scenario, companions=False, **options)
