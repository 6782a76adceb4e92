"""Cooperative target localization (thesis Ch. 6), ROS-free and numpy only.

Sensors at ``p_i`` measure a target at ``x_t`` (any length unit; the parameters are in that unit).

Sensor models (:class:`SensorModel`, 6.1.1):

* ``range_bearing``: ``z_i = x_t + v_i`` with the covariance ``diag(f_r(r), alpha f_r(r))`` in the
  sensor's range/bearing frame, ``f_r(r) = a2 (r - a1)^2 + a0`` (6.3-6.4; sweet spot ``r = a1``).
  In the plane it is ``Rot(theta) diag(f_r, alpha f_r) Rot(theta)^T`` with ``theta = angle(p_i - x_t)``
  and ``Rot(theta) = T_i^T`` of (6.11). The thesis writes ``T_i R_i T_i^T``, which puts the range
  variance along ``(cos theta, -sin theta)``, the mirror image of the line of sight; the gradient
  law (6.10) maps polar gradients with ``T_i^T``, which only fits ``T_i^T R_i T_i``. We use that.
* ``range_only``: ``z_i = |x_t - p_i| + v_i`` with variance ``f_r(r)``, linearised (6.5-6.7) at a
  point ``x_0``: ``h = (x_0 - p_i) / |x_0 - p_i|`` and ``z~_i = z_i - |x_0 - p_i| + h . x_0 ~ h . x_t``
  (the thesis's ``H_i`` is ``-h``; the sign drops out of every information term).

Each model contributes the information ``Y_i = H_i^T R_i^-1 H_i`` (2 x 2) and the information vector
``y_i = H_i^T R_i^-1 z_i`` (:func:`information`); a target outside the sensing range contributes
nothing (the thesis's "R_i = infinity"). The polar derivatives ``dY_i/dr_i`` and ``dY_i/dtheta_i``
come with them, in closed form.

Fusion:

* One-time (6.23-6.24): ``P = (sum_i Y_i)^-1``, ``x^ = P sum_i y_i`` (:func:`fuse`), with
  ``P^r_i = -P (dY_i/dr_i) P`` and ``P^theta_i = -P (dY_i/dtheta_i) P`` (6.25-6.29; :func:`sensitivities`).
* Kalman-Bucy (6.33-6.44): ``P' = F P + P F^T + Q - n P C P``, ``x^' = F x^ + u_t + n P (y - C x^)``
  with ``C = Ave(Y_i)``, ``y = Ave(y_i)``, and the sensitivities ``P^r_i``, ``P^theta_i`` integrated
  alongside (:class:`KalmanBucy`). The thesis prints the source term of (6.36-6.37) as
``+ P (dY_i/dr) P``; differentiating ``-n P C P`` with ``n C = sum_j Y_j`` gives ``- P (dY_i/dr) P``,
which is also what its (6.38-6.39) state once ``dY_i/dr`` is written out (as (6.25) and (6.27) do).

Motion (6.10): ``u_i = -Gamma T_i^T [dJ/dr_i, (1/r_i) dJ/dtheta_i]``, the Cartesian gradient of
``J = det P`` (6.17-6.18) or ``tr P`` (6.19-6.20) (:func:`cost_gradient`, :func:`gradient_control`).

Decentralized (:class:`Fusion`, one :class:`Tracker` per target): every agent runs a PI
average-consensus estimator (6.21-6.22, ``estimators.ConsensusEstimator``) on
``[Y11, Y12, Y22, y1, y2]`` of its own measurement of each target, and from
its output (``C_i``, ``y_i``) either inverts (one-time: ``P_i = (n C_i)^-1``, ``x^_i = P_i n y_i``)
or integrates its own ``P_i, x^_i, P^r_i, P^theta_i`` (Kalman). The polar coordinates of
``Y_i`` and of the control use the agent's own estimate (6.31); until an agent has one (its first
step) they use its measurement (6.30). Several targets (6.5.2): one tracker per target, and
the controls blended with weights (:func:`blend`, 6.49).

Noise: a measurement sample has the covariance ``R_i(r)`` (what the one-time scheme fuses). The
Kalman-Bucy filter takes a noise *density*; for samples every ``dt`` it is ``R_i(r) dt``
(:class:`KalmanBucy` is told ``dt`` and scales ``C`` and ``y`` by ``1 / dt``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from swarm_agent_pkg.core.estimators import ConsensusEstimator, EstimatorState, consensus_radius
from swarm_agent_pkg.core.graph import laplacian, radius_graph
from swarm_common.validate import CoreValueError, as_array, check_positive

__all__ = [
    "COSTS",
    "MODEL_KINDS",
    "SCHEMES",
    "Fusion",
    "FusionState",
    "Information",
    "KalmanBucy",
    "KalmanState",
    "LocalizationRun",
    "SensorModel",
    "TargetMotion",
    "TargetSpec",
    "Tracker",
    "TrackerState",
    "blend",
    "cost",
    "cost_gradient",
    "fuse",
    "gradient_control",
    "information",
    "information_vector",
    "measurement_covariance",
    "noise_factor",
    "pack_info",
    "polar",
    "radius_adjacency",
    "radius_neighbors",
    "reading_position",
    "rotation",
    "sample_measurement",
    "sensitivities",
    "simulate_localization",
    "unpack_info",
]

FloatArray = npt.NDArray[np.float64]
ModelKind = Literal["range_bearing", "range_only"]
Scheme = Literal["onetime", "kalman"]
Cost = Literal["det", "trace"]

MODEL_KINDS: tuple[str, ...] = ("range_bearing", "range_only")
SCHEMES: tuple[str, ...] = ("onetime", "kalman")
COSTS: tuple[str, ...] = ("det", "trace")

_J = np.array([[0.0, -1.0], [1.0, 0.0]])  # d Rot(theta) / d theta = J Rot(theta)


def _finite_positive(name: str, value: object, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise CoreValueError(f"{name}: expected a number, got {value!r}")
    v = float(value)
    if math.isnan(v) or (v < 0.0 if allow_zero else v <= 0.0) or (math.isinf(v) and name != "range_max"):
        want = ">= 0" if allow_zero else "> 0"
        raise CoreValueError(f"{name}: expected a finite number {want}, got {value!r}")
    return v


@dataclass(frozen=True)
class SensorModel:
    """One sensor's noise model (6.3-6.5); lengths in the caller's unit.

    Attributes:
        kind: ``range_bearing`` or ``range_only``.
        a0, a1, a2: ``f_r(r) = a2 (r - a1)^2 + a0`` (``a0 > 0``: variance at the sweet spot ``a1``).
        alpha: bearing variance factor (6.4); range-bearing only.
        range_max: sensing radius; beyond it the sensor sees nothing (default: unlimited).
    """

    kind: ModelKind = "range_bearing"
    a0: float = 0.3528
    a1: float = 15.625
    a2: float = 0.0008
    alpha: float = 5.0
    range_max: float = math.inf

    def __post_init__(self) -> None:
        if self.kind not in MODEL_KINDS:
            raise CoreValueError(f"kind: expected one of {', '.join(MODEL_KINDS)}, got {self.kind!r}")
        _finite_positive("a0", self.a0)
        _finite_positive("a1", self.a1, allow_zero=True)
        _finite_positive("a2", self.a2, allow_zero=True)
        _finite_positive("alpha", self.alpha)
        _finite_positive("range_max", self.range_max)

    def f_r(self, r: float) -> float:
        """Range variance (6.3)."""
        return self.a2 * (r - self.a1) ** 2 + self.a0

    def df_r(self, r: float) -> float:
        """``d f_r / d r``."""
        return 2.0 * self.a2 * (r - self.a1)

    def sees(self, r: float) -> bool:
        return r <= self.range_max

    def scaled(self, length_scale: float) -> SensorModel:
        """The same model with lengths multiplied by ``length_scale`` (variances by its square)."""
        s = check_positive("length_scale", length_scale)
        return replace(self, a0=self.a0 * s * s, a1=self.a1 * s, a2=self.a2, range_max=self.range_max * s)


def rotation(theta: float) -> FloatArray:
    """``Rot(theta) = T_i^T``: columns are the range direction and the bearing direction."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def polar(p: object, x: object) -> tuple[float, float]:
    """``(r, theta)`` of the sensor ``p`` about the target ``x``: ``theta = angle(p - x)``."""
    d = as_array("p", p, shape=(2,)) - as_array("x", x, shape=(2,))
    return float(math.hypot(d[0], d[1])), float(math.atan2(d[1], d[0]))


