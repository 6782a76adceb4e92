"""Formation control by first- and second-order moment statistics (thesis Ch. 5).

Moments (5.4, 5.8) in the order the thesis's experiments use::

    phi(p) = [x, y, x^2, x*y, y^2],        f(p) = mean_i phi(p_i)

Cost (5.1) ``J(p) = (f(p) - f*)^T Gamma (f(p) - f*)`` and three controllers that follow an
estimate ``y_i`` of ``f(p)`` (from a consensus estimator, see ``estimators``):

* first-order (5.32, used on the e-pucks), a velocity command::

      p_i' = [I + Jphi^T Lambda Jphi]^-1 Jphi^T Gamma (f* - y_i)

* second-order with the P estimator (5.15), an acceleration command::

      u_i = -B p_i' - Jphi^T Gamma (y_i - f*) - Jphi^T Lambda Jphi p_i'

* second-order with the PI estimator (5.28): (5.15) plus ``-c zeta(p_i) p_i'``.

and a first-order law of ours on the *central* moments, ``first_order_central_velocity``
(``control.CONTROLLERS`` name ``first_order_central``), which decouples the centroid from
the shape (its docstring has the derivation).

``theorem7_gamma`` builds the thesis's Theorem 7 gain ``Gamma = A^T Gamma0 A`` under which no
bad critical point of ``J`` is a local minimum (for ``n >= 3`` agents).

With ``y_i = f(p)`` (exact global knowledge) and ``Lambda = 0`` the first-order law is
``p_i' = -(n / 2) dJ/dp_i``, a gradient flow of ``J``; ``Lambda`` with
``Lambda + Lambda^T >= 0`` keeps it a descent direction.

Units. The module works in whatever length unit its inputs use, but the gains carry units
(``q`` = degree of a moment, 1 for ``x, y``, 2 for ``x^2, xy, y^2``; ``L`` = length)::

    Gamma_kk : 1 / (s L^(2 q - 2))      Lambda_kk : 1 / L^(2 q - 2)      J : L^2 / s

so gains given in millimetres (the thesis's e-puck run) must be converted before they are
used with metres (REP 103, everywhere in this stack). With ``s = 1000`` mm per m, a moment of
degree ``q`` scales as ``f_m = f_mm / s^q`` and ``Jphi_mm = S Jphi_m / s`` (``S = diag(s^q)``).
Two conversions are conceivable:

* keep the *value* of ``J``: ``Gamma_m = Gamma_mm s^(2 q)``. The gradient then has the same
  value per metre as per millimetre, so ``p'`` in m/s would be ``1000 x`` the mm/s command,
  i.e. the robots would move ``10^6`` times faster in physical terms. Not what we want.
* keep the *closed-loop trajectories* (``p_m(t) = p_mm(t) / 1000`` for all ``t``):
  ``Gamma_m = D Gamma_mm D`` and ``Lambda_m = D Lambda_mm D`` with
  ``D = S / s = diag(1, 1, s, s, s)``, i.e. ``Gamma_kk`` and ``Lambda_kk`` scale by
  ``1000^(2 q - 2)``; ``J`` then shrinks by ``10^6`` (its unit is ``L^2 / s``). This is what
  ``gains_mm_to_m`` does. The thesis's ``Gamma = diag(8, 8, 0.01, 0.01, 0.01)`` (mm) becomes
  ``diag(8, 8, 1e4, 1e4, 1e4)`` (m).

The relative error ``e = |f - f*| / |f*|`` and the small-gain test (5.21) are not unit
invariant either (they compare moments / gains of different degree); evaluate them in the
units the controller runs in.

Array convention: one point is shape ``(2,)``; ``N`` points are ``N x 2`` (one row per agent).
Moments are ``(5,)`` or ``N x 5``, Jacobians ``(5, 2)`` or ``N x 5 x 2``. Gains are given
either as their diagonal (shape ``(5,)``) or as a full ``5 x 5`` matrix.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from swarm_common.validate import CoreValueError, as_array, check_nonnegative, check_positive

__all__ = [
    "EPUCK_GAMMA_MM",
    "MOMENT_DEGREES",
    "N_MOMENTS",
    "central_cost",
    "central_moment_jacobian",
    "central_moments",
    "centroid_and_covariance",
    "first_order_central_velocity",
    "first_order_velocity",
    "formation_cost",
    "gains_m_to_mm",
    "gains_mm_to_m",
    "moment_jacobian",
    "moments",
    "moments_from_central",
    "moments_m_to_mm",
    "moments_mm_to_m",
    "p_acceleration",
    "pi_acceleration",
    "relative_error",
    "small_gain_margin",
    "small_gain_ok",
    "statistics",
    "theorem7_gamma",
    "zeta",
    "zeta_class_k",
]

FloatArray = npt.NDArray[np.float64]

N_MOMENTS = 5
"""Number of moments ``ell = m (m + 3) / 2`` for the plane."""

MOMENT_DEGREES: tuple[int, ...] = (1, 1, 2, 2, 2)
"""Degree ``q`` of each moment in ``[x, y, x^2, x*y, y^2]``."""

EPUCK_GAMMA_MM: tuple[float, ...] = (8.0, 8.0, 0.01, 0.01, 0.01)
"""The thesis's e-puck gain ``diag(Gamma)`` (Ch. 5.7.5), in millimetre units."""

