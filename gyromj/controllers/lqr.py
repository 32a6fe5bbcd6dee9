"""LQR correction u_k = -K x*, x* = x - x_p, designed with python-control (paper §5, eqs. 5.3-5.7).

Three designs of the same cost J = integral of (x*' Q x* + u_k' R u_k) dt:

* ``discrete`` (default): the loop is sampled at ``ctrl_dt`` with a zero-order hold, and the gyros'
  nutation (~200 Hz) lies within a decade of the 1 kHz control rate, so the gain is designed on the
  ZOH discretisation (``control.c2d`` + ``control.dlqr``);
* ``continuous``: the paper's continuous design, ``control.lqr`` (CARE: A'P + PA - PBR^-1B'P + Q = 0,
  K = R^-1 B'P);
* ``paper``: the paper's Riccati equation as printed (5.6), A'P + PA - 2PBR^-1B'P + Q = 0 with
  K = R^-1 B'P (5.5). That is the standard CARE with R/2 in place of R, so P = P_CARE(Q, R/2) and
  K = (1/2) K_CARE(Q, R/2): half the optimal gain of the cost with R/2, at the edge of the LQR's
  guaranteed gain margin [1/2, inf).

Whichever the design, the gain is accepted only if the *sampled* closed loop (ZOH at ctrl_dt, nutation
modes included) has spectral radius below 1; otherwise it is an error.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Literal

import control
import numpy as np

Design = Literal["discrete", "continuous", "paper"]


class DesignError(ValueError):
    """A weight that is not positive definite, or a gain that does not stabilise the sampled loop."""


def initial_weights(x_max: np.ndarray, u_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paper's starting weights (5.7): q_ii = 1/(2 x_i,max), r_ii = 1/(2 u_i,max).

    (Not Bryson's 1/x_max^2: the paper's rule is linear in 1/x_max.)
    """
    x_max, u_max = np.asarray(x_max, dtype=float), np.asarray(u_max, dtype=float)
    if np.any(x_max <= 0) or np.any(u_max <= 0):
        raise DesignError("x_max and u_max must be > 0")
    return np.diag(1.0 / (2.0 * x_max)), np.diag(1.0 / (2.0 * u_max))


@dataclass
class Gains:
    """A designed gain and what it does. K: (m, n) [N m per unit of state]; P: Riccati solution;
    poles_continuous: eigenvalues of A - BK [1/s]; poles_sampled: of the ZOH loop at ctrl_dt."""

    K: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    design: str
    ctrl_dt: float
    poles_continuous: np.ndarray
    poles_sampled: np.ndarray

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(self.poles_sampled)))


def _check_weight(name: str, w: np.ndarray, strict: bool) -> None:
    w = np.asarray(w, dtype=float)
    if w.ndim != 2 or w.shape[0] != w.shape[1] or not np.allclose(w, w.T):
        raise DesignError(f"{name} must be a symmetric square matrix, got shape {w.shape}")
    low = np.linalg.eigvalsh(w).min()
    if (strict and low <= 0) or (not strict and low < 0):
        rule = "positive definite" if strict else "positive semi-definite"
        raise DesignError(f"{name} must be {rule}, its smallest eigenvalue is {low:.3g}")


def design(
    a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, ctrl_dt: float, method: Design = "discrete"
) -> Gains:
    """The LQR gain of (A, B) for weights (Q, R), checked on the sampled closed loop."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n, m = b.shape
    _check_weight("Q", q, strict=False)
    _check_weight("R", r, strict=True)
    if q.shape != (n, n) or r.shape != (m, m):
        raise DesignError(f"Q must be {n}x{n} and R {m}x{m}, got {q.shape} and {r.shape}")
    if method not in ("discrete", "continuous", "paper"):
        raise DesignError(f"unknown design {method!r}: use discrete, continuous or paper")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise DesignError(
            "the linear model to design the LQR on is not finite (a rotor speed, inertia or stiffness so far "
            "out of range that the engine's linearisation overflows): check the scenario's parameters"
        )
    try:  # (a failing solver's overflow warnings are its error's, said once below)
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            sampled = control.c2d(control.ss(a, b, np.eye(n), np.zeros((n, m))), ctrl_dt, method="zoh")
            if method == "discrete":
                k, p, _ = control.dlqr(sampled.A, sampled.B, q, r)
            elif method == "continuous":
                k, p, _ = control.lqr(a, b, q, r)
            else:
                _, p, _ = control.lqr(a, b, q, r / 2.0)
                k = np.linalg.solve(r, b.T @ p)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:  # the Riccati solvers' own failures
        raise DesignError(
            f"the {method} LQR has no solution for this scenario's model and weights ({exc}): check control.weights "
            "and the parameters the model depends on (rotor speed, inertias)"
        ) from None
    k = np.asarray(k)
    poles_c = np.linalg.eigvals(a - b @ k)
    poles_s = np.linalg.eigvals(sampled.A - sampled.B @ k)
    gains = Gains(k, np.asarray(p), q, r, method, ctrl_dt, poles_c, poles_s)
    if gains.spectral_radius >= 1.0:
        raise DesignError(
            f"the {method} LQR gain does not stabilise the loop sampled at {ctrl_dt:g} s: spectral radius "
            f"{gains.spectral_radius:.6f} >= 1"
        )
    return gains


ORIGIN = 1e-6  # rad/s: a pole closer to 0 than this is at the origin (the finite differences' round-off)


def describe_poles(poles: np.ndarray, sampled: bool = False, ctrl_dt: float | None = None) -> list[str]:
    """One line per pole (pair): value, natural frequency [Hz] and damping ratio. Sampled poles are
    mapped to the s-plane by s = ln(z) / ctrl_dt first."""
    lines = []
    seen = []
    for z in sorted(poles, key=lambda p: (abs(p), p.imag)):
        if any(abs(z.conjugate() - s) < 1e-9 * max(1.0, abs(z)) for s in seen):
            continue
        seen.append(z)
        s = np.log(z) / ctrl_dt if sampled else z
        wn = abs(s)
        shown = f"{z.real:+.6f}{z.imag:+.6f}j" if sampled else f"{z.real:+.4g}{z.imag:+.4g}j"
        if wn < ORIGIN:  # a pole at the origin (to round-off): it has no damping ratio
            lines.append(f"{shown:>28}  {0.0:10.4g} Hz  at the origin (an integrator: no damping ratio)")
            continue
        zeta = -s.real / wn
        lines.append(f"{shown:>28}  {wn / (2 * np.pi):10.4g} Hz  damping {zeta:7.4f}")
    return lines
