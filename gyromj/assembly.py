"""The composition root: the one place that turns a scenario into the components of its run.

``assemble`` decides which components a scenario's run has and in which order (see
:mod:`gyromj.components` for the protocol); the one run entry point, :func:`gyromj.study.run_scenario`,
builds the scene, assembles it here and runs it. Adding a component touches this module and the
component, nothing else.
"""

from __future__ import annotations

from collections.abc import Sequence

from gyromj.components import (
    CallableController,
    CallableObserver,
    GyroDrift,
    Peaks,
    Progress,
    RoadDriver,
)
from gyromj.controllers.record import ControlRecord
from gyromj.errors import ArgumentTypeError
from gyromj.model import Scene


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
    observe(scene, d) called once per control period before the step. Every part that reads the
    controller's decisions (``read_control``) is given the controller's record (zeros without one)."""
    from gyromj.salvo import Salvo
    from gyromj.statistics import LauncherVibration, Stabilisation

    s = scene.scenario
    parts: list[object] = [RoadDriver(scene)]
    if s.missiles.launch_count:
        parts.append(Salvo(scene))
    if s.excitation.kind == "pedestal":
        from gyromj.excitation import PedestalExcitation

        parts.append(PedestalExcitation(scene))
    if controller is not None and not (hasattr(controller, "before_step") or callable(controller)):
        raise ArgumentTypeError(
            f"controller must be a component (with before_step) or a function controller(model, data), "
            f"got {type(controller).__name__}"
        )
    for i, o in enumerate(observers):
        if not (hasattr(o, "before_step") or callable(o)):
            raise ArgumentTypeError(
                f"observers[{i}] must be a component (with before_step) or a function observer(model, data), "
                f"got {type(o).__name__}"
            )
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
    # What the controller decides each period is its record, read by the loggers and the statistics.
    record = getattr(controller, "record", None)
    record = record if isinstance(record, ControlRecord) else ControlRecord()
    for part in parts:
        if callable(getattr(part, "read_control", None)):
            part.read_control(record)
    return parts
