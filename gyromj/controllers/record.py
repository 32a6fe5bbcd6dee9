"""What a controller emits each control period: the record the loggers and the statistics read."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class ControlRecord:
    """What the controller decided in the current control period (zeros without a controller), rewritten
    in place every period by the controller that owns it (its ``record``).

    reference: desired inertial platform [roll, pitch, yaw] [rad] and their rates [rad/s], (6,);
    feedforward, correction: the programmed and corrective torques of the seven correction motors
    (platform yaw, pitch, roll, then gyro1 outer, inner, gyro2 outer, inner) [N m], (7,).
    """

    reference: np.ndarray = field(default_factory=lambda: np.zeros(6))
    feedforward: np.ndarray = field(default_factory=lambda: np.zeros(7))
    correction: np.ndarray = field(default_factory=lambda: np.zeros(7))