_MM_PER_M = 1000.0
# D = diag(1, 1, s, s, s): trajectory-preserving gain scaling (see the module docstring)
_D_MM_TO_M = np.array([_MM_PER_M ** (q - 1) for q in MOMENT_DEGREES])


def _points(name: str, value: object) -> tuple[FloatArray, bool]:
    """``(N x 2 array, was_single_point)``."""
    arr = as_array(name, value)
    if arr.shape == (2,):
        return arr[None, :], True
    if arr.ndim == 2 and arr.shape[1] == 2:
        return arr, False
    raise CoreValueError(f"{name}: expected shape (2,) or (N, 2), got {arr.shape}")


def _per_agent(name: str, value: object, n: int, d: int) -> FloatArray:
    """A length-``d`` vector for all ``n`` agents (shape ``(d,)``) or one per agent (``n x d``)."""
    arr = as_array(name, value)
    if arr.shape == (d,):
        return np.broadcast_to(arr, (n, d))
    if arr.shape == (n, d):
        return arr
    raise CoreValueError(f"{name}: expected shape ({d},) or ({n}, {d}), got {arr.shape}")


def _gain(name: str, value: object, *, definite: bool) -> FloatArray:
    """A ``5 x 5`` gain from a diagonal (``(5,)``) or a full matrix.

    ``definite=True`` (``Gamma``): symmetric positive semidefinite. ``definite=False``
    (``Lambda``): only ``Lambda + Lambda^T >= 0`` is required (thesis: any damping matrix).
    """
    arr = as_array(name, value)
    if arr.shape == (N_MOMENTS,):
        if np.any(arr < 0.0):
            raise CoreValueError(f"{name}: expected a nonnegative diagonal, got {arr.tolist()}")
        return np.diag(arr)
    if arr.shape != (N_MOMENTS, N_MOMENTS):
        raise CoreValueError(f"{name}: expected shape (5,) (the diagonal) or (5, 5), got {arr.shape}")
    scale = max(1.0, float(np.max(np.abs(arr))))
    if definite:
        dev = float(np.max(np.abs(arr - arr.T)))
        if dev > 1e-9 * scale:
            raise CoreValueError(f"{name}: expected a symmetric matrix, got max |g_ij - g_ji| = {dev:.3g}")
        low = float(np.linalg.eigvalsh(0.5 * (arr + arr.T))[0])
        if low < -1e-12 * scale:
            raise CoreValueError(f"{name}: expected a positive semidefinite matrix, got eigenvalue {low:.3g}")
    else:
        low = float(np.linalg.eigvalsh(arr + arr.T)[0])
        if low < -1e-12 * scale:
            raise CoreValueError(
                f"{name}: expected Lambda + Lambda^T positive semidefinite, got eigenvalue {low:.3g}"
            )
    return arr


def moments(p: npt.ArrayLike) -> FloatArray:
    """Moment-generating function ``phi(p) = [x, y, x^2, x*y, y^2]`` (5.8).

    Args:
        p: one position, shape ``(2,)``, or ``N`` positions, ``N x 2`` (any length unit L).

    Returns:
        Shape ``(5,)`` for one point, ``N x 5`` otherwise (units L, L, L^2, L^2, L^2).
    """
    pts, single = _points("p", p)
    x, y = pts[:, 0], pts[:, 1]
    out = np.stack([x, y, x * x, x * y, y * y], axis=1)
    return out[0] if single else out


def moment_jacobian(p: npt.ArrayLike) -> FloatArray:
    """Jacobian ``Jphi(p) = d phi / d p`` (rows ``[1, 0], [0, 1], [2x, 0], [y, x], [0, 2y]``).

    Args:
        p: shape ``(2,)`` or ``N x 2``.

    Returns:
        Shape ``(5, 2)`` for one point, ``N x 5 x 2`` otherwise.
    """
    pts, single = _points("p", p)
    x, y = pts[:, 0], pts[:, 1]
    jac = np.zeros((pts.shape[0], N_MOMENTS, 2))
    jac[:, 0, 0] = 1.0
    jac[:, 1, 1] = 1.0
    jac[:, 2, 0] = 2.0 * x
    jac[:, 3, 0] = y
    jac[:, 3, 1] = x
    jac[:, 4, 1] = 2.0 * y
    return jac[0] if single else jac


