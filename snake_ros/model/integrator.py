"""
Implicit time step of the planar wheeled snake (paper Eq. 22 in momentum form).

The composite momentum h = M+ η_1 + M^T q̇ (Eq. 23), moved to the world, changes only
by the contact impulse, and the CoM moves with it; both are stepped with second-order
BDF.  The stiff part, the regularised lateral Coulomb friction of Eq. 1 (time constant
ε/(μ_s g) ≈ 2e-4 s at the defaults), is implicit: each step solves the 3x3 system for
η_1 with an active set of sticking/slipping wheels.  A step is stable for any dt,
accurate when dt resolves the gait (see ``dynamics.default_dt``), and with μ = 0 the
momenta and the CoM stay constant to round-off.

The state of a simulation is one float array of STATE_SIZE laid out by the S_* indices.
Units: SI throughout (kg, m, s, rad, N, Nm).
"""

import math

import numpy as np

from .kernels import (adjugate3, adjugate_solve, chain_sums, com_offset, frames,
                      momentum_chain, njit, wheel_mu)

STICK = 0          # wheel regime codes of the active set; ±1 = slipping with sign(V)
MAX_ACTIVE_SET_ITERATIONS = 25

# state vector layout of the stepping kernel
S_T, S_X, S_Y, S_THETA, S_ETA, S_HAS_PREV, S_UNCONVERGED = 0, 1, 2, 3, 4, 7, 8
S_COM, S_P, S_L, S_THETA_PREV, S_COM_PREV, S_P_PREV, S_L_PREV = 9, 11, 13, 14, 15, 17, 19
STATE_SIZE = 20