@dataclass(frozen=True)
class Information:
    """One sensor's information about the target, and its polar derivatives.

    Attributes:
        Y: ``H^T R^-1 H`` (2 x 2); zero when the target is out of range.
        dy_dr, dy_dtheta: its derivatives with respect to the sensor's polar coordinates about
            the (assumed) target, ``(r, theta)``; the target and the linearisation point held.
        r, theta: those coordinates.
        seen: whether the target is within range.
    """

    Y: FloatArray
    dy_dr: FloatArray
    dy_dtheta: FloatArray
    r: float
    theta: float
    seen: bool


def information(model: SensorModel, p: object, x: object, x_lin: object | None = None) -> Information:
    """The information ``Y_i`` of a sensor at ``p`` about a target assumed at ``x``.

    ``x_lin`` is the range-only linearisation point (default ``x``); ignored for range-bearing.
    """
    r, theta = polar(p, x)
    zero = np.zeros((2, 2))
    if not model.sees(r):
        return Information(zero, zero, zero, r, theta, False)
    if r == 0.0:
        raise CoreValueError("p: the sensor sits on the assumed target (r = 0); its bearing is undefined")
    f, df = model.f_r(r), model.df_r(r)
    u = np.array([math.cos(theta), math.sin(theta)])  # line of sight, target -> sensor
    if model.kind == "range_bearing":
        rot = rotation(theta)
        y = rot @ np.diag([1.0 / f, 1.0 / (model.alpha * f)]) @ rot.T
        dr = -(df / f**2) * (rot @ np.diag([1.0, 1.0 / model.alpha]) @ rot.T)
        dth = _J @ y - y @ _J
        return Information(y, dr, dth, r, theta, True)
    pa = as_array("p", p, shape=(2,))
    x0 = as_array("x", x, shape=(2,)) if x_lin is None else as_array("x_lin", x_lin, shape=(2,))
    d0 = float(np.linalg.norm(x0 - pa))
    if d0 == 0.0:
        raise CoreValueError("x_lin: the range-only sensor sits on its linearisation point")
    h = (x0 - pa) / d0
    y = np.outer(h, h) / f
    # Cartesian derivatives in the sensor position p (x, x_lin held): dh/dp = -(I - h h^T) / d0,
    # d(1/f)/dp = -(df / f^2) u; polar: d/dr = u . grad, d/dtheta = r u_perp . grad
    dh = -(np.eye(2) - np.outer(h, h)) / d0  # column k: dh/dp_k
    grads = []
    for k in range(2):
        grads.append((np.outer(dh[:, k], h) + np.outer(h, dh[:, k])) / f - (df / f**2) * u[k] * np.outer(h, h))
    u_perp = np.array([-u[1], u[0]])
    dr = u[0] * grads[0] + u[1] * grads[1]
    dth = r * (u_perp[0] * grads[0] + u_perp[1] * grads[1])
    return Information(y, dr, dth, r, theta, True)


