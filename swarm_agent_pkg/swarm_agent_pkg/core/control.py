"""One control step of an agent: the formation laws turned into a commanded velocity.

The first-order laws give the reference-point velocity directly: ``first_order`` is the
thesis's (5.32) on the raw moments (the goal's ``gamma_diag`` / ``lambda_diag`` are its
``Gamma`` / ``Lambda``); ``first_order_central`` is ours, the same form on the central
moments ``g = [mu_x, mu_y, Sxx, Sxy, Syy]`` so that the centroid and the shape converge
independently (``formation.first_order_central_velocity``; there ``gamma_diag`` is the
diagonal of its ``W`` and ``lambda_diag`` of its ``Lambda``, in the same units). The second-order
laws (5.15, 5.28) give an acceleration ``u = -B p' + F(p, p')``; an agent that commands
velocities integrates it. ``B`` is stiff in the thesis's simulations (``B = 100 I`` at a
20 Hz control rate gives ``B dt = 5``), so the linear damping is integrated exactly::

    p'(t + dt) = exp(-b dt) p'(t) + (1 - exp(-b dt)) / b * F(p, p')

(forward Euler would need ``b dt < 2``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core import formation
from swarm_common.validate import CoreValueError, as_array, check_nonnegative, check_positive

__all__ = ["CONTROLLERS", "FIRST_ORDER_LAWS", "commanded_velocity"]

FloatArray = npt.NDArray[np.float64]

FirstOrderLaw = Callable[[npt.ArrayLike, npt.ArrayLike, npt.ArrayLike, npt.ArrayLike, npt.ArrayLike | None],
                         FloatArray]

FIRST_ORDER_LAWS: Mapping[str, FirstOrderLaw] = {
    "first_order": formation.first_order_velocity,
    "first_order_central": formation.first_order_central_velocity,
}
"""The velocity laws by controller name: ``law(p, y, f_star, gamma_diag, lambda_diag)``, ``p``
``(2,)`` or ``N x 2`` (offline tools step many agents at once with the agents' own law)."""

CONTROLLERS = ("first_order", "first_order_central", "second_order_p", "second_order_pi")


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
        gamma_diag: Gamma diagonal (SI units); for ``first_order_central`` the diagonal of ``W``.
        lambda_diag: Lambda diagonal (SI units).
        dt: control period (s), > 0.
        damping: scalar ``b`` of ``B = b I`` (1/s), second-order laws only.
        zeta_gain: ``c`` of (5.28), second_order_pi only.

    Returns:
        ``(2,)`` velocity (m/s).
    """
    step = check_positive("dt", dt)
    law = FIRST_ORDER_LAWS.get(controller)
    if law is not None:
        return law(p, y, f_star, gamma_diag, lambda_diag)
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
