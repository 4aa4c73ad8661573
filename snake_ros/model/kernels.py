"""
Numba kernels of the chain recursions of the planar wheeled snake (paper Eqs. 1, 23-28).

The frames and symbols are those of ``snake_ros.model.dynamics`` (docs/model.md §1):
A[j] = ^jT_1 and w[j] give the body twists V_j = A[j] η_1 + w[j]; ``consts`` is the
array (m, L, L_c, I_z, g, ε, μ_s, μ_k) made by ``dynamics``.  Every kernel writes its
results into arrays the caller allocates.  They are compiled with numba when it is
installed and run as plain Python otherwise.

Units: SI throughout (kg, m, s, rad, N, Nm).
"""

import math
import warnings

import numpy as np

try:  # numba makes a step ~100x faster; the same code runs (slowly) without it.
    from numba import njit
except ImportError:  # pragma: no cover - exercised only on machines without numba
    warnings.warn('numba is not installed: snake_ros dynamics run in pure Python, '
                  'about 100x slower', RuntimeWarning, stacklevel=2)

    def njit(*args, **kwargs):
        if args and callable(args[0]):
            return args[0]
        return lambda function: function


@njit(cache=True)
def adjugate3(k00, k01, k02, k10, k11, k12, k20, k21, k22):
    """Cofactors c_ik and determinant of a 3x3 matrix given by its entries (row by row)."""
    c00 = k11 * k22 - k12 * k21
    c01 = k12 * k20 - k10 * k22
    c02 = k10 * k21 - k11 * k20
    det = k00 * c00 + k01 * c01 + k02 * c02
    c10 = k02 * k21 - k01 * k22
    c11 = k00 * k22 - k02 * k20
    c12 = k01 * k20 - k00 * k21
    c20 = k01 * k12 - k02 * k11
    c21 = k02 * k10 - k00 * k12
    c22 = k00 * k11 - k01 * k10
    return c00, c01, c02, c10, c11, c12, c20, c21, c22, det


@njit(cache=True)
def adjugate_solve(c00, c01, c02, c10, c11, c12, c20, c21, c22, det, r0, r1, r2):
    """Solve K x = r from the cofactors and the determinant of K (``adjugate3``)."""
    return ((c00 * r0 + c10 * r1 + c20 * r2) / det,
            (c01 * r0 + c11 * r1 + c21 * r2) / det,
            (c02 * r0 + c12 * r1 + c22 * r2) / det)


@njit(cache=True)
def solve3(K, r, out):
    """Solve K out = r for a 3x3 matrix (adjugate; K is symmetric positive definite)."""
    c00, c01, c02, c10, c11, c12, c20, c21, c22, det = adjugate3(
        K[0, 0], K[0, 1], K[0, 2], K[1, 0], K[1, 1], K[1, 2], K[2, 0], K[2, 1], K[2, 2])
    out[0], out[1], out[2] = adjugate_solve(c00, c01, c02, c10, c11, c12, c20, c21, c22,
                                            det, r[0], r[1], r[2])


@njit(cache=True)
def chain_sums(q, qd, m, L, Lc, Iz, A, w, a, d, Mplus, Mq, maps, rows):
    """
    Recursion of the velocity maps and the momentum sums of the chain (Eq. 23).

    Fills M+ and M^T q̇ (as ``momentum_chain``), and also A, w when ``maps`` and the
    contact rows a, d (as ``contact_rows``) when ``rows``; arrays not asked for are not
    touched (any array of the same type will do).  The recursion and the sums run on
    scalars, so they stay in registers: column k of A[j] is (xk, yk, zk) with z0 = z1 = 0
    and z2 = 1 for every module (the planar rotation keeps Ω), so the terms in z are
    written out; module 1 (A = I, w = 0) starts the sums with its exact terms, M_1 and 0.
    The values are those of the full products (only the sign of an exact zero can
    differ).
    """
    p = q.shape[0] + 1
    mLc = m * Lc
    x0, y0 = 1.0, 0.0
    x1, y1 = 0.0, 1.0
    x2, y2 = 0.0, 0.0
    w0, w1, w2 = 0.0, 0.0, 0.0
    m00, m01, m02 = m, 0.0, 0.0
    m10, m11, m12 = 0.0, m, mLc
    m20, m21, m22 = 0.0, mLc, Iz
    h0, h1, h2 = 0.0, 0.0, 0.0
    for j in range(p):
        if j > 0:
            c = math.cos(q[j - 1])
            s = math.sin(q[j - 1])
            x0, y0 = c * x0 + s * y0, -s * x0 + c * y0
            x1, y1 = c * x1 + s * y1, -s * x1 + c * y1
            x2, y2 = c * x2 + s * (y2 + L), -s * x2 + c * (y2 + L)
            w0, w1 = c * w0 + s * (w1 + L * w2), -s * w0 + c * (w1 + L * w2)
            w2 = w2 + qd[j - 1]
            u0 = m * w0
            u1 = m * w1 + mLc * w2
            u2 = mLc * w1 + Iz * w2
            h0 += x0 * u0 + y0 * u1
            h1 += x1 * u0 + y1 * u1
            h2 += x2 * u0 + y2 * u1 + u2
            # M_j applied to column n of A[j]
            P0, Q0, R0 = m * x0, m * y0, mLc * y0
            P1, Q1, R1 = m * x1, m * y1, mLc * y1
            P2, Q2, R2 = m * x2, m * y2 + mLc, mLc * y2 + Iz
            m00 += x0 * P0 + y0 * Q0
            m01 += x0 * P1 + y0 * Q1
            m02 += x0 * P2 + y0 * Q2
            m10 += x1 * P0 + y1 * Q0
            m11 += x1 * P1 + y1 * Q1
            m12 += x1 * P2 + y1 * Q2
            m20 += x2 * P0 + y2 * Q0 + R0
            m21 += x2 * P1 + y2 * Q1 + R1
            m22 += x2 * P2 + y2 * Q2 + R2
        if maps:
            A[j, 0, 0], A[j, 1, 0], A[j, 2, 0] = x0, y0, 0.0
            A[j, 0, 1], A[j, 1, 1], A[j, 2, 1] = x1, y1, 0.0
            A[j, 0, 2], A[j, 1, 2], A[j, 2, 2] = x2, y2, 1.0
            w[j, 0], w[j, 1], w[j, 2] = w0, w1, w2
        if rows:
            a[j, 0], a[j, 1], a[j, 2] = y0, y1, y2 + Lc
            d[j] = w1 + Lc * w2
    Mplus[0, 0], Mplus[0, 1], Mplus[0, 2] = m00, m01, m02
    Mplus[1, 0], Mplus[1, 1], Mplus[1, 2] = m10, m11, m12
    Mplus[2, 0], Mplus[2, 1], Mplus[2, 2] = m20, m21, m22
    Mq[0], Mq[1], Mq[2] = h0, h1, h2