def information_vector(model: SensorModel, p: object, z: object, info: Information,
                       x_lin: object | None = None) -> FloatArray:
    """``y_i = H^T R^-1 z~_i`` for the measurement ``z`` (range-bearing: a position ``(2,)``;
    range-only: a range, linearised at ``x_lin``), with ``R`` from ``info``."""
    if not info.seen:
        return np.zeros(2)
    if model.kind == "range_bearing":
        zz = as_array("z", z, shape=(2,))
        out: FloatArray = info.Y @ zz
        return out
    zr = float(np.asarray(z, dtype=np.float64).reshape(-1)[0])
    if x_lin is None:
        raise CoreValueError("x_lin: a range-only measurement needs its linearisation point")
    pa = as_array("p", p, shape=(2,))
    x0 = as_array("x_lin", x_lin, shape=(2,))
    d0 = float(np.linalg.norm(x0 - pa))
    h = (x0 - pa) / d0
    z_lin = zr - d0 + float(h @ x0)
    return np.asarray(h * z_lin / model.f_r(info.r), dtype=np.float64)


def sample_measurement(model: SensorModel, p: object, x_t: object, rng: np.random.Generator) -> FloatArray | None:
    """A noisy measurement of the true target ``x_t`` from ``p`` (``None`` when out of range):
    range-bearing ``(2,)`` drawn with ``Rot diag(f_r, alpha f_r) Rot^T``; range-only ``(1,)``."""
    r, theta = polar(p, x_t)
    if not model.sees(r):
        return None
    f = model.f_r(r)
    xt = as_array("x_t", x_t, shape=(2,))
    if model.kind == "range_only":
        return np.array([r + math.sqrt(f) * rng.standard_normal()])
    local = np.array([math.sqrt(f), math.sqrt(model.alpha * f)]) * rng.standard_normal(2)
    return np.asarray(xt + rotation(theta) @ local, dtype=np.float64)


def measurement_covariance(model: SensorModel, p: object, x_t: object) -> FloatArray:
    """The covariance of :func:`sample_measurement` (``(2, 2)``, or ``(1, 1)`` range-only)."""
    r, theta = polar(p, x_t)
    f = model.f_r(r)
    if model.kind == "range_only":
        return np.array([[f]])
    rot = rotation(theta)
    return np.asarray(rot @ np.diag([f, model.alpha * f]) @ rot.T, dtype=np.float64)


# ------------------------------------------------------------------ fusion and gradients
def _inverse(name: str, m: FloatArray) -> FloatArray | None:
    """``m^-1`` for a symmetric 2 x 2 information matrix, or None while it is (near) singular.

    In closed form (this runs per sensor and step): the eigenvalues of the symmetrised
    ``[[a, b], [b, c]]`` are ``ev1 = (a + c) / 2 + sqrt(((a - c) / 2)^2 + b^2)`` and ``ev0 = det / ev1``
    (no cancellation), the inverse is the adjugate over the determinant.
    """
    a, c = float(m[0, 0]), float(m[1, 1])
    b = 0.5 * (float(m[0, 1]) + float(m[1, 0]))
    ev1 = 0.5 * (a + c) + math.hypot(0.5 * (a - c), b)
    det = a * c - b * b
    if not (math.isfinite(ev1) and math.isfinite(det)) or ev1 <= 0.0:
        return None
    ev0 = det / ev1
    if not (ev0 > 1e-12 * max(ev1, 1e-300) and ev0 > 0.0):
        return None
    return np.array([[c / det, -b / det], [-b / det, a / det]])


def fuse(infos: Sequence[FloatArray], vectors: Sequence[FloatArray]) -> tuple[FloatArray | None, FloatArray | None]:
    """Centralized one-time fusion (6.23-6.24): ``(P, x^)``, or ``(None, None)`` while ``sum Y`` is singular."""
    total = np.sum(np.asarray(infos, dtype=np.float64).reshape(-1, 2, 2), axis=0)
    vec = np.sum(np.asarray(vectors, dtype=np.float64).reshape(-1, 2), axis=0)
    p = _inverse("sum Y", total)
    if p is None:
        return None, None
    return p, p @ vec


def sensitivities(p_global: FloatArray, info: Information) -> tuple[FloatArray, FloatArray]:
    """One-time ``P^r_i = -P (dY_i/dr) P`` (6.25, 6.27) and ``P^theta_i = -P (dY_i/dtheta) P`` (6.26, 6.28)."""
    return -p_global @ info.dy_dr @ p_global, -p_global @ info.dy_dtheta @ p_global


def cost(p_global: FloatArray, kind: Cost) -> float:
    """``det P`` (D-optimal, 6.8) or ``tr P`` (A-optimal, 6.9)."""
    if kind == "det":
        return float(np.linalg.det(p_global))
    if kind == "trace":
        return float(np.trace(p_global))
    raise CoreValueError(f"cost: expected one of {', '.join(COSTS)}, got {kind!r}")


def cost_gradient(p_global: FloatArray, p_r: FloatArray, p_theta: FloatArray, kind: Cost) -> tuple[float, float]:
    """``(dJ/dr_i, dJ/dtheta_i)``: (6.17-6.18) for ``det``, (6.19-6.20) for ``trace``."""
    if kind == "det":  # det P tr(P^-1 dP) = tr(adj(P) dP) (Jacobi's formula), for the 2 x 2 P in closed form
        (p11, p12), (p21, p22) = p_global.tolist()

        def d_det(dp: FloatArray) -> float:
            (q11, q12), (q21, q22) = dp.tolist()
            return float(p22 * q11 - p12 * q21 - p21 * q12 + p11 * q22)

        return d_det(p_r), d_det(p_theta)
    if kind == "trace":
        return float(np.trace(p_r)), float(np.trace(p_theta))
    raise CoreValueError(f"cost: expected one of {', '.join(COSTS)}, got {kind!r}")


def gradient_control(gain: object, r: float, theta: float, dj_dr: float, dj_dtheta: float) -> FloatArray:
    """(6.10): ``u_i = -Gamma T_i^T [dJ/dr, (1/r) dJ/dtheta]``; ``gain`` a scalar or a 2 x 2 matrix."""
    g = np.asarray(gain, dtype=np.float64)
    gm = g * np.eye(2) if g.ndim == 0 else as_array("gain", g, shape=(2, 2))
    if r <= 0.0:
        return np.zeros(2)
    out: FloatArray = -gm @ (rotation(theta) @ np.array([dj_dr, dj_dtheta / r]))
    return out


