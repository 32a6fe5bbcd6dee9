"""A discrete Kalman filter of the controller's state from the realisable sensors (gyromj.sensors).

The model is the engine's linearisation the LQR is designed on (:func:`controlled_subsystem`), held over
the control period (ZOH, ``control.c2d``): x[k+1] = Ad x[k] + Bd (u[k] + w[k]), with w an unmodelled torque
on each of the seven joints, constant over a period (sigma ``sensors.platform_torque_noise`` on the
platform's axes, ``sensors.gyro_torque_noise`` on the gimbals). The measurements y = C x + v are the rows
``sensors.measure`` names:

* ``pickoffs``: the four gimbal angles;
* ``encoders``: the platform's inertial attitude, from the frames' encoders and the base IMU's attitude;
* ``platform_rate``: the platform's rate gyro.

v's covariance comes from the sensor specifications: a quantisation step q contributes q^2/12, white
noise its variance, a rate gyro ARW^2/dt; a floor of (1e-7 rad)^2 and (1e-6 rad/s)^2 keeps R positive for
perfect instruments. The steady gain comes from python-control's ``dlqe`` (its P is the a-priori
covariance of the discrete Riccati equation); the filter runs in its *current* form, each estimate using
that period's measurement: M = P C' (C P C' + R)^-1.

The model's input is the LQR's correction u_k alone: the programmed control u_p is there to cancel the
base's motion and the bearings' friction (which the model leaves out), so predicting with it, without
what it cancels, would be the larger error; what it leaves is in w.

A reading ``sensors.delay`` = n periods old updates the estimate of n periods ago; the inputs since then,
kept, carry it to now. The sensor set must make the state observable: the rank of the observability
matrix is checked when the filter is built, and a set that cannot see part of the state is refused naming
the states it cannot see.
"""

from __future__ import annotations

import itertools
from collections import deque
from dataclasses import dataclass

import control
import numpy as np

from gyromj.controllers.linearize import Linearization
from gyromj.errors import ConfigError
from gyromj.parameters import SENSOR_GRADES, SENSOR_SETS, Sensors

ANGLE_FLOOR, RATE_FLOOR = 1e-7, 1e-6  # rad, rad/s: R's floor (see the module's docstring)
# The states each measurement reads, in the controller's order (angles of SUBSYSTEM_JOINTS, then rates).
ROWS = {"pickoffs": [0, 1, 2, 3], "encoders": [4, 5, 6], "platform_rate": [11, 12, 13]}


@dataclass(frozen=True)
class FilterDesign:
    """The steady Kalman filter. Ad, Bd: the ZOH model; C, R: the measurement rows and their covariance;
    P: the a-priori steady covariance (the DARE's solution);
    P_post: after the update; M: the current-form gain; rows: which measurements, in y's order."""

    Ad: np.ndarray
    Bd: np.ndarray
    C: np.ndarray
    R: np.ndarray
    P: np.ndarray
    P_post: np.ndarray
    M: np.ndarray
    rows: tuple[str, ...]
    spectral_radius: float  # of (I - M C) Ad: the error's dynamics


def measurement_variances(sensors: Sensors, dt: float) -> dict[str, np.ndarray]:
    """The variance of each measurement row, from the sensor specification (see the module)."""
    pickoff = sensors.pickoff_resolution**2 / 12 + sensors.pickoff_noise**2
    # the encoders' path adds the base attitude's error over one period (its rate gyro's random walk)
    base_walk = SENSOR_GRADES[sensors.base_grade]["arw"] ** 2 * dt
    encoder = sensors.encoder_resolution**2 / 12 + sensors.pickoff_noise**2 + base_walk
    rate = SENSOR_GRADES[sensors.grade]["arw"] ** 2 / dt
    return {
        "pickoffs": np.full(4, max(pickoff, ANGLE_FLOOR**2)),
        "encoders": np.full(3, max(encoder, ANGLE_FLOOR**2)),
        "platform_rate": np.full(3, max(rate, RATE_FLOOR**2)),
    }


def unobservable_states(a: np.ndarray, c: np.ndarray, names: list[str], tol: float = 1e-9) -> list[str]:
    """The states with a component in the unobservable subspace of (a, c) (empty: observable).

    The observability matrix is built on a scaled A (A / its norm, which leaves the subspaces unchanged)
    so that its powers stay representable."""
    n = a.shape[0]
    scale = max(np.linalg.norm(a, 2), 1.0)
    obs = control.obsv(a / scale, c)
    _, sv, vt = np.linalg.svd(obs)
    rank = int((sv > tol * sv[0]).sum())
    if rank == n:
        return []
    null = vt[rank:].T  # the unobservable subspace's basis
    weight = np.linalg.norm(null, axis=1)
    return [name for name, w in zip(names, weight) if w > 1e-6]


