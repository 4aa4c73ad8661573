"""Direct locomotion dynamics of the planar wheeled snake (paper Eqs. 1, 2, 22-28).

Conventions (docs/model.md §1): frame F_1 sits at the nose with x_1 pointing toward the tail;
F_j is at +L along x_{j-1}; module j has its CoM and wheel contact at +L_c along x_j.
The free motion is the head twist η_1 = (V_1x, V_1y, Ω_1z) in F_1 and the head pose
(x_1, y_1, θ_1) of F_1 in the world; joint motion (q, q̇, q̈) of joints 2..p is imposed.

Integration: Eq. 22 is stepped in its momentum form.  The composite momentum
h = M+ η_1 + M^T q̇ (Eq. 23), moved to the world, changes only by the contact impulse,
and the CoM moves with it; both are stepped with second-order BDF.  The stiff part,
the regularised lateral Coulomb friction of Eq. 1 (time constant ε/(μ_s g) ≈ 2e-4 s
at the defaults), is implicit: each step solves the 3x3 system for η_1 with an
active set of sticking/slipping wheels.  A step is stable for any dt, accurate when
dt resolves the gait (see ``default_dt``), and with μ = 0 the momenta and the CoM
stay constant to round-off.  Kernels are compiled with numba when it is installed.

Units: SI throughout (kg, m, s, rad, N, Nm).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .params import FrictionZones, RobotParams, check_range

try:  # numba makes a step ~100x faster; the same code runs (slowly) without it.
    from numba import njit
except ImportError:  # pragma: no cover - exercised only on machines without numba
    warnings.warn("numba is not installed: snake_ros dynamics run in pure Python, "
                  "about 100x slower", RuntimeWarning, stacklevel=2)

    def njit(*args, **kwargs):
        if args and callable(args[0]):
            return args[0]
        return lambda function: function

STICK = 0          # wheel regime codes of the active set; ±1 = slipping with sign(V)
MAX_ACTIVE_SET_ITERATIONS = 25


# --------------------------------------------------------------------------- kernels


@njit(cache=True)
def _solve3(K, r, out):
    """out = K^-1 r for a 3x3 matrix (adjugate; K is symmetric positive definite)."""
    c00 = K[1, 1] * K[2, 2] - K[1, 2] * K[2, 1]
    c01 = K[1, 2] * K[2, 0] - K[1, 0] * K[2, 2]
    c02 = K[1, 0] * K[2, 1] - K[1, 1] * K[2, 0]
    det = K[0, 0] * c00 + K[0, 1] * c01 + K[0, 2] * c02
    c10 = K[0, 2] * K[2, 1] - K[0, 1] * K[2, 2]
    c11 = K[0, 0] * K[2, 2] - K[0, 2] * K[2, 0]
    c12 = K[0, 1] * K[2, 0] - K[0, 0] * K[2, 1]
    c20 = K[0, 1] * K[1, 2] - K[0, 2] * K[1, 1]
    c21 = K[0, 2] * K[1, 0] - K[0, 0] * K[1, 2]
    c22 = K[0, 0] * K[1, 1] - K[0, 1] * K[1, 0]
    out[0] = (c00 * r[0] + c10 * r[1] + c20 * r[2]) / det
    out[1] = (c01 * r[0] + c11 * r[1] + c21 * r[2]) / det
    out[2] = (c02 * r[0] + c12 * r[1] + c22 * r[2]) / det


@njit(cache=True)
def _momentum_chain(q, qd, m, L, Lc, Iz, A, w, Mplus, Mq):
    """A[j] = ^jT_1 and w[j] (V_j = A[j] η_1 + w[j]), the composite mass matrix
    M+ = T_1^T M T_1 and the joint momentum M^T q̇ = T_1^T M T Z q̇ (Eq. 23), so that the
    composite momentum of the chain at P_1 in F_1 is h = M+ η_1 + M^T q̇."""
    p = A.shape[0]
    for i in range(3):
        for k in range(3):
            A[0, i, k] = 1.0 if i == k else 0.0
            Mplus[i, k] = 0.0
        w[0, i] = 0.0
        Mq[i] = 0.0
    for j in range(1, p):
        c = math.cos(q[j - 1])
        s = math.sin(q[j - 1])
        for k in range(3):
            a0 = A[j - 1, 0, k]
            a1 = A[j - 1, 1, k]
            a2 = A[j - 1, 2, k]
            A[j, 0, k] = c * a0 + s * (a1 + L * a2)
            A[j, 1, k] = -s * a0 + c * (a1 + L * a2)
            A[j, 2, k] = a2
        w0, w1, w2 = w[j - 1, 0], w[j - 1, 1], w[j - 1, 2]
        w[j, 0] = c * w0 + s * (w1 + L * w2)
        w[j, 1] = -s * w0 + c * (w1 + L * w2)
        w[j, 2] = w2 + qd[j - 1]
    for j in range(p):
        u0 = m * w[j, 0]
        u1 = m * w[j, 1] + m * Lc * w[j, 2]
        u2 = m * Lc * w[j, 1] + Iz * w[j, 2]
        for k in range(3):
            a0 = A[j, 0, k]
            a1 = A[j, 1, k]
            a2 = A[j, 2, k]
            Mq[k] += a0 * u0 + a1 * u1 + a2 * u2
            for l in range(3):
                e0 = A[j, 0, l]
                e1 = A[j, 1, l]
                e2 = A[j, 2, l]
                Mplus[k, l] += a0 * (m * e0) + a1 * (m * e1 + m * Lc * e2) \
                    + a2 * (m * Lc * e1 + Iz * e2)


@njit(cache=True)
def _chain(eta, q, qd, qdd, m, L, Lc, Iz, A, w, V, b, Mplus, R):
    """Recursions of Eqs. 23-25 for all bodies at head twist ``eta``.

    Fills A[j] = ^jT_1, w[j], M+ (as ``_momentum_chain``), the body twists
    V[j] = A[j] eta + w[j], b[j] (V̇_j = A[j] η̇_1 + b[j]) and
    R = T_1^T (F_gyr - M (T_1-dot eta + T-dot Z q̇ + T Z q̈)) so that
    M+ η̇_1 = R + F_c^+   (Eq. 22/26).
    """
    p = A.shape[0]
    Mq = np.empty(3)
    _momentum_chain(q, qd, m, L, Lc, Iz, A, w, Mplus, Mq)
    for j in range(p):
        for i in range(3):
            V[j, i] = w[j, i] + A[j, i, 0] * eta[0] + A[j, i, 1] * eta[1] + A[j, i, 2] * eta[2]
    for i in range(3):
        b[0, i] = 0.0
        R[i] = 0.0
    for j in range(1, p):
        c = math.cos(q[j - 1])
        s = math.sin(q[j - 1])
        dq = qd[j - 1]
        v0, v1, v2 = V[j - 1, 0], V[j - 1, 1], V[j - 1, 2]
        b0, b1, b2 = b[j - 1, 0], b[j - 1, 1], b[j - 1, 2]
        # ^jT_{j-1} b_{j-1} + ^jT-dot_{j-1} V_{j-1} + Z q̈_j  (Eq. 25)
        b[j, 0] = c * b0 + s * (b1 + L * b2) + dq * (-s * v0 + c * (v1 + L * v2))
        b[j, 1] = -s * b0 + c * (b1 + L * b2) - dq * (c * v0 + s * (v1 + L * v2))
        b[j, 2] = b2 + qdd[j - 1]
    for j in range(p):
        vx, vy, om = V[j, 0], V[j, 1], V[j, 2]
        # F_gyr,j - M_j b_j  (Eq. 25)
        g0 = m * Lc * om * om + m * vy * om - m * b[j, 0]
        g1 = -m * vx * om - (m * b[j, 1] + m * Lc * b[j, 2])
        g2 = -m * Lc * vx * om - (m * Lc * b[j, 1] + Iz * b[j, 2])
        for k in range(3):
            R[k] += A[j, 0, k] * g0 + A[j, 1, k] * g1 + A[j, 2, k] * g2


@njit(cache=True)
def _contact_rows(A, w, Lc, a, d):
    """Lateral contact velocity V_c,jy = a[j]·η_1 + d[j]  (cT_j of Eq. 2)."""
    p = A.shape[0]
    for j in range(p):
        for k in range(3):
            a[j, k] = A[j, 1, k] + Lc * A[j, 2, k]
        d[j] = w[j, 1] + Lc * w[j, 2]


@njit(cache=True)
def _friction(v, mu_s, mu_k, weight, eps):
    """Lateral static-kinetic Coulomb friction of Eq. 1 (N)."""
    if abs(v) <= eps:
        return -mu_s * weight * v / eps
    return -mu_k * weight * (1.0 if v > 0.0 else -1.0)


@njit(cache=True)
def _frames(pose, q, L, Lc, origins, headings, centres):
    """Frame origins P_j, headings θ_j and module centres G_j in the world (docs/model.md §1)."""
    p = origins.shape[0]
    x, y, theta = pose[0], pose[1], pose[2]
    for j in range(p):
        if j > 0:
            x += L * math.cos(theta)
            y += L * math.sin(theta)
            theta += q[j - 1]
        origins[j, 0] = x
        origins[j, 1] = y
        headings[j] = theta
        centres[j, 0] = x + Lc * math.cos(theta)
        centres[j, 1] = y + Lc * math.sin(theta)


@njit(cache=True)
def _wheel_mu(centres, zone_bounds, zone_mu_s, zone_mu_k, mu_s, mu_k, out_s, out_k):
    """Per-wheel (μ_s, μ_k): the zone under each contact point, or uniform."""
    p = centres.shape[0]
    nz = zone_mu_s.shape[0]
    for j in range(p):
        if nz == 0:
            out_s[j] = mu_s
            out_k[j] = mu_k
        else:
            index = 0
            for bound in zone_bounds:
                if centres[j, 0] >= bound:
                    index += 1
            out_s[j] = zone_mu_s[index]
            out_k[j] = zone_mu_k[index]


@njit(cache=True)
def _com_offset(q, L, Lc, origins, headings, centres, out):
    """CoM of the chain relative to P_1, in F_1 coordinates (Eq. 28)."""
    zero = np.zeros(3)
    _frames(zero, q, L, Lc, origins, headings, centres)
    p = centres.shape[0]
    out[0] = 0.0
    out[1] = 0.0
    for j in range(p):
        out[0] += centres[j, 0] / p
        out[1] += centres[j, 1] / p


# state vector layout of the stepping kernel
S_T, S_X, S_Y, S_THETA, S_ETA, S_HAS_PREV, S_UNCONVERGED = 0, 1, 2, 3, 4, 7, 8
S_COM, S_P, S_L, S_THETA_PREV, S_COM_PREV, S_P_PREV, S_L_PREV = 9, 11, 13, 14, 15, 17, 19
STATE_SIZE = 20


@njit(cache=True)
def _sync_momentum(q, qd, consts, state):
    """Fill the CoM and world momenta of ``state`` from its pose and head twist."""
    p = q.shape[0] + 1
    m, L, Lc, Iz = consts[0], consts[1], consts[2], consts[3]
    A = np.empty((p, 3, 3))
    w = np.empty((p, 3))
    Mplus = np.empty((3, 3))
    Mq = np.empty(3)
    origins = np.empty((p, 2))
    headings = np.empty(p)
    centres = np.empty((p, 2))
    s = np.empty(2)
    _momentum_chain(q, qd, m, L, Lc, Iz, A, w, Mplus, Mq)
    _com_offset(q, L, Lc, origins, headings, centres, s)
    h = np.empty(3)
    for i in range(3):
        h[i] = Mq[i]
        for k in range(3):
            h[i] += Mplus[i, k] * state[S_ETA + k]
    c, sn = math.cos(state[S_THETA]), math.sin(state[S_THETA])
    state[S_COM] = state[S_X] + c * s[0] - sn * s[1]
    state[S_COM + 1] = state[S_Y] + sn * s[0] + c * s[1]
    state[S_P] = c * h[0] - sn * h[1]
    state[S_P + 1] = sn * h[0] + c * h[1]
    state[S_L] = h[2] - (s[0] * h[1] - s[1] * h[0])
    state[S_HAS_PREV] = 0.0


@njit(cache=True)
def _advance(Q, QD, q0, dt, state, regime, consts, zone_bounds, zone_mu_s, zone_mu_k,
             out_eta, out_pose):
    """Step N times; joint motion rows i of Q/QD are at t + (i+1) dt.

    Momentum form of Eq. 22: the world linear momentum P and the angular momentum L
    about the CoM change only by the friction impulse, d(P, L)/dt = F_c, and the CoM
    moves with P / (p m).  Both are stepped with BDF2 (implicit Euler on the first
    step), the friction implicitly, so with μ = 0 the momenta and the CoM stay
    constant to round-off.  The head twist follows from h = M+ η_1 + M^T q̇.
    Updates state/regime in place and fills out_eta/out_pose (N, 3).
    """
    p = regime.shape[0]
    m, L, Lc, Iz, g, eps, mu_s, mu_k = (consts[0], consts[1], consts[2], consts[3],
                                         consts[4], consts[5], consts[6], consts[7])
    weight = m * g
    total_mass = p * m
    A = np.empty((p, 3, 3))
    w = np.empty((p, 3))
    a = np.empty((p, 3))
    d = np.empty(p)
    Mplus = np.empty((3, 3))
    Mq = np.empty(3)
    K = np.empty((3, 3))
    r = np.empty(3)
    base = np.empty(3)
    eta_new = np.empty(3)
    pose = np.empty(3)
    origins = np.empty((p, 2))
    headings = np.empty(p)
    centres = np.empty((p, 2))
    s = np.empty(2)
    wheel_s = np.empty(p)
    wheel_k = np.empty(p)
    q_now = q0.copy()
    for i in range(3):
        pose[i] = state[S_X + i]
    for n in range(Q.shape[0]):
        q = Q[n]
        # Friction coefficients of the ground under each wheel at the start of the step.
        _frames(pose, q_now, L, Lc, origins, headings, centres)
        _wheel_mu(centres, zone_bounds, zone_mu_s, zone_mu_k, mu_s, mu_k, wheel_s, wheel_k)
        _momentum_chain(q, QD[n], m, L, Lc, Iz, A, w, Mplus, Mq)
        _contact_rows(A, w, Lc, a, d)
        _com_offset(q, L, Lc, origins, headings, centres, s)
        if state[S_HAS_PREV] > 0.0:      # BDF2: y_{n+1} = (4 y_n - y_{n-1})/3 + (2dt/3) y'
            h = 2.0 * dt / 3.0
            p_hat0 = (4.0 * state[S_P] - state[S_P_PREV]) / 3.0
            p_hat1 = (4.0 * state[S_P + 1] - state[S_P_PREV + 1]) / 3.0
            l_hat = (4.0 * state[S_L] - state[S_L_PREV]) / 3.0
            theta_hat = (4.0 * state[S_THETA] - state[S_THETA_PREV]) / 3.0
            c_hat0 = (4.0 * state[S_COM] - state[S_COM_PREV]) / 3.0
            c_hat1 = (4.0 * state[S_COM + 1] - state[S_COM_PREV + 1]) / 3.0
            theta_new = 2.0 * state[S_THETA] - state[S_THETA_PREV]
        else:                            # implicit Euler
            h = dt
            p_hat0, p_hat1, l_hat = state[S_P], state[S_P + 1], state[S_L]
            theta_hat = state[S_THETA]
            c_hat0, c_hat1 = state[S_COM], state[S_COM + 1]
            theta_new = state[S_THETA] + dt * state[S_ETA + 2]
        converged = False
        for _outer in range(8):
            # Predicted momentum moved to P_1 and F_1 of the new configuration.
            c, sn = math.cos(theta_new), math.sin(theta_new)
            pb0 = c * p_hat0 + sn * p_hat1
            pb1 = -sn * p_hat0 + c * p_hat1
            base[0] = (pb0 - Mq[0]) / h
            base[1] = (pb1 - Mq[1]) / h
            base[2] = (l_hat + s[0] * pb1 - s[1] * pb0 - Mq[2]) / h
            # M+ (η - η̂)/h = F_c^+(η): active set of sticking (linear) / slipping wheels.
            converged = False
            for _ in range(MAX_ACTIVE_SET_ITERATIONS):
                for i in range(3):
                    r[i] = base[i]
                    for k in range(3):
                        K[i, k] = Mplus[i, k] / h
                for j in range(p):
                    if regime[j] == STICK:
                        kj = wheel_s[j] * weight / eps
                        for i in range(3):
                            r[i] -= kj * d[j] * a[j, i]
                            for k in range(3):
                                K[i, k] += kj * a[j, i] * a[j, k]
                    else:
                        fj = -wheel_k[j] * weight * regime[j]
                        for i in range(3):
                            r[i] += fj * a[j, i]
                _solve3(K, r, eta_new)
                changed = False
                for j in range(p):
                    v = a[j, 0] * eta_new[0] + a[j, 1] * eta_new[1] + a[j, 2] * eta_new[2] \
                        + d[j]
                    if regime[j] == STICK:
                        if abs(v) > eps:
                            regime[j] = 1 if v > 0.0 else -1
                            changed = True
                    elif regime[j] * v <= eps:
                        regime[j] = STICK
                        changed = True
                if not changed:
                    converged = True
                    break
            theta_next = theta_hat + h * eta_new[2]
            done = abs(theta_next - theta_new) < 1e-13
            theta_new = theta_next
            if done:
                break
        if not converged:
            state[S_UNCONVERGED] += 1.0
        # Momenta of the new state, from h = M+ η + M^T q̇ at P_1 in F_1.
        h0 = Mq[0] + Mplus[0, 0] * eta_new[0] + Mplus[0, 1] * eta_new[1] + Mplus[0, 2] * eta_new[2]
        h1 = Mq[1] + Mplus[1, 0] * eta_new[0] + Mplus[1, 1] * eta_new[1] + Mplus[1, 2] * eta_new[2]
        h2 = Mq[2] + Mplus[2, 0] * eta_new[0] + Mplus[2, 1] * eta_new[1] + Mplus[2, 2] * eta_new[2]
        c, sn = math.cos(theta_new), math.sin(theta_new)
        p_new0 = c * h0 - sn * h1
        p_new1 = sn * h0 + c * h1
        l_new = h2 - (s[0] * h1 - s[1] * h0)
        com0 = c_hat0 + h * p_new0 / total_mass
        com1 = c_hat1 + h * p_new1 / total_mass
        # Shift the BDF history.
        state[S_THETA_PREV] = state[S_THETA]
        state[S_COM_PREV] = state[S_COM]
        state[S_COM_PREV + 1] = state[S_COM + 1]
        state[S_P_PREV] = state[S_P]
        state[S_P_PREV + 1] = state[S_P + 1]
        state[S_L_PREV] = state[S_L]
        state[S_THETA] = theta_new
        state[S_COM] = com0
        state[S_COM + 1] = com1
        state[S_P] = p_new0
        state[S_P + 1] = p_new1
        state[S_L] = l_new
        # Head pose from the CoM: P_1 = CoM - R(θ_1) s.
        pose[0] = com0 - (c * s[0] - sn * s[1])
        pose[1] = com1 - (sn * s[0] + c * s[1])
        pose[2] = theta_new
        for i in range(3):
            state[S_ETA + i] = eta_new[i]
            state[S_X + i] = pose[i]
            out_eta[n, i] = eta_new[i]
            out_pose[n, i] = pose[i]
        for k in range(p - 1):
            q_now[k] = q[k]
        state[S_HAS_PREV] = 1.0


@njit(cache=True)
def _explicit(eta, q, qd, qdd, consts, wheel_s, wheel_k, eta_dot, forces, torques):
    """η̇_1 of Eq. 26 with the friction of Eq. 1 evaluated at ``eta`` and the joint
    torques that impose q̈ (backward pass of the same recursion)."""
    p = wheel_s.shape[0]
    m, L, Lc, Iz, g, eps = consts[0], consts[1], consts[2], consts[3], consts[4], consts[5]
    A = np.empty((p, 3, 3))
    w = np.empty((p, 3))
    V = np.empty((p, 3))
    b = np.empty((p, 3))
    a = np.empty((p, 3))
    d = np.empty(p)
    Mplus = np.empty((3, 3))
    R = np.empty(3)
    _chain(eta, q, qd, qdd, m, L, Lc, Iz, A, w, V, b, Mplus, R)
    _contact_rows(A, w, Lc, a, d)
    for j in range(p):
        v = V[j, 1] + Lc * V[j, 2]
        forces[j] = _friction(v, wheel_s[j], wheel_k[j], m * g, eps)
        for i in range(3):
            R[i] += forces[j] * a[j, i]
    _solve3(Mplus, R, eta_dot)
    # Wrench each body needs beyond friction, W_j = M_j V̇_j - F_gyr,j - F_c,j, summed
    # from the tail: the joint-j torque is the z moment of the subchain j..p.
    acc = np.zeros(3)
    for j in range(p - 1, -1, -1):
        vd0 = b[j, 0]
        vd1 = b[j, 1]
        vd2 = b[j, 2]
        for k in range(3):
            vd0 += A[j, 0, k] * eta_dot[k]
            vd1 += A[j, 1, k] * eta_dot[k]
            vd2 += A[j, 2, k] * eta_dot[k]
        vx, vy, om = V[j, 0], V[j, 1], V[j, 2]
        w0 = m * vd0 - (m * Lc * om * om + m * vy * om)
        w1 = m * vd1 + m * Lc * vd2 + m * vx * om - forces[j]
        w2 = m * Lc * vd1 + Iz * vd2 + m * Lc * vx * om - Lc * forces[j]
        if j < p - 1:
            # add ^{j+1}T_j^T acc (the subchain j+1..p moved to frame j)
            c = math.cos(q[j])
            s = math.sin(q[j])
            a0 = c * acc[0] - s * acc[1]
            a1 = s * acc[0] + c * acc[1]
            a2 = L * s * acc[0] + L * c * acc[1] + acc[2]
            w0 += a0
            w1 += a1
            w2 += a2
        acc[0] = w0
        acc[1] = w1
        acc[2] = w2
        if j > 0:
            torques[j - 1] = w2


# ----------------------------------------------------------------------- Python API


def _consts(robot: RobotParams) -> np.ndarray:
    return np.array([robot.module_mass, robot.module_length, robot.contact_offset,
                     robot.module_inertia, robot.gravity, robot.friction_velocity_eps,
                     robot.mu_s, robot.mu_k], dtype=float)


def _joint_array(name: str, values, count: int) -> np.ndarray:
    array = np.ascontiguousarray(values, dtype=float)
    if array.shape != (count,):
        raise ValueError(f"{name} has shape {array.shape}: must be ({count},), one value "
                         "per joint joint_2..joint_p")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} = {array.tolist()} is not allowed: must be finite")
    return array


def module_frames(pose, q, module_length: float, contact_offset: float):
    """World frame origins P_j (p, 2), headings θ_j (p,) and module centres G_j (p, 2)."""
    q = np.ascontiguousarray(q, dtype=float)
    p = q.shape[0] + 1
    origins, headings, centres = np.empty((p, 2)), np.empty(p), np.empty((p, 2))
    _frames(np.asarray(pose, dtype=float), q, float(module_length), float(contact_offset),
            origins, headings, centres)
    return origins, headings, centres


def robot_com(pose, q, robot: RobotParams) -> np.ndarray:
    """Robot CoM, the mean of the module centres (Eq. 28), m."""
    return module_frames(pose, q, robot.module_length, robot.contact_offset)[2].mean(axis=0)


def _explicit_eval(robot, eta, q, qd, qdd, wheel_s=None, wheel_k=None):
    p = robot.num_modules
    q = _joint_array("q", q, p - 1)
    qd = _joint_array("qd", qd, p - 1)
    qdd = _joint_array("qdd", qdd, p - 1)
    wheel_s = np.full(p, robot.mu_s) if wheel_s is None else np.asarray(wheel_s, float)
    wheel_k = np.full(p, robot.mu_k) if wheel_k is None else np.asarray(wheel_k, float)
    eta_dot, forces, torques = np.empty(3), np.empty(p), np.empty(p - 1)
    _explicit(np.asarray(eta, dtype=float), q, qd, qdd, _consts(robot), wheel_s, wheel_k,
              eta_dot, forces, torques)
    return eta_dot, forces, torques


def head_acceleration(robot: RobotParams, eta, q, qd, qdd) -> np.ndarray:
    """η̇_1 = (V̇_1x, V̇_1y, Ω̇_1z) in F_1 (Eq. 26), friction of Eq. 1 at ``eta``."""
    return _explicit_eval(robot, eta, q, qd, qdd)[0]


def joint_torques(robot: RobotParams, eta, q, qd, qdd) -> np.ndarray:
    """Torques τ_2..τ_p (Nm) the joints apply to impose q̈ at head twist ``eta``."""
    return _explicit_eval(robot, eta, q, qd, qdd)[2]


def body_velocities(eta, q, qd, module_length: float) -> np.ndarray:
    """Body twists V_j = (V_jx, V_jy, Ω_jz) in F_j, shape (p, 3) (V = T_1 η_1 + T Z q̇)."""
    q = np.asarray(q, float)
    velocities = np.empty((q.shape[0] + 1, 3))
    velocities[0] = eta
    for j in range(1, q.shape[0] + 1):
        c, s = math.cos(q[j - 1]), math.sin(q[j - 1])
        vx, vy, om = velocities[j - 1]
        velocities[j] = (c * vx + s * (vy + module_length * om),
                         -s * vx + c * (vy + module_length * om), om + qd[j - 1])
    return velocities


def zero_momentum_head_velocity(robot: RobotParams, q, qd) -> np.ndarray:
    """η_1 for which the composite momentum M+ η_1 + M^T q̇ (Eq. 23) is zero."""
    p = robot.num_modules
    q = _joint_array("q", q, p - 1)
    qd = _joint_array("qd", qd, p - 1)
    A, w, Mplus, Mq = np.empty((p, 3, 3)), np.empty((p, 3)), np.empty((3, 3)), np.empty(3)
    _momentum_chain(q, qd, robot.module_mass, robot.module_length, robot.contact_offset,
                    robot.module_inertia, A, w, Mplus, Mq)
    return -np.linalg.solve(Mplus, Mq)


def default_dt(omega: float, dt_max: float = 2.0e-3, steps_per_cycle: int = 400) -> float:
    """Integration step for a gait of frequency ω (rad/s): dt_max, or finer so that a
    cycle has at least ``steps_per_cycle`` steps."""
    return min(dt_max, 2.0 * math.pi / omega / steps_per_cycle)


class NonFiniteStep(ValueError):
    """A call of SnakeSimulation.advance that would have made the state non-finite (or
    whose kernel divided by zero); the simulation was left in its state before the call."""


@dataclass
class Record:
    """States after each step of one ``advance`` call."""

    t: np.ndarray      # (N,) s
    eta: np.ndarray    # (N, 3) head twist in F_1
    pose: np.ndarray   # (N, 3) x, y (m), θ (rad) of F_1


class SnakeSimulation:
    """State and time stepping of one robot on the ground (rclpy-free)."""

    def __init__(self, robot: RobotParams, zones: FrictionZones | None = None,
                 dt: float = 1.0e-3):
        self.dt = check_range("dt", dt, 0.0, 0.1, low_open=True, units="s")
        self.set_robot(robot)
        self.set_zones(zones or FrictionZones())
        self.reset(np.zeros(robot.num_joints), np.zeros(robot.num_joints))
        self.refused_steps = 0        # steps of advance calls refused as non-finite

    # -- configuration
    def set_robot(self, robot: RobotParams) -> None:
        """Change the physical parameters (e.g. μ) of the running simulation."""
        if hasattr(self, "robot") and robot.num_modules != self.robot.num_modules:
            raise ValueError(f"num_modules = {robot.num_modules} is not allowed: the running "
                             f"simulation has {self.robot.num_modules} modules")
        inertia_changed = hasattr(self, "robot") and _consts(robot)[:4].tolist() != \
            self._consts[:4].tolist()
        self.robot = robot
        self._consts = _consts(robot)
        if inertia_changed:      # momenta follow the new masses; restart the BDF history
            _sync_momentum(self.q, self.qd, self._consts, self._state)

    def set_zones(self, zones: FrictionZones) -> None:
        """Friction zones along world x (empty = uniform robot μ)."""
        self.zones = zones
        self._zone_bounds = np.array(zones.x_bounds, dtype=float)
        self._zone_mu_s = np.array(zones.mu_s, dtype=float)
        self._zone_mu_k = np.array(zones.mu_k, dtype=float)

    def set_dt(self, dt: float) -> None:
        """Use the step ``dt`` (s) from now on, keeping the state and the clock.

        A new step restarts the BDF2 history (the next step is implicit Euler), since
        the two-step formula assumes equal steps; the same step changes nothing.
        """
        dt = check_range("dt", dt, 0.0, 0.1, low_open=True, units="s")
        if dt == self.dt:
            return
        self._t_reset = self.t
        self._steps = 0
        self.dt = dt
        self._state[S_HAS_PREV] = 0.0

    def reset(self, q, qd, pose=(0.0, 0.0, 0.0), eta=(0.0, 0.0, 0.0), t: float = 0.0) -> None:
        """Put the robot at ``pose`` with head twist ``eta`` and joints at (q, q̇)."""
        n = self.robot.num_joints
        self.q = _joint_array("q", q, n).copy()
        self.qd = _joint_array("qd", qd, n).copy()
        self.qdd = np.zeros(n)
        pose = np.asarray(pose, dtype=float)
        eta = np.asarray(eta, dtype=float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"pose = {pose.tolist()} is not allowed: must be 3 finite values")
        if eta.shape != (3,) or not np.all(np.isfinite(eta)):
            raise ValueError(f"eta = {eta.tolist()} is not allowed: must be 3 finite values")
        self._state = np.zeros(STATE_SIZE)
        self._state[S_T] = t
        self._t_reset = float(t)      # time is t_reset + steps * dt, never accumulated
        self._steps = 0
        self._state[S_X:S_X + 3] = pose
        self._state[S_ETA:S_ETA + 3] = eta
        _sync_momentum(self.q, self.qd, self._consts, self._state)
        self._regime = np.zeros(self.robot.num_modules, dtype=np.int64)

    # -- state
    @property
    def t(self) -> float:
        return float(self._state[S_T])

    @property
    def pose(self) -> np.ndarray:
        return self._state[S_X:S_X + 3].copy()

    @property
    def eta(self) -> np.ndarray:
        return self._state[S_ETA:S_ETA + 3].copy()

    @property
    def unconverged_steps(self) -> int:
        """Steps whose stick/slip active set did not settle (diagnostic, expected 0)."""
        return int(self._state[S_UNCONVERGED])

    # -- stepping
    def advance(self, q, qd, qdd) -> Record:
        """Step once per row of q, q̇, q̈ (N, p-1), sampled at t+dt, ..., t+N dt.

        Last line of defence: if any of the N steps would give a non-finite state
        (or the kernel divides by zero), none is taken: the state stays that before
        the call, ``refused_steps`` grows by N and NonFiniteStep is raised.
        """
        n = self.robot.num_joints
        arrays = [np.ascontiguousarray(np.atleast_2d(x), dtype=float) for x in (q, qd, qdd)]
        for name, array in zip(("q", "qd", "qdd"), arrays):
            if array.ndim != 2 or array.shape[1] != n or array.shape[0] != arrays[0].shape[0]:
                raise ValueError(f"{name} has shape {array.shape}: must be (N, {n}) with the "
                                 "same N for q, qd and qdd")
            if not np.all(np.isfinite(array)):
                raise ValueError(f"{name} is not allowed: contains non-finite values")
        steps = arrays[0].shape[0]
        out_eta, out_pose = np.empty((steps, 3)), np.empty((steps, 3))
        first = self._steps + 1
        saved_state, saved_regime = self._state.copy(), self._regime.copy()
        failure = None
        try:
            _advance(arrays[0], arrays[1], self.q, self.dt, self._state, self._regime,
                     self._consts, self._zone_bounds, self._zone_mu_s, self._zone_mu_k,
                     out_eta, out_pose)
        except (ZeroDivisionError, OverflowError, FloatingPointError) as error:
            failure = f"{type(error).__name__} in the step ({error})"
        if failure is None and not (np.isfinite(self._state).all()
                                    and np.isfinite(out_eta).all()
                                    and np.isfinite(out_pose).all()):
            failure = "the state would become non-finite"
        if failure is not None:
            self._state[:] = saved_state
            self._regime[:] = saved_regime
            self.refused_steps += steps
            raise NonFiniteStep(f"{steps} steps from t = {self.t:.6f} s refused: {failure}; "
                                "the state before them is kept")
        if steps:
            self.q, self.qd, self.qdd = (a[-1].copy() for a in arrays)
        self._steps += steps
        self._state[S_T] = self._t_reset + self._steps * self.dt
        times = self._t_reset + self.dt * np.arange(first, self._steps + 1)
        return Record(times, out_eta, out_pose)

    # -- outputs at the current state
    def wheel_friction_coefficients(self):
        """(μ_s, μ_k) under each wheel at the current pose, arrays (p,)."""
        centres = self.module_centres()
        p = self.robot.num_modules
        wheel_s, wheel_k = np.empty(p), np.empty(p)
        _wheel_mu(centres, self._zone_bounds, self._zone_mu_s, self._zone_mu_k,
                  self.robot.mu_s, self.robot.mu_k, wheel_s, wheel_k)
        return wheel_s, wheel_k

    def _explicit(self):
        wheel_s, wheel_k = self.wheel_friction_coefficients()
        return _explicit_eval(self.robot, self.eta, self.q, self.qd, self.qdd, wheel_s, wheel_k)

    def head_acceleration(self) -> np.ndarray:
        """η̇_1 at the current state (Eq. 26), m/s^2 and rad/s^2 in F_1."""
        return self._explicit()[0]

    def friction_forces(self) -> np.ndarray:
        """Lateral friction force at each wheel (Eq. 1), N, along y_j."""
        return self._explicit()[1]

    def joint_torques(self) -> np.ndarray:
        """Torques of joints 2..p (Nm) at the current state."""
        return self._explicit()[2]

    def module_frames(self):
        """World frame origins P_j (p, 2) and headings θ_j (p,)."""
        origins, headings, _ = module_frames(self.pose, self.q, self.robot.module_length,
                                             self.robot.contact_offset)
        return origins, headings

    def module_centres(self) -> np.ndarray:
        """World module centres G_j (p, 2)."""
        return module_frames(self.pose, self.q, self.robot.module_length,
                             self.robot.contact_offset)[2]

    def com(self) -> np.ndarray:
        """Robot CoM (Eq. 28), m."""
        return self.module_centres().mean(axis=0)

    def kinetic_energy(self) -> float:
        """½ Σ V_j^T M_j V_j (J)."""
        r = self.robot
        v = body_velocities(self.eta, self.q, self.qd, r.module_length)
        return float(0.5 * np.sum(r.module_mass * (v[:, 0] ** 2 + v[:, 1] ** 2)
                                  + 2 * r.module_mass * r.contact_offset * v[:, 1] * v[:, 2]
                                  + r.module_inertia * v[:, 2] ** 2))