def blend(controls: object, weights: Sequence[float] | None = None) -> FloatArray:
    """(6.49): ``u_i = sum_j w_ij u_ij`` with ``w_ij > 0``, ``sum_j w_ij = 1`` (default equal)."""
    us = np.asarray(controls, dtype=np.float64).reshape(-1, 2)
    if us.shape[0] == 0:
        return np.zeros(2)
    w = np.full(us.shape[0], 1.0 / us.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (us.shape[0],) or np.any(~(w > 0.0)) or abs(float(w.sum()) - 1.0) > 1e-9:
        raise CoreValueError(f"weights: expected {us.shape[0]} positive weights summing to 1, got {w.tolist()}")
    out: FloatArray = w @ us
    return out


def pack_info(y_mat: FloatArray, y_vec: FloatArray) -> FloatArray:
    """``[Y11, Y12, Y22, y1, y2]``: the five scalars the consensus carries (Y is symmetric)."""
    return np.array([y_mat[0, 0], y_mat[0, 1], y_mat[1, 1], y_vec[0], y_vec[1]], dtype=np.float64)


def unpack_info(v: object) -> tuple[FloatArray, FloatArray]:
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    if a.size != 5:
        raise CoreValueError(f"info: expected 5 values [Y11, Y12, Y22, y1, y2], got {a.size}")
    return np.array([[a[0], a[1]], [a[1], a[2]]]), a[3:5].copy()


# ------------------------------------------------------------------ Kalman-Bucy
@dataclass
class KalmanState:
    """One Kalman-Bucy filter's state: ``P``, ``x^`` and the sensitivities ``P^r``, ``P^theta``."""

    P: FloatArray
    x: FloatArray
    Pr: FloatArray
    Ptheta: FloatArray


@dataclass(frozen=True)
class KalmanBucy:
    """(6.33-6.44) for the target model ``x_t' = F x_t + u_t + w``, ``E[w w^T] = Q``.

    The step integrates ``P, x^, P^r, P^theta`` over ``dt`` with ``C``, ``y`` (network averages of
    the information per sample) and the sensor's ``dY/dr``, ``dY/dtheta`` held: classical RK4 in
    as many substeps as keep ``h n |C P| <= 0.5`` (the Riccati term is stiff when the
    information is large). Information per sample becomes a density by ``1 / sample_dt``.
    """

    n: int
    Q: FloatArray = field(default_factory=lambda: np.zeros((2, 2)))
    F: FloatArray = field(default_factory=lambda: np.zeros((2, 2)))
    u_t: FloatArray = field(default_factory=lambda: np.zeros(2))
    sample_dt: float = 1.0

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or not isinstance(self.n, (int, np.integer)) or self.n < 1:
            raise CoreValueError(f"n: expected the number of sensors (integer >= 1), got {self.n!r}")
        object.__setattr__(self, "Q", as_array("Q", self.Q, shape=(2, 2)))
        object.__setattr__(self, "F", as_array("F", self.F, shape=(2, 2)))
        object.__setattr__(self, "u_t", as_array("u_t", self.u_t, shape=(2,)))
        check_positive("sample_dt", self.sample_dt)
        if np.any(np.linalg.eigvalsh(0.5 * (self.Q + self.Q.T)) < 0.0):
            raise CoreValueError("Q: expected a positive semi-definite process noise")

    def derivative(self, s: KalmanState, c: FloatArray, y: FloatArray, dyr: FloatArray,
                   dyth: FloatArray) -> KalmanState:
        """(6.40), (6.41), (6.43), (6.44) with the densities ``c / sample_dt``, ``y / sample_dt``."""
        n, f = self.n, self.F
        cd, yd = c / self.sample_dt, y / self.sample_dt
        dyr_d, dyth_d = dyr / self.sample_dt, dyth / self.sample_dt
        pcp = s.P @ cd @ s.P
        dp = f @ s.P + s.P @ f.T + self.Q - n * pcp
        dx = f @ s.x + self.u_t + n * s.P @ (yd - cd @ s.x)

        def sens(pk: FloatArray, dyk: FloatArray) -> FloatArray:
            out: FloatArray = f @ pk + pk @ f.T - n * pk @ cd @ s.P - n * s.P @ cd @ pk - s.P @ dyk @ s.P
            return out

        return KalmanState(dp, dx, sens(s.Pr, dyr_d), sens(s.Ptheta, dyth_d))

    def step(self, s: KalmanState, c: object, y: object, dyr: object, dyth: object, dt: float) -> KalmanState:
        """Advance by ``dt`` (module docstring)."""
        step = check_positive("dt", dt)
        cm = as_array("C", c, shape=(2, 2))
        yv = as_array("y", y, shape=(2,))
        dr = as_array("dy_dr", dyr, shape=(2, 2))
        dth = as_array("dy_dtheta", dyth, shape=(2, 2))
        stiff = self.n * float(np.linalg.norm(cm / self.sample_dt, 2) * np.linalg.norm(s.P, 2))
        stiff += float(np.linalg.norm(self.F, 2))
        m = max(1, math.ceil(step * stiff / 0.5))
        h = step / m
        cur = s
        for _ in range(m):
            k1 = self.derivative(cur, cm, yv, dr, dth)
            k2 = self.derivative(_axpy(cur, k1, h / 2), cm, yv, dr, dth)
            k3 = self.derivative(_axpy(cur, k2, h / 2), cm, yv, dr, dth)
            k4 = self.derivative(_axpy(cur, k3, h), cm, yv, dr, dth)
            cur = KalmanState(*(getattr(cur, a) + h / 6 * (getattr(k1, a) + 2 * getattr(k2, a) + 2 * getattr(k3, a)
                                                          + getattr(k4, a)) for a in ("P", "x", "Pr", "Ptheta")))
            cur.P = 0.5 * (cur.P + cur.P.T)
        return cur


def _axpy(s: KalmanState, d: KalmanState, h: float) -> KalmanState:
    return KalmanState(s.P + h * d.P, s.x + h * d.x, s.Pr + h * d.Pr, s.Ptheta + h * d.Ptheta)


# ------------------------------------------------------------------ one agent
@dataclass
class TrackerState:
    """One agent's belief about one target.

    Attributes:
        P, x: the agent's ``P_i`` and target estimate ``x^_i`` (None until it has them).
        Pr, Ptheta: its sensitivities (6.27-6.28 or 6.43-6.44) for its own polar coordinates.
        x_lin: the range-only linearisation point in use.
        info: its own sensor's information this cycle (None without a measurement).
    """

    P: FloatArray | None = None
    x: FloatArray | None = None
    Pr: FloatArray = field(default_factory=lambda: np.zeros((2, 2)))
    Ptheta: FloatArray = field(default_factory=lambda: np.zeros((2, 2)))
    x_lin: FloatArray | None = None
    info: Information | None = None


@dataclass(frozen=True)
class Tracker:
    """One agent's fusion of one target from the consensus averages (module docstring).

    The consensus itself runs in :class:`Fusion` (one estimator for all targets); a tracker
    makes the agent's input to it (:meth:`local_input`) and turns its output into ``P_i``,
    ``x^_i`` and the sensitivities (:meth:`update`).

    Attributes:
        model: this agent's sensor.
        n: number of sensors in the network (known to every agent, as in the thesis).
        scheme: ``onetime`` or ``kalman``.
        kalman: the target model and noise for ``kalman`` (``n`` must match).
        x_lin: fixed range-only linearisation point (the thesis: (100, 100)); default: the
            agent's current estimate. A range-only agent without a fixed point and without an
            estimate has no input yet (it cannot place its own range).
    """

    model: SensorModel
    n: int
    scheme: Scheme = "onetime"
    kalman: KalmanBucy | None = None
    x_lin: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise CoreValueError(f"scheme: expected one of {', '.join(SCHEMES)}, got {self.scheme!r}")
        if isinstance(self.n, bool) or not isinstance(self.n, (int, np.integer)) or self.n < 1:
            raise CoreValueError(f"n: expected the number of sensors (integer >= 1), got {self.n!r}")
        if self.scheme == "kalman":
            if self.kalman is None:
                raise CoreValueError("kalman: the kalman scheme needs a KalmanBucy model (Q, F, u_t)")
            if self.kalman.n != self.n:
                raise CoreValueError(f"kalman.n: expected {self.n} like the tracker, got {self.kalman.n}")

    def guess(self, p: FloatArray, z: FloatArray | None) -> FloatArray | None:
        """Where a measurement alone puts the target (6.30): the point for range-bearing; for
        range-only the point at the measured range towards the linearisation point (if fixed)."""
        if z is None:
            return None
        if self.model.kind == "range_bearing":
            return np.asarray(z, dtype=np.float64).reshape(2).copy()
        if self.x_lin is None:
            return None
        d = np.asarray(self.x_lin, dtype=np.float64) - p
        nd = float(np.linalg.norm(d))
        return None if nd == 0.0 else p + d / nd * float(np.asarray(z).reshape(-1)[0])

    def local_input(self, state: TrackerState, p: object, z: object | None) -> tuple[FloatArray, TrackerState]:
        """This agent's consensus input ``[Y11, Y12, Y22, y1, y2]`` for the measurement ``z`` (or
        None: zeros), about its estimate (6.31) or, before it has one, the measurement (6.30)."""
        pa = as_array("p", p, shape=(2,))
        za = None if z is None else np.asarray(z, dtype=np.float64).reshape(-1)
        assumed = state.x if state.x is not None else self.guess(pa, za)
        if self.x_lin is not None:
            x_lin: FloatArray | None = np.asarray(self.x_lin, dtype=np.float64)
        else:
            x_lin = assumed
        new = replace(state, x_lin=x_lin, info=None)
        if za is None or assumed is None or x_lin is None:
            return np.zeros(5), new
        info = information(self.model, pa, assumed, x_lin)
        new.info = info
        return pack_info(info.Y, information_vector(self.model, pa, za, info, x_lin)), new

    def init(self, p: object, z: object | None) -> tuple[FloatArray, TrackerState]:
        """A fresh state and its consensus input; ``kalman`` starts from the own measurement's
        covariance and the measurement (6.42) where it has one it can invert."""
        r, st = self.local_input(TrackerState(), p, z)
        if self.scheme == "kalman" and st.info is not None:
            p0 = _inverse("Y", st.info.Y)
            g = self.guess(as_array("p", p, shape=(2,)), np.asarray(z, dtype=np.float64).reshape(-1))
            if p0 is not None and g is not None:  # sensitivities (6.27-6.28) with P_i(0) for P_global(0)
                st.P, st.x = p0, g
                st.Pr, st.Ptheta = sensitivities(p0, st.info)
        return r, st

    def update(self, state: TrackerState, p: object, avg: object, dt: float) -> TrackerState:
        """From the consensus output ``avg = Ave([Y, y])``: one-time inverts (6.23-6.29), Kalman
        integrates (6.40-6.44) over ``dt`` (starting from the fused one-time estimate)."""
        c, y = unpack_info(avg)
        info = state.info
        if info is None and state.x is not None:  # no own measurement: derivatives about the estimate
            info = information(self.model, as_array("p", p, shape=(2,)), state.x,
                               state.x_lin if state.x_lin is not None else state.x)
        zero = np.zeros((2, 2))
        dyr = zero if info is None else info.dy_dr
        dyth = zero if info is None else info.dy_dtheta
        new = replace(state)
        if self.scheme == "onetime" or state.P is None or state.x is None:
            pm = _inverse("n C", self.n * c)
            if pm is not None:
                new.P, new.x = pm, pm @ (self.n * y)
                new.Pr, new.Ptheta = -pm @ dyr @ pm, -pm @ dyth @ pm
            return new
        assert self.kalman is not None
        ks = self.kalman.step(KalmanState(state.P, state.x, state.Pr, state.Ptheta), c, y, dyr, dyth, dt)
        new.P, new.x, new.Pr, new.Ptheta = ks.P, ks.x, ks.Pr, ks.Ptheta
        return new

    def control(self, state: TrackerState, p: object, gain: object, kind: Cost) -> FloatArray:
        """(6.10) about the agent's own estimate; zero until it has a finite ``P_i`` and ``x^_i``."""
        if state.P is None or state.x is None or not (np.all(np.isfinite(state.P)) and np.all(np.isfinite(state.x))):
            return np.zeros(2)
        pa = as_array("p", p, shape=(2,))
        r, theta = polar(pa, state.x)
        if r == 0.0 or not self.model.sees(r):
            return np.zeros(2)
        djr, djth = cost_gradient(state.P, state.Pr, state.Ptheta, kind)
        return gradient_control(gain, r, theta, djr, djth)


@dataclass
class FusionState:
    """One agent's state for all its targets: the consensus on ``5 M`` values and ``M`` trackers."""

    est: EstimatorState
    targets: list[TrackerState]


@dataclass(frozen=True)
class Fusion:
    """One agent's decentralized localization of ``M`` targets (the module docstring).

    One PI consensus (6.21-6.22) carries ``[Y11, Y12, Y22, y1, y2]`` of every target (5 M
    values; unweighted edges ``kp``, ``ki``; the formation estimators' exact forgetting, edge
    fluxes and ledger); each target has its :class:`Tracker`. Messages are ``[v, w]`` (10 M).
    """

    trackers: tuple[Tracker, ...]
    gamma: float = 10.0
    kp: float = 10.0
    ki: float = 10.0
    consensus: ConsensusEstimator = field(init=False)

    def __post_init__(self) -> None:
        if not self.trackers:
            raise CoreValueError("trackers: expected one tracker per target, got none")
        check_positive("kp", self.kp)
        check_positive("ki", self.ki)
        object.__setattr__(self, "consensus", ConsensusEstimator("PI", self.gamma, 5 * len(self.trackers), cap=False))

    @property
    def message_size(self) -> int:
        return self.consensus.message_size

    def init(self, p: object, zs: Sequence[object | None]) -> FusionState:
        """A fresh state from the position and the first measurement of every target (None: none)."""
        self._check(zs)
        pairs = [t.init(p, z) for t, z in zip(self.trackers, zs, strict=True)]
        return FusionState(est=self.consensus.init(np.concatenate([r for r, _ in pairs])),
                           targets=[s for _, s in pairs])

    def message(self, state: FusionState) -> FloatArray:
        return np.concatenate([state.est.v, state.est.w])

    def step(self, state: FusionState, p: object, zs: Sequence[object | None], messages: object, dt: float, *,
             degree: int | None = None, neighbor_degrees: object | None = None,
             neighbor_ids: Sequence[int] | None = None) -> FusionState:
        """Advance by ``dt`` at ``p`` with this cycle's measurements and the ``k`` neighbours'
        messages ``(k, 10 M)``."""
        self._check(zs)
        size = self.message_size
        msgs = as_array("messages", messages)
        if msgs.size == 0:
            msgs = np.zeros((0, size))
        if msgs.ndim != 2 or msgs.shape[1] != size:
            raise CoreValueError(f"messages: expected shape (k, {size}) ([v, w] per neighbour), got {msgs.shape}")
        step = check_positive("dt", dt)
        pairs = [t.local_input(s, p, z) for t, s, z in zip(self.trackers, state.targets, zs, strict=True)]
        ones = np.ones(msgs.shape[0])
        ids = None if neighbor_ids is None else np.asarray(neighbor_ids, dtype=np.int64)
        est = self.consensus.step(state.est, np.concatenate([r for r, _ in pairs]), msgs, self.kp * ones, step,
                                  b=self.ki * ones, degree=degree, neighbor_degrees=neighbor_degrees,
                                  neighbor_ids=ids)
        targets = [t.update(s, p, est.v[5 * j: 5 * j + 5], step)
                   for j, (t, (_, s)) in enumerate(zip(self.trackers, pairs, strict=True))]
        return FusionState(est=est, targets=targets)

    def control(self, state: FusionState, p: object, gain: object, kind: Cost,
                weights: Sequence[float] | None = None) -> FloatArray:
        """The blended (6.49) gradient control (6.10) over the targets."""
        return blend([t.control(s, p, gain, kind) for t, s in zip(self.trackers, state.targets, strict=True)],
                     weights)

    def _check(self, zs: Sequence[object | None]) -> None:
        if len(zs) != len(self.trackers):
            raise CoreValueError(f"measurements: expected one per target ({len(self.trackers)}), got {len(zs)}")


# ------------------------------------------------------------------ targets
def noise_factor(q: object) -> FloatArray:
    """``L`` with ``L L^T = Q`` for a symmetric positive semi-definite 2 x 2 ``Q`` (singular allowed).

    Raises:
        CoreValueError: ``Q`` not 2 x 2, not finite, not symmetric or with a negative eigenvalue.
    """
    qa = as_array("Q", q, shape=(2, 2))
    if not np.all(np.isfinite(qa)) or not np.allclose(qa, qa.T, rtol=0.0, atol=1e-12 * (1.0 + np.abs(qa).max())):
        raise CoreValueError(f"Q: expected a finite symmetric 2 x 2 matrix, got {qa.tolist()}")
    w, v = np.linalg.eigh(0.5 * (qa + qa.T))
    if w.min() < -1e-12 * max(1.0, float(np.abs(w).max())):
        raise CoreValueError(f"Q: expected a positive semi-definite matrix, got eigenvalues {w.tolist()}")
    out: FloatArray = v @ np.diag(np.sqrt(np.clip(w, 0.0, None)))
    return out


class TargetMotion:
    """Point targets moving by ``x' = u_t + w`` (``w`` white noise of density ``Q``), integrated by
    Euler-Maruyama: ``x_{k+1} = x_k + dt u_t + sqrt(dt) L n_k``, ``L L^T = Q``, ``n_k`` standard
    normal; positions are ``(M, 2)`` arrays, rows in the order given. The simulator node and
    :func:`simulate_localization` both step it."""

    def __init__(self, starts: object, velocities: object, qs: Sequence[object],
                 ids: Sequence[int] | None = None) -> None:
        self.start = as_array("starts", starts, ndim=2).reshape(-1, 2)
        m = self.start.shape[0]
        self.velocity = as_array("velocities", velocities, ndim=2).reshape(-1, 2)
        if self.velocity.shape[0] != m or len(qs) != m:
            raise CoreValueError(f"velocities/qs: expected one per target ({m}), got {self.velocity.shape[0]}, "
                                 f"{len(qs)}")
        self.ids = list(range(m)) if ids is None else [int(i) for i in ids]
        if len(set(self.ids)) != len(self.ids) or len(self.ids) != m:
            raise CoreValueError(f"targets: expected {m} distinct ids, got {self.ids}")
        self.factors = [noise_factor(q) for q in qs]
        self.noisy = [bool(np.any(f)) for f in self.factors]

    def initial(self) -> FloatArray:
        return self.start.copy()

    def step(self, x: FloatArray, dt: float, rng: np.random.Generator) -> FloatArray:
        """``x`` advanced by ``dt``. Noise is drawn only for targets with a non-zero ``Q`` (two
        normals each, in target order), so a noise-free target moves exactly."""
        out: FloatArray = x + dt * self.velocity
        sq = math.sqrt(dt)
        for j, f in enumerate(self.factors):
            if self.noisy[j]:
                out[j] += sq * (f @ rng.standard_normal(2))
        return out


def reading_position(p: object, heading: float, rng_m: float, bearing: float) -> FloatArray:
    """The world point a range-bearing reading ``(rng_m, bearing)`` (the bearing in the body frame
    of a robot heading ``heading``) from the sensor at ``p`` names."""
    pa = as_array("p", p, shape=(2,))
    a = heading + bearing
    return np.array([pa[0] + rng_m * math.cos(a), pa[1] + rng_m * math.sin(a)])


# ------------------------------------------------------------------ a synchronous network
@dataclass(frozen=True)
class TargetSpec:
    """A simulated target: start, velocity ``u_t`` (known to the agents) and process noise ``Q``."""

    start: tuple[float, float]
    velocity: tuple[float, float] = (0.0, 0.0)
    Q: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))

    def __post_init__(self) -> None:
        as_array("start", self.start, shape=(2,))
        as_array("velocity", self.velocity, shape=(2,))
        noise_factor(self.Q)