def design_filter(lin: Linearization, sensors: Sensors, dt: float) -> FilterDesign:
    """The steady filter for the controller's model and the sensor set; ConfigError if it cannot see the
    state."""
    rows = tuple(sensors.measure)
    c = _rows(rows, lin.A.shape[0])
    blind = unobservable_states(lin.A, c, lin.state_names)
    if blind:
        raise ConfigError(
            f"sensors.measure {list(rows)}: the estimator cannot see {', '.join(blind)}; "
            f"measure also {_what_would_see(lin, rows)}"
        )
    discrete = control.c2d(control.ss(lin.A, lin.B, np.eye(lin.A.shape[0]), 0), dt, method="zoh")
    ad, bd = np.asarray(discrete.A), np.asarray(discrete.B)
    sigma = [sensors.platform_torque_noise if name.startswith("platform") else sensors.gyro_torque_noise
             for name in lin.input_names]  # fmt: skip
    qn = np.diag(np.square(sigma))
    variances = measurement_variances(sensors, dt)
    r = np.diag(np.concatenate([variances[name] for name in rows]))
    try:
        _, p, _ = control.dlqe(ad, bd, c, qn, r)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise ConfigError(
            f"the Kalman filter has no solution for these sensors' noise ({exc}): check the sensors' noise "
            "densities (sensors.*_noise), far out of range"
        ) from None
    p = np.asarray(p)
    m = p @ c.T @ np.linalg.inv(c @ p @ c.T + r)
    error_dynamics = (np.eye(ad.shape[0]) - m @ c) @ ad
    return FilterDesign(
        Ad=ad,
        Bd=bd,
        C=c,
        R=r,
        P=p,
        P_post=(np.eye(ad.shape[0]) - m @ c) @ p,
        M=m,
        rows=rows,
        spectral_radius=float(np.max(np.abs(np.linalg.eigvals(error_dynamics)))),
    )


def _rows(rows: tuple[str, ...], n: int) -> np.ndarray:
    """C: one row per measured state, in the order of rows."""
    states = [state for r in rows for state in ROWS[r]]
    c = np.zeros((len(states), n))
    c[np.arange(len(states)), states] = 1.0
    return c


def _what_would_see(lin: Linearization, rows: tuple[str, ...]) -> str:
    """The fewest measurements to add to rows that make the state observable, as words."""
    missing = [r for r in SENSOR_SETS if r not in rows]
    for size in range(1, len(missing) + 1):
        for extra in itertools.combinations(missing, size):
            if not unobservable_states(lin.A, _rows(rows + extra, lin.A.shape[0]), lin.state_names):
                return " and ".join(extra)
    return " and ".join(missing)


class KalmanFilter:
    """The running filter: ``step(y, u_last)`` once per control period returns the estimate of now.

    With a delay of n periods, y of period k measures the state of period k - n: the filter holds that
    state's estimate, and the last n + 1 inputs (zero before t = 0, where the platform was at rest) to
    predict it and to carry it to now."""

    def __init__(self, design: FilterDesign, x0: np.ndarray, delay_periods: int):
        self.design = design
        self.x = np.array(x0, dtype=float)  # the estimate at the measurements' time
        self.delay = delay_periods
        self.inputs: deque[np.ndarray] = deque(maxlen=delay_periods + 1)

    def step(self, y: np.ndarray, u_last: np.ndarray) -> np.ndarray:
        """Update with this period's measurement y after the input u_last applied over the last period;
        the estimate of the state now. (x0, y and u may also be 2-D, one column per trajectory.)"""
        f = self.design
        if not self.inputs:
            self.inputs.extend([np.zeros_like(u_last)] * self.delay)
        self.inputs.append(u_last)
        self.x = f.Ad @ self.x + f.Bd @ self.inputs[0]  # predicted to the measurement's period
        self.x = self.x + f.M @ (y - f.C @ self.x)
        x = self.x
        for k in range(1, len(self.inputs)):  # carried to now through the inputs since
            x = f.Ad @ x + f.Bd @ self.inputs[k]
        return x