@njit(cache=True)
def sync_momentum(q, qd, consts, state):
    """Fill the CoM and world momenta of ``state`` from its pose and head twist."""
    p = q.shape[0] + 1
    m, L, Lc, Iz = consts[0], consts[1], consts[2], consts[3]
    A = np.empty((p, 3, 3))
    w = np.empty((p, 3))
    Mplus = np.empty((3, 3))
    Mq = np.empty(3)
    s = np.empty(2)
    momentum_chain(q, qd, m, L, Lc, Iz, A, w, Mplus, Mq)
    com_offset(q, L, Lc, s)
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
def advance(Q, QD, q0, dt, state, regime, consts, zone_bounds, zone_mu_s, zone_mu_k,
            out_eta, out_pose):
    """
    Step N times; joint motion rows i of Q/QD are at t + (i+1) dt.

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
    pose = np.empty(3)
    origins = np.empty((p, 2))
    headings = np.empty(p)
    centres = np.empty((p, 2))
    s = np.empty(2)
    wheel_s = np.empty(p)
    wheel_k = np.empty(p)
    stiffness = np.empty(p)      # μ_s m g / ε of a sticking wheel
    slip_force = np.empty(p)     # -μ_k m g of a wheel slipping with V > 0
    zoned = zone_mu_s.shape[0] > 0
    if not zoned:                # uniform ground: the same coefficients at every step
        wheel_mu(centres, zone_bounds, zone_mu_s, zone_mu_k, mu_s, mu_k, wheel_s, wheel_k)
        for j in range(p):
            stiffness[j] = wheel_s[j] * weight / eps
            slip_force[j] = -wheel_k[j] * weight
    q_now = q0.copy()
    q = np.empty(p - 1)
    qd = np.empty(p - 1)
    for i in range(3):
        pose[i] = state[S_X + i]
    for n in range(Q.shape[0]):
        for k in range(p - 1):       # copies, not views: no reference counting per step
            q[k] = Q[n, k]
            qd[k] = QD[n, k]
        if zoned:
            # Friction coefficients of the ground under each wheel at the start of the step.
            frames(pose, q_now, L, Lc, origins, headings, centres)
            wheel_mu(centres, zone_bounds, zone_mu_s, zone_mu_k, mu_s, mu_k, wheel_s,
                     wheel_k)
            for j in range(p):
                stiffness[j] = wheel_s[j] * weight / eps
                slip_force[j] = -wheel_k[j] * weight
        chain_sums(q, qd, m, L, Lc, Iz, A, w, a, d, Mplus, Mq, False, True)
        com_offset(q, L, Lc, s)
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
        mq0, mq1, mq2 = Mq[0], Mq[1], Mq[2]
        # M+ / h, the inertia part of the step's 3x3 system
        i00, i01, i02 = Mplus[0, 0] / h, Mplus[0, 1] / h, Mplus[0, 2] / h
        i10, i11, i12 = Mplus[1, 0] / h, Mplus[1, 1] / h, Mplus[1, 2] / h
        i20, i21, i22 = Mplus[2, 0] / h, Mplus[2, 1] / h, Mplus[2, 2] / h
        e0, e1, e2 = 0.0, 0.0, 0.0
        k00, k01, k02, k10, k11, k12, k20, k21, k22 = (i00, i01, i02, i10, i11, i12, i20,
                                                       i21, i22)
        # cofactors of the matrix, kept while no regime changes
        c00, c01, c02, c10, c11, c12, c20, c21, c22, det = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                                            0.0, 0.0, 0.0, 1.0)
        rebuild = True
        converged = False
        for _outer in range(8):
            # Predicted momentum moved to P_1 and F_1 of the new configuration.
            c, sn = math.cos(theta_new), math.sin(theta_new)
            theta_trig = theta_new
            pb0 = c * p_hat0 + sn * p_hat1
            pb1 = -sn * p_hat0 + c * p_hat1
            base0 = (pb0 - mq0) / h
            base1 = (pb1 - mq1) / h
            base2 = (l_hat + s[0] * pb1 - s[1] * pb0 - mq2) / h
            # M+ (η - η̂)/h = F_c^+(η): active set of sticking (linear) / slipping wheels.
            # The matrix depends on the regimes only; it is rebuilt when one changed.
            converged = False
            for _ in range(MAX_ACTIVE_SET_ITERATIONS):
                r0, r1, r2 = base0, base1, base2
                if rebuild:
                    k00, k01, k02, k10, k11, k12, k20, k21, k22 = (i00, i01, i02, i10, i11,
                                                                   i12, i20, i21, i22)
                for j in range(p):
                    a0, a1, a2 = a[j, 0], a[j, 1], a[j, 2]
                    if regime[j] == STICK:
                        kj = stiffness[j]
                        kd = kj * d[j]
                        r0 -= kd * a0
                        r1 -= kd * a1
                        r2 -= kd * a2
                        if rebuild:
                            ka0, ka1, ka2 = kj * a0, kj * a1, kj * a2
                            k00 += ka0 * a0
                            k01 += ka0 * a1
                            k02 += ka0 * a2
                            k10 += ka1 * a0
                            k11 += ka1 * a1
                            k12 += ka1 * a2
                            k20 += ka2 * a0
                            k21 += ka2 * a1
                            k22 += ka2 * a2
                    else:
                        fj = slip_force[j] * regime[j]
                        r0 += fj * a0
                        r1 += fj * a1
                        r2 += fj * a2
                if rebuild:
                    c00, c01, c02, c10, c11, c12, c20, c21, c22, det = adjugate3(
                        k00, k01, k02, k10, k11, k12, k20, k21, k22)
                    rebuild = False
                e0, e1, e2 = adjugate_solve(c00, c01, c02, c10, c11, c12, c20, c21, c22, det,
                                            r0, r1, r2)
                for j in range(p):
                    v = a[j, 0] * e0 + a[j, 1] * e1 + a[j, 2] * e2 + d[j]
                    if regime[j] == STICK:
                        if abs(v) > eps:
                            regime[j] = 1 if v > 0.0 else -1
                            rebuild = True
                    elif regime[j] * v <= eps:
                        regime[j] = STICK
                        rebuild = True
                if not rebuild:
                    converged = True
                    break
            theta_next = theta_hat + h * e2
            done = abs(theta_next - theta_new) < 1e-13
            theta_new = theta_next
            if done:
                break
        if not converged:
            state[S_UNCONVERGED] += 1.0
        # Momenta of the new state, from h = M+ η + M^T q̇ at P_1 in F_1.
        h0 = mq0 + Mplus[0, 0] * e0 + Mplus[0, 1] * e1 + Mplus[0, 2] * e2
        h1 = mq1 + Mplus[1, 0] * e0 + Mplus[1, 1] * e1 + Mplus[1, 2] * e2
        h2 = mq2 + Mplus[2, 0] * e0 + Mplus[2, 1] * e1 + Mplus[2, 2] * e2
        if theta_new != theta_trig:      # else c, sn are already those of theta_new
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
        state[S_ETA], state[S_ETA + 1], state[S_ETA + 2] = e0, e1, e2
        out_eta[n, 0], out_eta[n, 1], out_eta[n, 2] = e0, e1, e2
        for i in range(3):
            state[S_X + i] = pose[i]
            out_pose[n, i] = pose[i]
        for k in range(p - 1):
            q_now[k] = q[k]
        state[S_HAS_PREV] = 1.0