@dataclass(frozen=True)
class LocalizationRun:
    """Result of :func:`simulate_localization` (``T`` samples, ``n`` sensors, ``M`` targets).

    Attributes:
        t: ``(T,)``; sensors: ``(T, n, 2)``; targets: ``(T, M, 2)`` the truth.
        estimates: ``(T, M, n, 2)`` each agent's ``x^_i`` (NaN before it has one).
        P: ``(T, M, n, 2, 2)`` each agent's ``P_i``; ``P_central``: ``(T, M, 2, 2)`` the centralized
            one of the same scheme from the true information at the sensors' positions (one-time:
            ``(sum_i Y_i)^-1``; Kalman: the centralized Kalman-Bucy filter (6.33) on it).
    """

    t: FloatArray
    sensors: FloatArray
    targets: FloatArray
    estimates: FloatArray
    P: FloatArray
    P_central: FloatArray


def radius_adjacency(positions: FloatArray, radius: float) -> FloatArray:
    """0/1 adjacency of the disc graph of ``radius`` (``graph.radius_graph``; ``inf``: complete)."""
    n = np.shape(positions)[0]
    if math.isinf(radius):
        return np.ones((n, n)) - np.eye(n)
    return radius_graph(positions, radius)


def radius_neighbors(positions: FloatArray, radius: float) -> list[list[int]]:
    """Neighbour lists of the disc graph of ``radius`` (``inf``: complete)."""
    return [[int(j) for j in np.flatnonzero(row)] for row in radius_adjacency(positions, radius)]