@njit(cache=True)
def momentum_chain(q, qd, m, L, Lc, Iz, A, w, Mplus, Mq):
    """
    Fill the velocity maps and the momentum terms of the chain (Eq. 23).

    A[j] = ^jT_1 and w[j] (V_j = A[j] η_1 + w[j]), the composite mass matrix
    M+ = T_1^T M T_1 and the joint momentum M^T q̇ = T_1^T M T Z q̇, so that the
    composite momentum of the chain at P_1 in F_1 is h = M+ η_1 + M^T q̇.
    """
    chain_sums(q, qd, m, L, Lc, Iz, A, w, w, A[0, 0], Mplus, Mq, True, False)


@njit(cache=True)
def chain(eta, q, qd, qdd, m, L, Lc, Iz, A, w, V, b, Mplus, R):
    """
    Recursions of Eqs. 23-25 for all bodies at head twist ``eta``.

    Fills A[j] = ^jT_1, w[j], M+ (as ``momentum_chain``), the body twists
    V[j] = A[j] eta + w[j], b[j] (V̇_j = A[j] η̇_1 + b[j]) and
    R = T_1^T (F_gyr - M (T_1-dot eta + T-dot Z q̇ + T Z q̈)) so that
    M+ η̇_1 = R + F_c^+   (Eq. 22/26).
    """
    p = A.shape[0]
    Mq = np.empty(3)
    momentum_chain(q, qd, m, L, Lc, Iz, A, w, Mplus, Mq)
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
def contact_rows(A, w, Lc, a, d):
    """Lateral contact velocity V_c,jy = a[j]·η_1 + d[j]  (cT_j of Eq. 2)."""
    p = A.shape[0]
    for j in range(p):
        for k in range(3):
            a[j, k] = A[j, 1, k] + Lc * A[j, 2, k]
        d[j] = w[j, 1] + Lc * w[j, 2]


@njit(cache=True)
def friction(v, mu_s, mu_k, weight, eps):
    """Lateral static-kinetic Coulomb friction of Eq. 1 (N)."""
    if abs(v) <= eps:
        return -mu_s * weight * v / eps
    return -mu_k * weight * (1.0 if v > 0.0 else -1.0)


@njit(cache=True)
def frames(pose, q, L, Lc, origins, headings, centres):
    """Frame origins P_j, headings θ_j and module centres G_j in the world (docs/model.md §1)."""
    p = origins.shape[0]
    x, y, theta = pose[0], pose[1], pose[2]
    ct, st = math.cos(theta), math.sin(theta)
    for j in range(p):
        if j > 0:
            x += L * ct
            y += L * st
            theta += q[j - 1]
            ct, st = math.cos(theta), math.sin(theta)
        origins[j, 0] = x
        origins[j, 1] = y
        headings[j] = theta
        centres[j, 0] = x + Lc * ct
        centres[j, 1] = y + Lc * st


@njit(cache=True)
def wheel_mu(centres, zone_bounds, zone_mu_s, zone_mu_k, mu_s, mu_k, out_s, out_k):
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
def com_offset(q, L, Lc, out):
    """Fill ``out`` with the CoM of the chain relative to P_1, in F_1 coordinates (Eq. 28)."""
    p = q.shape[0] + 1
    x, y, theta = 0.0, 0.0, 0.0
    ct, st = math.cos(theta), math.sin(theta)
    sx, sy = 0.0, 0.0
    for j in range(p):
        if j > 0:
            x += L * ct
            y += L * st
            theta += q[j - 1]
            ct, st = math.cos(theta), math.sin(theta)
        sx += (x + Lc * ct) / p
        sy += (y + Lc * st) / p
    out[0] = sx
    out[1] = sy


@njit(cache=True)
def explicit(eta, q, qd, qdd, consts, wheel_s, wheel_k, eta_dot, forces, torques):
    """
    Fill η̇_1 of Eq. 26, the friction forces and the joint torques at head twist ``eta``.

    The friction of Eq. 1 is evaluated at ``eta``; the torques that impose q̈ come from
    the backward pass of the same recursion.
    """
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
    chain(eta, q, qd, qdd, m, L, Lc, Iz, A, w, V, b, Mplus, R)
    contact_rows(A, w, Lc, a, d)
    for j in range(p):
        v = V[j, 1] + Lc * V[j, 2]
        forces[j] = friction(v, wheel_s[j], wheel_k[j], m * g, eps)
        for i in range(3):
            R[i] += forces[j] * a[j, i]
    solve3(Mplus, R, eta_dot)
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