def statistics(p: npt.ArrayLike) -> FloatArray:
    """Goal function ``f(p) = (1/n) sum_i phi(p_i)`` (5.4).

    Args:
        p: positions, ``N x 2`` (``N >= 1``); a single ``(2,)`` point is one agent.

    Returns:
        Shape ``(5,)``.
    """
    phi = moments(p)
    if phi.ndim == 1:
        return phi
    if phi.shape[0] == 0:
        raise CoreValueError("p: expected at least one agent, got shape (0, 2)")
    out: FloatArray = phi.mean(axis=0)
    return out


def centroid_and_covariance(f: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """The centroid ``mu = f[:2]`` and covariance ``[[f3 - mu_x^2, f4 - mu_x mu_y], [., f5 - mu_y^2]]``
    of the formation whose statistics (5.4) are ``f = [x, y, x^2, xy, y^2]`` (any length unit).

    The covariance need not be positive semi-definite: moments no formation has give an
    indefinite one, which callers check.
    """
    fs = as_array("f", f, shape=(N_MOMENTS,))
    mu: FloatArray = fs[:2].copy()
    cov: FloatArray = np.array([[fs[2] - mu[0] ** 2, fs[3] - mu[0] * mu[1]],
                                [fs[3] - mu[0] * mu[1], fs[4] - mu[1] ** 2]])
    return mu, cov


def relative_error(f: npt.ArrayLike, f_star: npt.ArrayLike) -> float:
    """Relative goal error ``e = |f - f*| / |f*|`` (Euclidean norms; unit dependent).

    Args:
        f: current (or estimated) statistics, shape ``(5,)``.
        f_star: goal statistics, shape ``(5,)``, not zero.
    """
    fv = as_array("f", f, shape=(N_MOMENTS,))
    fs = as_array("f_star", f_star, shape=(N_MOMENTS,))
    norm = float(np.linalg.norm(fs))
    if norm == 0.0:
        raise CoreValueError("f_star: expected a nonzero goal for a relative error, got all zeros")
    return float(np.linalg.norm(fv - fs)) / norm


def formation_cost(f: npt.ArrayLike, f_star: npt.ArrayLike, gamma_diag: npt.ArrayLike) -> float:
    """``J = (f - f*)^T Gamma (f - f*)`` (5.1).

    Args:
        f: statistics, shape ``(5,)``.
        f_star: goal, shape ``(5,)``.
        gamma_diag: ``diag(Gamma)``, shape ``(5,)``, or the full ``5 x 5`` matrix.
    """
    dv = as_array("f", f, shape=(N_MOMENTS,)) - as_array("f_star", f_star, shape=(N_MOMENTS,))
    g = _gain("gamma_diag", gamma_diag, definite=True)
    return float(dv @ g @ dv)


def first_order_velocity(
    p: npt.ArrayLike,
    y: npt.ArrayLike,
    f_star: npt.ArrayLike,
    gamma_diag: npt.ArrayLike,
    lambda_diag: npt.ArrayLike | None = None,
) -> FloatArray:
    """First-order formation law (5.32): ``[I + Jphi^T Lambda Jphi]^-1 Jphi^T Gamma (f* - y)``.

    Args:
        p: own position, shape ``(2,)``, or ``N x 2`` for ``N`` agents at once.
        y: estimate of ``f(p)``, shape ``(5,)`` (shared by all rows of ``p``) or ``N x 5``.
        f_star: goal statistics, shape ``(5,)``.
        gamma_diag: ``diag(Gamma)`` (shape ``(5,)``, >= 0) or a symmetric PSD ``5 x 5`` matrix.
        lambda_diag: ``diag(Lambda)`` or a ``5 x 5`` matrix with ``Lambda + Lambda^T >= 0``;
            ``None`` means ``Lambda = 0``.

    Returns:
        Velocity command (L/s), shape ``(2,)`` for one agent, ``N x 2`` otherwise.
    """
    pts, single = _points("p", p)
    n = pts.shape[0]
    yv = _per_agent("y", y, n, N_MOMENTS)
    fs = as_array("f_star", f_star, shape=(N_MOMENTS,))
    g = _gain("gamma_diag", gamma_diag, definite=True)
    jac = moment_jacobian(pts).reshape(n, N_MOMENTS, 2)
    return _damped_descent(jac, (fs - yv) @ g.T, lambda_diag, single)


def _damped_descent(jac: FloatArray, force: FloatArray, lambda_diag: npt.ArrayLike | None,
                    single: bool) -> FloatArray:
    """``[I + J^T Lambda J]^-1 J^T force`` per agent (``jac`` ``N x 5 x 2``, ``force`` ``N x 5``):
    the first-order laws' common step from a weighted moment error to a velocity."""
    rhs = np.einsum("nkd,nk->nd", jac, force)
    if lambda_diag is not None:
        lam = _gain("lambda_diag", lambda_diag, definite=False)
        if np.any(lam):  # Lambda = 0: [I]^-1 x is x exactly, no solve needed
            m = np.eye(2)[None, :, :] + np.einsum("nkd,kl,nle->nde", jac, lam, jac)
            rhs = np.linalg.solve(m, rhs[:, :, None])[:, :, 0]
    out: FloatArray = rhs[0] if single else rhs
    return out


def central_moments(f: npt.ArrayLike) -> FloatArray:
    """The centroid and the covariance of statistics ``f``:
    ``g(f) = [mu_x, mu_y, Sxx, Sxy, Syy] = [f1, f2, f3 - f1^2, f4 - f1 f2, f5 - f2^2]``.

    The same numbers as ``centroid_and_covariance``, as one vector in the order of ``f``
    (degrees 1, 1, 2, 2, 2, so gains on ``g`` carry the units of gains on ``f``).
    ``moments_from_central`` is the inverse: ``g`` is a bijection of the moment space, so
    ``g(f) = g(f*)`` exactly when ``f = f*``.

    Args:
        f: statistics, shape ``(5,)`` or ``N x 5`` (any length unit L: L, L, L^2, L^2, L^2).

    Returns:
        Same shape (L, L, L^2, L^2, L^2).
    """
    arr = _moment_rows("f", f)
    rows = arr.reshape(-1, N_MOMENTS)
    mx, my = rows[:, 0], rows[:, 1]
    out = np.stack([mx, my, rows[:, 2] - mx * mx, rows[:, 3] - mx * my, rows[:, 4] - my * my], axis=1)
    res: FloatArray = out.reshape(arr.shape)
    return res


def moments_from_central(g: npt.ArrayLike) -> FloatArray:
    """Inverse of ``central_moments``: ``f = [mu_x, mu_y, Sxx + mu_x^2, Sxy + mu_x mu_y, Syy + mu_y^2]``.

    Args:
        g: ``[mu_x, mu_y, Sxx, Sxy, Syy]``, shape ``(5,)`` or ``N x 5``.

    Returns:
        Same shape.
    """
    arr = _moment_rows("g", g)
    rows = arr.reshape(-1, N_MOMENTS)
    mx, my = rows[:, 0], rows[:, 1]
    out = np.stack([mx, my, rows[:, 2] + mx * mx, rows[:, 3] + mx * my, rows[:, 4] + my * my], axis=1)
    res: FloatArray = out.reshape(arr.shape)
    return res


def central_moment_jacobian(p: npt.ArrayLike, mu: npt.ArrayLike) -> FloatArray:
    """``Jc = (dg/df) Jphi(p) = Jphi(p - mu)``: rows ``[1, 0], [0, 1], [2 dx, 0], [dy, dx], [0, 2 dy]``
    with ``(dx, dy) = p - mu``.

    Args:
        p: position(s), ``(2,)`` or ``N x 2``.
        mu: the centroid, ``(2,)`` (shared) or ``N x 2`` (one per row of ``p``).

    Returns:
        Shape ``(5, 2)`` for one point, ``N x 5 x 2`` otherwise.
    """
    pts, single = _points("p", p)
    mus = _per_agent("mu", mu, pts.shape[0], 2)
    jac = moment_jacobian(pts - mus)
    return jac[0] if single else jac


def central_cost(f: npt.ArrayLike, f_star: npt.ArrayLike, w_diag: npt.ArrayLike) -> float:
    """``J_c = (g(f) - g(f*))^T W (g(f) - g(f*))`` (``g`` = ``central_moments``).

    Args:
        f: statistics, shape ``(5,)``.
        f_star: goal, shape ``(5,)``.
        w_diag: ``diag(W)``, shape ``(5,)``, or the full symmetric PSD ``5 x 5`` ``W``.
    """
    dg = central_moments(as_array("f", f, shape=(N_MOMENTS,))) - central_moments(
        as_array("f_star", f_star, shape=(N_MOMENTS,)))
    w = _gain("w_diag", w_diag, definite=True)
    return float(dg @ w @ dg)


def first_order_central_velocity(
    p: npt.ArrayLike,
    y: npt.ArrayLike,
    f_star: npt.ArrayLike,
    w_diag: npt.ArrayLike,
    lambda_diag: npt.ArrayLike | None = None,
) -> FloatArray:
    """First-order law on the central moments (ours): the centroid and the shape decoupled.

    ``p_i' = [I + Jc^T Lambda Jc]^-1 Jc^T W (g* - g(y_i))``, ``Jc = Jphi(p_i - mu_i)``,
    ``mu_i = y_i[:2]``, ``g* = g(f*)``, with ``g(f) = [mu_x, mu_y, Sxx, Sxy, Syy]``
    (``central_moments``).

    Derivation. The cost is ``J_c = (g(f) - g*)^T W (g(f) - g*)``: the centroid's distance
    from the goal's and the covariance's, weighted separately. By the chain rule, with
    ``f = (1/n) sum_j phi(p_j)``, ``dJ_c/dp_i = (2/n) Jphi(p_i)^T (dg/df)^T W (g - g*)``, and
    ``(dg/df) Jphi(p_i)`` (``dg/df`` has rows ``e1, e2, e3 - 2 mu_x e1, e4 - mu_y e1 - mu_x e2,
    e5 - 2 mu_y e2``) is the moment Jacobian at the *relative* position ``p_i - mu``. So
    with ``y_i = f`` and ``Lambda = 0`` the law is ``p_i' = -(n/2) dJ_c/dp_i``, a gradient
    flow of ``J_c``; ``Lambda`` with ``Lambda + Lambda^T >= 0`` keeps it a descent direction
    (``[I + M]^-1`` has a positive definite symmetric part when ``M + M^T >= 0``). Each agent
    needs only its own position and its estimate ``y_i`` of ``f``: the information of (5.32).

    What changes against (5.32) (``W`` diagonal, ``W_t`` on the centroid, ``W_s`` on the
    covariance): the velocity is ``W_t (mu* - mu) + 2 W_s Delta (p_i - mu)`` (for
    ``W_xy = 2 W_s``; ``Delta = C* - C``): a translation common to every agent plus a linear
    field about the centroid, whose sum over the agents is zero. With a common ``y`` and
    ``Lambda = 0`` the centroid obeys ``mu' = W_t (mu* - mu)`` exactly and the covariance
    ``C' = 2 W_s (Delta C + C Delta)``: the centroid gain no longer competes with the second
    moments' (``Gamma_s`` of (5.32) moves the centroid too, and ``4 r^2 Lambda_s`` damps its
    translation at a distance ``r`` from the *origin*). The damping ``Jc^T Lambda Jc =
    Lambda_t I + Lambda_s [[4 dx^2 + dy^2, dx dy], [dx dy, dx^2 + 4 dy^2]]`` grows with the
    distance from the centroid, not from the origin, so the law is the same wherever the
    goal is. ``W_xy = 2 W_s`` makes the covariance term the Frobenius norm
    ``W_s |C - C*|_F^2``, invariant under rotations; to second order at ``f*`` the cost is
    then (5.1) with ``Gamma = (dg/df)^T W (dg/df) = theorem7_gamma(f*, gamma0_diag=diag(W))``
    (Theorem 7's gain). Critical points: the
    translation part sums to ``n W_t (mu* - mu)`` over the agents, so ``mu = mu*``; then
    ``Delta d_i = 0`` for every ``d_i = p_i - mu``, so ``C = C*`` unless the agents are
    collinear (or all at the centroid), where ``Delta`` stretches the empty direction: those
    critical points are unstable.

    Units (``L`` length): ``W_kk`` 1 / (s L^(2 q - 2)) and ``Lambda_kk`` 1 / L^(2 q - 2)
    with ``q`` the degree of ``g_k``, exactly those of ``Gamma`` and ``Lambda`` in (5.32)
    (``g`` has the degrees of ``f``), so ``gains_mm_to_m`` converts them the same way. On the
    goal topic (``FormationGoal``) this controller reads ``gamma_diag`` as ``diag(W)`` and
    ``lambda_diag`` as ``diag(Lambda)``.

    Args:
        p: own position, shape ``(2,)``, or ``N x 2`` for ``N`` agents at once (L).
        y: estimate of ``f(p)``, shape ``(5,)`` (shared) or ``N x 5``; its first two entries
            are the agent's centroid estimate.
        f_star: goal statistics ``f*``, shape ``(5,)`` (the goal is ``g* = g(f*)``).
        w_diag: ``diag(W)`` (shape ``(5,)``, >= 0) or a symmetric PSD ``5 x 5`` ``W``.
        lambda_diag: ``diag(Lambda)`` or a ``5 x 5`` matrix with ``Lambda + Lambda^T >= 0``;
            ``None`` means ``Lambda = 0``.

    Returns:
        Velocity command (L/s), shape ``(2,)`` for one agent, ``N x 2`` otherwise.
    """
    pts, single = _points("p", p)
    n = pts.shape[0]
    yv = _per_agent("y", y, n, N_MOMENTS)
    fs = as_array("f_star", f_star, shape=(N_MOMENTS,))
    w = _gain("w_diag", w_diag, definite=True)
    jac = moment_jacobian(pts - yv[:, :2]).reshape(n, N_MOMENTS, 2)
    return _damped_descent(jac, (central_moments(fs)[None, :] - central_moments(yv)) @ w.T, lambda_diag, single)


def _damping(value: object) -> FloatArray:
    arr = as_array("damping", value)
    if arr.ndim == 0:
        return check_nonnegative("damping", float(arr)) * np.eye(2)
    if arr.shape != (2, 2):
        raise CoreValueError(f"damping: expected a scalar or shape (2, 2), got {arr.shape}")
    low = float(np.linalg.eigvalsh(arr + arr.T)[0])
    if low < 0.0:
        raise CoreValueError(f"damping: expected B + B^T positive semidefinite, got eigenvalue {low:.3g}")
    return arr


def p_acceleration(
    p: npt.ArrayLike,
    pdot: npt.ArrayLike,
    y: npt.ArrayLike,
    f_star: npt.ArrayLike,
    *,
    damping: float | npt.ArrayLike,
    gamma_diag: npt.ArrayLike,
    lambda_diag: npt.ArrayLike | None = None,
) -> FloatArray:
    """Second-order law with the P estimator (5.15).

    ``u_i = -B p_i' - Jphi^T Gamma (y_i - f*) - Jphi^T Lambda Jphi p_i'``.

    Args:
        p: position(s), ``(2,)`` or ``N x 2`` (L).
        pdot: velocity(ies), same shape as ``p`` (L/s).
        y: estimate(s) of ``f(p)``, ``(5,)`` or ``N x 5``.
        f_star: goal, ``(5,)``.
        damping: ``B``, a scalar (``B = b I``, ``b >= 0``) or a ``2 x 2`` matrix with
            ``B + B^T >= 0`` (1/s). The thesis requires ``B + B^T > 0`` for its theorems.
        gamma_diag: as in ``first_order_velocity``.
        lambda_diag: as in ``first_order_velocity`` (``None``: zero).

    Returns:
        Acceleration command (L/s^2), shape of ``p``.
    """
    return _second_order(p, pdot, y, f_star, damping, gamma_diag, lambda_diag, 0.0)


def pi_acceleration(
    p: npt.ArrayLike,
    pdot: npt.ArrayLike,
    y: npt.ArrayLike,
    f_star: npt.ArrayLike,
    *,
    damping: float | npt.ArrayLike,
    gamma_diag: npt.ArrayLike,
    lambda_diag: npt.ArrayLike | None = None,
    c: float,
) -> FloatArray:
    """Second-order law with the PI estimator (5.28): (5.15) plus ``-c zeta(p_i) p_i'``.

    ``zeta`` is ``zeta(p) = 1 + |p|^2`` (see ``zeta`` for why it satisfies (5.23)).

    Args:
        p, pdot, y, f_star, damping, gamma_diag, lambda_diag: as in ``p_acceleration``.
        c: nonlinear damping gain ``c >= 0`` (the thesis requires ``c > 0``).

    Returns:
        Acceleration command (L/s^2), shape of ``p``.
    """
    return _second_order(p, pdot, y, f_star, damping, gamma_diag, lambda_diag, check_nonnegative("c", c))


def _second_order(
    p: npt.ArrayLike,
    pdot: npt.ArrayLike,
    y: npt.ArrayLike,
    f_star: npt.ArrayLike,
    damping: float | npt.ArrayLike,
    gamma_diag: npt.ArrayLike,
    lambda_diag: npt.ArrayLike | None,
    c: float,
) -> FloatArray:
    pts, single = _points("p", p)
    n = pts.shape[0]
    vel = as_array("pdot", pdot, shape=(2,) if single else (n, 2)).reshape(n, 2)
    yv = _per_agent("y", y, n, N_MOMENTS)
    fs = as_array("f_star", f_star, shape=(N_MOMENTS,))
    b = _damping(damping)
    g = _gain("gamma_diag", gamma_diag, definite=True)
    jac = moment_jacobian(pts).reshape(n, N_MOMENTS, 2)
    u = -vel @ b.T - np.einsum("nkd,nk->nd", jac, (yv - fs) @ g.T)
    if lambda_diag is not None:
        lam = _gain("lambda_diag", lambda_diag, definite=False)
        u -= np.einsum("nkd,kl,nle,ne->nd", jac, lam, jac, vel)
    if c > 0.0:
        u -= c * _zeta_rows(pts)[:, None] * vel
    out: FloatArray = u[0] if single else u
    return out


def zeta(p: npt.ArrayLike) -> FloatArray | float:
    """Nonlinear damping weight ``zeta(p) = 1 + |p|^2`` of (5.28).

    It satisfies (5.23) for ``phi = [p; vech(p p^T)]`` with the class-K function
    ``zeta_class_k``: writing ``p_j = p_i + d`` (``|d| <= r``),
    ``|phi(p_j) - phi(p_i)|^2 <= |d|^2 + |p_i d^T + d p_i^T + d d^T|_F^2
    <= r^2 + (2 |p_i| r + r^2)^2 <= r^2 + 2 r^4 + 8 r^2 |p_i|^2 <= a(r) (1 + |p_i|^2)``
    with ``a(r) = max(r^2 + 2 r^4, 8 r^2)``. (The quartic ``1 + |p|^2 + |p|^4`` would also do;
    the quadratic is the smallest polynomial choice.) Both sides are evaluated in one length
    unit; the ``1`` makes ``zeta`` unit dependent, like ``c``.

    Args:
        p: ``(2,)`` or ``N x 2``.

    Returns:
        A float for one point, shape ``(N,)`` otherwise.
    """
    pts, single = _points("p", p)
    out = _zeta_rows(pts)
    return float(out[0]) if single else out


def _zeta_rows(pts: FloatArray) -> FloatArray:
    out: FloatArray = 1.0 + np.sum(pts * pts, axis=1)
    return out


def zeta_class_k(r: float) -> float:
    """The class-K bound ``a(r) = max(r^2 + 2 r^4, 8 r^2)`` with which ``zeta`` satisfies (5.23).

    ``|phi(p_i) - phi(p_j)|^2 <= a(|p_i - p_j|) zeta(p_i)`` for all ``p_i, p_j``; with ``r`` the
    swarm diameter bound of (5.22) this is (5.23).
    """
    rv = check_nonnegative("r", r)
    return max(rv * rv + 2.0 * rv**4, 8.0 * rv * rv)


def small_gain_margin(
    gamma_diag: npt.ArrayLike, lambda_diag: npt.ArrayLike, a0: float, n_max: int
) -> float:
    """Margin of the small-gain condition (5.21) (positive when it holds).

    ``a0 (1 - cos(pi / n_max)) lambda_min(Lambda + Lambda^T) - lambda_max(Gamma)``;
    ``2 a0 (1 - cos(pi / n))`` is the algebraic connectivity of an ``n``-agent chain with equal
    weights ``a0``, the worst connected graph (5.20). Units: those of ``Gamma`` (the condition
    is not unit invariant, see the module docstring).

    Args:
        gamma_diag: ``diag(Gamma)`` or the symmetric ``5 x 5`` ``Gamma``.
        lambda_diag: ``diag(Lambda)`` or the ``5 x 5`` ``Lambda``.
        a0: equal estimator weight ``a0 > 0`` (1/s).
        n_max: upper bound on the number of agents, ``>= 2``.
    """
    g = _gain("gamma_diag", gamma_diag, definite=True)
    lam = _gain("lambda_diag", lambda_diag, definite=False)
    a0v = check_positive("a0", a0)
    if isinstance(n_max, bool) or not isinstance(n_max, int | np.integer) or n_max < 2:
        raise CoreValueError(f"n_max: expected an integer >= 2, got {n_max!r}")
    eps_half = a0v * (1.0 - math.cos(math.pi / int(n_max)))
    lam_min = float(np.linalg.eigvalsh(lam + lam.T)[0])
    gam_max = float(np.linalg.eigvalsh(g)[-1])
    return eps_half * lam_min - gam_max


def small_gain_ok(gamma_diag: npt.ArrayLike, lambda_diag: npt.ArrayLike, a0: float, n_max: int) -> bool:
    """Whether (5.21) ``lambda_max(Gamma) < a0 (1 - cos(pi / n_max)) lambda_min(Lambda + Lambda^T)``.

    Args: as in ``small_gain_margin``.
    """
    return small_gain_margin(gamma_diag, lambda_diag, a0, n_max) > 0.0


def moments_mm_to_m(f_mm: npt.ArrayLike) -> FloatArray:
    """Moments in millimetre units to metre units (degree ``q`` scales by ``1e-3^q``).

    Args:
        f_mm: shape ``(5,)`` or ``N x 5`` (mm, mm, mm^2, mm^2, mm^2).

    Returns:
        Same shape (m, m, m^2, m^2, m^2).
    """
    arr = _moment_rows("f_mm", f_mm)
    out: FloatArray = arr * np.array([_MM_PER_M ** (-q) for q in MOMENT_DEGREES])
    return out


def moments_m_to_mm(f_m: npt.ArrayLike) -> FloatArray:
    """Inverse of ``moments_mm_to_m``."""
    arr = _moment_rows("f_m", f_m)
    out: FloatArray = arr * np.array([_MM_PER_M**q for q in MOMENT_DEGREES])
    return out


def _moment_rows(name: str, value: object) -> FloatArray:
    arr = as_array(name, value)
    if arr.shape[-1:] != (N_MOMENTS,) or arr.ndim > 2:
        raise CoreValueError(f"{name}: expected shape (5,) or (N, 5), got {arr.shape}")
    return arr


def gains_mm_to_m(gain_mm: npt.ArrayLike) -> FloatArray:
    """Trajectory-preserving conversion of ``Gamma`` or ``Lambda`` from mm to m units.

    ``G_m = D G_mm D``, ``D = diag(1, 1, 1e3, 1e3, 1e3)``: entry ``(k, l)`` scales by
    ``1e3^(q_k + q_l - 2)``, a diagonal entry by ``1e3^(2 q - 2)``. With both ``Gamma`` and
    ``Lambda`` converted, every law in this module gives ``p_m(t) = p_mm(t) / 1000`` (velocity
    in m/s = mm/s command / 1000), and ``J_m = J_mm / 1e6``. Example: the thesis's e-puck
    ``Gamma = diag(8, 8, 0.01, 0.01, 0.01)`` (mm) is ``diag(8, 8, 1e4, 1e4, 1e4)`` (m).

    Args:
        gain_mm: the diagonal, shape ``(5,)``, or a ``5 x 5`` matrix, in mm units.

    Returns:
        Same shape, in metre units.
    """
    arr = as_array("gain_mm", gain_mm)
    if arr.shape == (N_MOMENTS,):
        out: FloatArray = arr * _D_MM_TO_M**2
        return out
    if arr.shape == (N_MOMENTS, N_MOMENTS):
        full: FloatArray = _D_MM_TO_M[:, None] * arr * _D_MM_TO_M[None, :]
        return full
    raise CoreValueError(f"gain_mm: expected shape (5,) or (5, 5), got {arr.shape}")


def gains_m_to_mm(gain_m: npt.ArrayLike) -> FloatArray:
    """Inverse of ``gains_mm_to_m``."""
    arr = as_array("gain_m", gain_m)
    if arr.shape == (N_MOMENTS,):
        out: FloatArray = arr / _D_MM_TO_M**2
        return out
    if arr.shape == (N_MOMENTS, N_MOMENTS):
        full: FloatArray = arr / (_D_MM_TO_M[:, None] * _D_MM_TO_M[None, :])
        return full
    raise CoreValueError(f"gain_m: expected shape (5,) or (5, 5), got {arr.shape}")


def theorem7_gamma(
    f_star: npt.ArrayLike, *, gamma0_diag: npt.ArrayLike = (1.0, 1.0, 1.0, 1.0, 1.0)
) -> FloatArray:
    """Theorem 7 gain (Appendix B, B.14-B.24): ``Gamma = A^T diag(gamma0) A``.

    With ``mu = f*[:2]`` and the goal covariance ``C = [[f*_3 - mu_x^2, f*_4 - mu_x mu_y],
    [f*_4 - mu_x mu_y, f*_5 - mu_y^2]] = U diag(c) U^T`` (``numpy.linalg.eigh``: ascending
    ``c``, principal axes in the columns of ``U``), the change of coordinates
    ``p_i' = U^T (p_i - mu)`` maps the moments by the affine ``W(f) = A f + b`` with
    ``W(f*) = [0, 0, c_1, 0, c_2]`` (the special form B.2, in our moment order). For that form
    any diagonal gain works, so ``J`` with ``Gamma = A^T diag(gamma0) A`` equals the
    special-form cost of the transformed swarm, and at every bad critical point of ``J``
    (``f != f*``) with at least ``n >= 3`` agents the Hessian has a negative eigenvalue.
    ``A`` does not depend on ``n``.

    Args:
        f_star: a realisable goal (``C >= 0``), shape ``(5,)``, any length unit.
        gamma0_diag: the diagonal gain ``> 0`` in the principal frame, shape ``(5,)``
            (same order ``[x', y', x'^2, x'y', y'^2]``).

    Returns:
        Symmetric positive definite ``5 x 5`` ``Gamma`` (for use as ``gamma_diag``).
    """
    fs = as_array("f_star", f_star, shape=(N_MOMENTS,))
    g0 = as_array("gamma0_diag", gamma0_diag, shape=(N_MOMENTS,))
    if np.any(g0 <= 0.0):
        raise CoreValueError(f"gamma0_diag: expected entries > 0, got {g0.tolist()}")
    mu, cov = centroid_and_covariance(fs)
    scale = max(1.0, float(np.max(np.abs(fs[2:]))))
    c, u = np.linalg.eigh(cov)
    if c[0] < -1e-12 * scale:
        raise CoreValueError(
            f"f_star: expected realisable moments (goal covariance >= 0), got eigenvalue {c[0]:.3g}"
        )

    def linear_w(df: FloatArray) -> FloatArray:
        # linear part of W: dx -> U^T dx, (dx, dX) -> U^T (dX - mu dx^T - dx mu^T) U
        dx = df[:2]
        dxx = np.array([[df[2], df[3]], [df[3], df[4]]])
        t1 = u.T @ dx
        t2 = u.T @ (dxx - np.outer(mu, dx) - np.outer(dx, mu)) @ u
        return np.array([t1[0], t1[1], t2[0, 0], t2[0, 1], t2[1, 1]])

    a = np.column_stack([linear_w(e) for e in np.eye(N_MOMENTS)])
    gamma: FloatArray = a.T @ np.diag(g0) @ a
    return 0.5 * (gamma + gamma.T)