def simulate_localization(
    sensors: object,
    models: Sequence[SensorModel],
    targets: Sequence[TargetSpec],
    *,
    scheme: Scheme = "onetime",
    cost_kind: Cost = "det",
    gain: object = 20.0,
    gamma: float = 10.0,
    kp: float = 10.0,
    ki: float = 10.0,
    dt: float = 0.01,
    t_end: float = 60.0,
    radius: float = math.inf,
    seed: int = 0,
    x_lin: tuple[float, float] | None = None,
    blend_weights: Sequence[float] | None = None,
    max_speed: float = math.inf,
    progress: object | None = None,
) -> LocalizationRun:
    """Every sensor runs one :class:`Tracker` per target over the disc graph of ``radius``, in
    synchronous rounds of ``dt``: targets move (``x' = u_t + w``), every sensor samples each
    target in range, exchanges, steps, and moves by the blended gradient control (kinematic
    ``p' = u``, its speed limited to ``max_speed``; ``gain = 0``: static sensors).

    ``progress``: a callable ``(t) -> None`` called with the simulated time about every 5 %.

    The consensus gains must be stable at ``dt`` on the graph (:func:`estimators.consensus_radius`
    below one on the starting graph, else ``CoreValueError`` with the numbers; the default
    ``gamma = kp = ki = 10`` contract by 0.82 per 0.02 s step on three sensors that all hear each
    other; the thesis's ``K_P = 50, K_I = 0.5`` (Fig 6.6) are stable there only below
    dt = 0.013 s, and their integral state takes tens of seconds to settle). A run whose
    estimates stop being finite raises ``CoreValueError`` naming the time.
    """
    p = as_array("sensors", sensors, ndim=2).copy()
    n = p.shape[0]
    if p.shape[1] != 2 or n < 1:
        raise CoreValueError(f"sensors: expected shape (n, 2) with n >= 1, got {p.shape}")
    if len(models) != n:
        raise CoreValueError(f"models: expected one sensor model per sensor ({n}), got {len(models)}")
    if not targets:
        raise CoreValueError("targets: expected at least one target")
    if cost_kind not in COSTS:
        raise CoreValueError(f"cost: expected one of {', '.join(COSTS)}, got {cost_kind!r}")
    step = check_positive("dt", dt)
    steps = round(check_positive("t_end", t_end) / step)
    if not (isinstance(max_speed, (int, float)) and max_speed > 0):
        raise CoreValueError(f"max_speed: expected a speed > 0 (inf: none), got {max_speed!r}")
    modes = np.linalg.eigvalsh(laplacian(radius_adjacency(p, radius)))[1:] if n > 1 else np.zeros(0)
    rho = consensus_radius(check_positive("gamma", gamma), kp, ki, step, modes[modes > 1e-9])
    if not rho < 1.0:
        raise CoreValueError(f"gamma/kp/ki: the PI consensus ({gamma:g}, {kp:g}, {ki:g}) is unstable at "
                             f"dt = {step:g} s on the starting graph (spectral radius {rho:.3g} >= 1); "
                             "lower kp, ki or dt")
    rng = np.random.default_rng(seed)
    m_t = len(targets)
    vel = np.array([t.velocity for t in targets], dtype=np.float64)
    qs = [np.asarray(t.Q, dtype=np.float64) for t in targets]
    motion = TargetMotion([t.start for t in targets], vel, qs)
    xt = motion.initial()
    fusions = [Fusion(tuple(Tracker(models[i], n, scheme,
                                    KalmanBucy(n, Q=qs[j], u_t=vel[j], sample_dt=step) if scheme == "kalman" else None,
                                    x_lin) for j in range(m_t)), gamma, kp, ki) for i in range(n)]
    central = [KalmanBucy(n, Q=qs[j], u_t=vel[j], sample_dt=step) for j in range(m_t)]

    def measure() -> list[list[FloatArray | None]]:  # [sensor][target]
        return [[sample_measurement(models[i], p[i], xt[j], rng) for j in range(m_t)] for i in range(n)]

    t = np.arange(steps + 1, dtype=np.float64) * step
    out_p = np.zeros((steps + 1, n, 2))
    out_t = np.zeros((steps + 1, m_t, 2))
    out_x = np.full((steps + 1, m_t, n, 2), np.nan)
    out_pm = np.full((steps + 1, m_t, n, 2, 2), np.nan)
    out_c = np.full((steps + 1, m_t, 2, 2), np.nan)
    z = measure()
    states = [fusions[i].init(p[i], z[i]) for i in range(n)]
    cstate: list[KalmanState | None] = [None] * m_t

    def central_info(j: int) -> FloatArray:
        ys = [information(models[i], p[i], xt[j], x_lin if x_lin is not None else xt[j]).Y for i in range(n)]
        return np.asarray(np.sum(ys, axis=0), dtype=np.float64)

    every = max(1, steps // 20)
    for s in range(steps + 1):
        out_p[s], out_t[s] = p, xt
        for j in range(m_t):
            cs = cstate[j]
            if scheme == "onetime" or cs is None:
                pc = _inverse("sum Y", central_info(j))
                if pc is not None and scheme == "kalman":
                    cstate[j] = KalmanState(pc, xt[j].copy(), np.zeros((2, 2)), np.zeros((2, 2)))
            else:
                pc = cs.P
            if pc is not None:
                out_c[s, j] = pc
            for i in range(n):
                st = states[i].targets[j]
                if st.P is not None and st.x is not None:
                    if not (np.all(np.isfinite(st.P)) and np.all(np.isfinite(st.x))):
                        raise CoreValueError(f"agent {i}, target {j}: the estimate diverged at t = {t[s]:g} s "
                                             f"(consensus {gamma:g}, {kp:g}, {ki:g} at dt = {step:g} s)")
                    out_pm[s, j, i], out_x[s, j, i] = st.P, st.x
        if progress is not None and s % every == 0:
            progress(float(t[s]))  # type: ignore[operator]
        if s == steps:
            break
        nbrs = radius_neighbors(p, radius)
        deg = [len(v) for v in nbrs]
        msgs = [fusions[i].message(states[i]) for i in range(n)]
        states = [fusions[i].step(states[i], p[i], z[i],
                                  np.array([msgs[k] for k in nbrs[i]]).reshape(deg[i], fusions[i].message_size),
                                  step, degree=deg[i],
                                  neighbor_degrees=np.array([deg[k] for k in nbrs[i]], dtype=float))
                  for i in range(n)]
        for j in range(m_t):
            cs = cstate[j]
            if scheme == "kalman" and cs is not None:
                cstate[j] = central[j].step(cs, central_info(j) / n, np.zeros(2), np.zeros((2, 2)), np.zeros((2, 2)),
                                            step)
        u = np.array([fusions[i].control(states[i], p[i], gain, cost_kind, blend_weights) for i in range(n)])
        speed = np.linalg.norm(u, axis=1)
        fast = speed > max_speed
        u[fast] *= (max_speed / speed[fast])[:, None]
        p = p + step * u
        xt = motion.step(xt, step, rng)
        z = measure()
    return LocalizationRun(t=t, sensors=out_p, targets=out_t, estimates=out_x, P=out_pm, P_central=out_c)
