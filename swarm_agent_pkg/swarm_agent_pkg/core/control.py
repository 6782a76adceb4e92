"""One control step of an agent: the formation laws turned into a commanded velocity.

The first-order law (5.32) gives the reference-point velocity directly. The second-order
laws (5.15, 5.28) give an acceleration ``u = -B p' + F(p, p')``; an agent that commands
velocities integrates it. ``B`` is stiff in the thesis's simulations (``B = 100 I`` at a
20 Hz control rate gives ``B dt = 5``), so the linear damping is integrated exactly::

    p'(t + dt) = exp(-b dt) p'(t) + (1 - exp(-b dt)) / b * F(p, p')

(forward Euler would need ``b dt < 2``).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core import formation
from swarm_agent_pkg.core._validate import CoreValueError, as_array, check_nonnegative, check_positive

__all__ = ["CONTROLLERS", "commanded_velocity"]

FloatArray = npt.NDArray[np.float64]

CONTROLLERS = ("first_order", "second_order_p", "second_order_pi")


def commanded_velocity(
    controller: str,
    p: npt.ArrayLike,
    pdot: npt.ArrayLike,
    y: npt.ArrayLike,
    f_star: npt.ArrayLike,
    *,
    gamma_diag: npt.ArrayLike,
    lambda_diag: npt.ArrayLike,
    dt: float,
    damping: float = 0.0,
    zeta_gain: float = 0.0,
) -> FloatArray:
    """The reference-point velocity to command for the next ``dt`` seconds.

    Args:
        controller: one of :data:`CONTROLLERS`.
        p: reference point ``(2,)`` (m).
        pdot: the velocity commanded at the previous step ``(2,)`` (m/s).
        y: the agent's estimate of f ``(5,)``.
        f_star: goal ``(5,)``.
        gamma_diag: Gamma diagonal (SI units).
        lambda_diag: Lambda diagonal (SI units).
        dt: control period (s), > 0.
        damping: scalar ``b`` of ``B = b I`` (1/s), second-order laws only.
        zeta_gain: ``c`` of (5.28), second_order_pi only.

    Returns:
        ``(2,)`` velocity (m/s).
    """
    step = check_positive("dt", dt)
    if controller == "first_order":
        return formation.first_order_velocity(p, y, f_star, gamma_diag, lambda_diag)
    if controller not in CONTROLLERS:
        raise CoreValueError(f"controller: expected one of {', '.join(CONTROLLERS)}, got {controller!r}")
    b = check_nonnegative("damping", damping)
    v = as_array("pdot", pdot, shape=(2,))
    if controller == "second_order_p":
        force = formation.p_acceleration(p, v, y, f_star, damping=0.0, gamma_diag=gamma_diag,
                                         lambda_diag=lambda_diag)
    else:
        force = formation.pi_acceleration(p, v, y, f_star, damping=0.0, gamma_diag=gamma_diag,
                                          lambda_diag=lambda_diag, c=zeta_gain)
    decay = math.exp(-b * step)
    gain = step if b * step < 1e-12 else -math.expm1(-b * step) / b
    out: FloatArray = decay * v + gain * force
    return out
