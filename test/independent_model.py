"""
A second, independent formulation of the planar wheeled snake, for the tests.

Written from scratch, it imports nothing from ``snake_ros`` and shares no code with it.
Where ``snake_ros.model.dynamics`` uses the composite-body recursion of the paper (Eqs. 22-26)
in the body frame of the head, this module writes Lagrange's equations (d'Alembert's
principle) in the world frame, with complex numbers z = x + i*y for planar vectors:

- generalized coordinates s = (x_1, y_1, theta_1, q_2, ..., q_p): the nose P_1 of the
  head, the heading of the head and the imposed joint angles;
- P_1 = x_1 + i*y_1, P_{j+1} = P_j + L*exp(i*theta_j), theta_j = theta_1 + sum_{i<=j} q_i;
- module centre (CoM and wheel contact) G_j = P_j + L_c*exp(i*theta_j);
- module inertia about G_j: I_G = I_z - m*L_c**2 (I_z is about the frame origin P_j);
- wheel force at G_j along the lateral direction n_j = i*exp(i*theta_j), Coulomb law of
  the paper's Eq. 1 on the lateral contact velocity, normal load m*g, no axial friction.

With the Jacobians dG_j/ds_k (complex) and dtheta_j/ds_k (0 or 1) the kinetic energy is
T = 1/2 sdot^T M(s) sdot, and d'Alembert gives
M(s) sddot + h(s, sdot) = Q(s, sdot) + (0, 0, 0, tau)
with Q_k = sum_j Re(conj(dG_j/ds_k) * F_j). The first three rows give the head acceleration
for an imposed q(t); the last p-1 rows give the joint torques tau.

Units: SI (m, kg, s, rad, N, N m, J, W).
"""

import math

import numpy as np


class IndependentSnake:
    """
    Planar snake of ``num_modules`` identical modules, world-frame Lagrangian model.

    All lengths in m, mass in kg, inertia (about the module frame origin P_j) in kg m^2,
    gravity in m/s^2, friction_velocity_eps in m/s.
    """

    def __init__(self, num_modules, module_mass, module_length, contact_offset,
                 module_inertia, gravity, mu_s, mu_k, friction_velocity_eps):
        self.p = int(num_modules)
        self.m = float(module_mass)
        self.L = float(module_length)
        self.Lc = float(contact_offset)
        self.Iz = float(module_inertia)
        self.IG = self.Iz - self.m * self.Lc ** 2
        self.g = float(gravity)
        self.mu_s = float(mu_s)
        self.mu_k = float(mu_k)
        self.eps = float(friction_velocity_eps)
        self.n = 3 + (self.p - 1)
        # dtheta_j / ds_k: theta_1 enters every heading, q_k every heading j >= k.
        jt = np.zeros((self.p, self.n))
        jt[:, 2] = 1.0
        for k in range(2, self.p + 1):
            jt[k - 1:, 3 + k - 2] = 1.0
        self._jtheta = jt

    @classmethod
    def from_attributes(cls, obj):
        """Build from any object with the attribute names of the project's robot record."""
        return cls(obj.num_modules, obj.module_mass, obj.module_length, obj.contact_offset,
                   obj.module_inertia, obj.gravity, obj.mu_s, obj.mu_k,
                   obj.friction_velocity_eps)

    # ------------------------------------------------------------------ geometry
    def headings(self, theta1, q):
        """Return the module headings theta_j (p,) in rad."""
        return theta1 + np.concatenate(([0.0], np.cumsum(np.asarray(q, dtype=float))))

    def geometry(self, pose, q):
        """Joint points P_j (p,) complex, headings theta_j (p,), centres G_j (p,) complex."""
        x1, y1, theta1 = (float(v) for v in pose)
        th = self.headings(theta1, q)
        e = np.exp(1j * th)
        P = np.empty(self.p, dtype=complex)
        P[0] = complex(x1, y1)
        P[1:] = P[0] + np.cumsum(self.L * e[:-1])
        G = P + self.Lc * e
        return P, th, G

    def jacobians(self, pose, q):
        """dG_j/ds_k (p, n) complex and dtheta_j/ds_k (p, n) for s = (x1, y1, theta1, q)."""
        P, th, G = self.geometry(pose, q)
        jg = np.zeros((self.p, self.n), dtype=complex)
        jg[:, 0] = 1.0
        jg[:, 1] = 1j
        jg[:, 2] = 1j * (G - P[0])           # rotation of the whole chain about P_1
        for k in range(2, self.p + 1):        # rotation of modules k..p about joint P_k
            jg[k - 1:, 3 + k - 2] = 1j * (G[k - 1:] - P[k - 1])
        return jg, self._jtheta, P, th, G

    # ---------------------------------------------------------------- kinematics
    def _sdot(self, head_velocity, qd):
        return np.concatenate((np.asarray(head_velocity, dtype=float),
                               np.asarray(qd, dtype=float)))

    def velocities(self, pose, head_velocity, q, qd):
        """
        World velocities of the centres dG_j/dt (p,) complex and headings rates (p,).

        head_velocity = (xdot_1, ydot_1, thetadot_1) of the nose in the world frame.
        """
        jg, jt, _, _, _ = self.jacobians(pose, q)
        sd = self._sdot(head_velocity, qd)
        return jg @ sd, jt @ sd

    def lateral_velocities(self, pose, head_velocity, q, qd):
        """Lateral contact velocity V_c,jy (p,) m/s, along n_j = i*exp(i*theta_j)."""
        _, th, _ = self.geometry(pose, q)
        gd, _ = self.velocities(pose, head_velocity, q, qd)
        return np.imag(np.exp(-1j * th) * gd)

    def friction(self, lateral_velocity):
        """Lateral wheel force f_j (p,) N of the paper's Eq. 1 (normal load m*g)."""
        v = np.asarray(lateral_velocity, dtype=float)
        mg = self.m * self.g
        stick = np.abs(v) <= self.eps
        return np.where(stick, -self.mu_s * mg * v / self.eps, -self.mu_k * mg * np.sign(v))

    # ------------------------------------------------------------------ dynamics
    def _equations(self, pose, head_velocity, q, qd):
        """Mass matrix M (n, n), bias h (n,) and friction generalized force Q (n,)."""
        jg, jt, _, th, _ = self.jacobians(pose, q)
        sd = self._sdot(head_velocity, qd)
        gd = jg @ sd
        thd = jt @ sd
        e = np.exp(1j * th)
        # velocity-product part of d2G_j/dt2 (what remains when sddot = 0)
        cent = -self.L * thd ** 2 * e
        bias_acc = np.concatenate(([0.0], np.cumsum(cent[:-1]))) - self.Lc * thd ** 2 * e
        M = self.m * np.real(jg.conj().T @ jg) + self.IG * (jt.T @ jt)
        h = self.m * np.real(jg.conj().T @ bias_acc)
        n_lat = 1j * e
        vlat = np.imag(np.conj(e) * gd)
        F = self.friction(vlat) * n_lat
        Q = np.real(jg.conj().T @ F)
        return M, h, Q

    def world_acceleration(self, pose, head_velocity, q, qd, qdd):
        """(xddot_1, yddot_1, thetaddot_1) of the nose in the world frame, m/s^2 and rad/s^2."""
        M, h, Q = self._equations(pose, head_velocity, q, qd)
        qdd = np.asarray(qdd, dtype=float)
        rhs = Q[:3] - h[:3] - M[:3, 3:] @ qdd
        return np.linalg.solve(M[:3, :3], rhs)

    def joint_torques(self, pose, head_velocity, q, qd, qdd):
        """Generalized forces tau_2..tau_p (p-1,) N m of the joint coordinates q_k."""
        M, h, Q = self._equations(pose, head_velocity, q, qd)
        qdd = np.asarray(qdd, dtype=float)
        acc = self.world_acceleration(pose, head_velocity, q, qd, qdd)
        sdd = np.concatenate((acc, qdd))
        return M[3:] @ sdd + h[3:] - Q[3:]

    # ---------------------------------------------------------------- integrals
    def kinetic_energy(self, pose, head_velocity, q, qd):
        """Kinetic energy T, J."""
        gd, thd = self.velocities(pose, head_velocity, q, qd)
        return (0.5 * self.m * float(np.sum(np.abs(gd) ** 2))
                + 0.5 * self.IG * float(np.sum(thd ** 2)))

    def linear_momentum(self, pose, head_velocity, q, qd):
        """Total linear momentum (px, py), kg m/s."""
        gd, _ = self.velocities(pose, head_velocity, q, qd)
        s = self.m * np.sum(gd)
        return np.array([s.real, s.imag])

    def angular_momentum(self, pose, head_velocity, q, qd, about=(0.0, 0.0)):
        """Angular momentum about the fixed world point ``about``, kg m^2/s."""
        _, _, G = self.geometry(pose, q)
        gd, thd = self.velocities(pose, head_velocity, q, qd)
        r = G - complex(about[0], about[1])
        return float(self.m * np.sum(np.imag(np.conj(r) * gd)) + self.IG * np.sum(thd))

    def com(self, pose, q):
        """Robot CoM (mean of the module centres), (2,) m."""
        _, _, G = self.geometry(pose, q)
        c = np.mean(G)
        return np.array([c.real, c.imag])

    def friction_power(self, pose, head_velocity, q, qd):
        """Power of the wheel forces sum_j f_j V_c,jy, W (<= 0)."""
        v = self.lateral_velocities(pose, head_velocity, q, qd)
        return float(np.sum(self.friction(v) * v))

    def joint_power(self, pose, head_velocity, q, qd, qdd):
        """Power of the joint torques sum_j tau_j qdot_j, W."""
        return float(np.dot(self.joint_torques(pose, head_velocity, q, qd, qdd), qd))

    def energy_terms(self, pose, head_velocity, q, qd, qdd):
        """(joint power sum tau qdot [W], friction power sum f V_c,y [W], kinetic energy [J])."""
        M, h, Q = self._equations(pose, head_velocity, q, qd)
        qd = np.asarray(qd, dtype=float)
        qdd = np.asarray(qdd, dtype=float)
        acc = np.linalg.solve(M[:3, :3], Q[:3] - h[:3] - M[:3, 3:] @ qdd)
        sd = self._sdot(head_velocity, qd)
        tau = M[3:] @ np.concatenate((acc, qdd)) + h[3:] - Q[3:]
        # Q . sdot is the power of the wheel forces; 1/2 sdot^T M sdot the kinetic energy.
        return float(tau @ qd), float(Q @ sd), 0.5 * float(sd @ M @ sd)

    def zero_momentum_head_velocity(self, pose, q, qd):
        """
        World head velocity (xdot_1, ydot_1, thetadot_1) giving zero linear and angular momentum.

        The generalized momenta of (x_1, y_1, theta_1) are the linear momentum and the
        angular momentum about P_1; both vanish when M_ff sdot_f = -M_fq qdot.
        """
        jg, jt, _, _, _ = self.jacobians(pose, q)
        M = self.m * np.real(jg.conj().T @ jg) + self.IG * (jt.T @ jt)
        return np.linalg.solve(M[:3, :3], -M[:3, 3:] @ np.asarray(qd, dtype=float))


# ---------------------------------------------------------------- frame changes
def world_to_body_velocity(theta1, head_velocity):
    """World (xdot, ydot, thetadot) of the nose -> body-frame eta = (V1x, V1y, Omega1z)."""
    c, s = math.cos(theta1), math.sin(theta1)
    xd, yd, w = head_velocity
    return np.array([c * xd + s * yd, -s * xd + c * yd, w])


def body_to_world_velocity(theta1, eta):
    """Body-frame eta = (V1x, V1y, Omega1z) -> world (xdot, ydot, thetadot) of the nose."""
    c, s = math.cos(theta1), math.sin(theta1)
    vx, vy, w = eta
    return np.array([c * vx - s * vy, s * vx + c * vy, w])


def world_to_body_acceleration(theta1, eta, world_acc):
    """
    World (xddot, yddot, thetaddot) -> body-frame eta_dot = (V1x_dot, V1y_dot, Omega1z_dot).

    a_P1 = R(theta) (V1x_dot - Omega V1y, V1y_dot + Omega V1x).
    """
    c, s = math.cos(theta1), math.sin(theta1)
    ax, ay, alpha = world_acc
    vx, vy, w = eta
    abx = c * ax + s * ay
    aby = -s * ax + c * ay
    return np.array([abx + w * vy, aby - w * vx, alpha])


# ----------------------------------------------------------------------- gait
def serpenoid(t, num_modules, omega, winding_angle, wave_number, direction=1):
    """
    Joint motion q_j = A sin(omega t - direction (j-1) beta), j = 2..p, at constant omega.

    A = 2 alpha_o sin(beta/2), beta = 2 pi K_n / p. Returns q, qdot, qddot (p-1,) in rad, rad/s,
    rad/s^2.
    """
    beta = 2.0 * math.pi * wave_number / num_modules
    amp = 2.0 * winding_angle * math.sin(beta / 2.0)
    j = np.arange(2, num_modules + 1)
    arg = omega * t - direction * (j - 1) * beta
    return amp * np.sin(arg), amp * omega * np.cos(arg), -amp * omega ** 2 * np.sin(arg)


# ----------------------------------------------------------------- integrator
def rk4_head(model, pose0, head_velocity0, t0, dt, steps, joint_motion):
    """
    Classical RK4 of the head state (x1, y1, theta1, xdot1, ydot1, thetadot1), world frame.

    joint_motion(t) -> (q, qd, qdd). Returns times (steps+1,), poses (steps+1, 3) and world
    head velocities (steps+1, 3), starting with the initial state.
    """
    def rhs(t, y):
        q, qd, qdd = joint_motion(t)
        return np.concatenate((y[3:], model.world_acceleration(y[:3], y[3:], q, qd, qdd)))

    y = np.concatenate((np.asarray(pose0, dtype=float), np.asarray(head_velocity0, dtype=float)))
    out = np.empty((steps + 1, 6))
    out[0] = y
    t = t0
    for i in range(steps):
        k1 = rhs(t, y)
        k2 = rhs(t + 0.5 * dt, y + 0.5 * dt * k1)
        k3 = rhs(t + 0.5 * dt, y + 0.5 * dt * k2)
        k4 = rhs(t + dt, y + dt * k3)
        y = y + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        t = t0 + (i + 1) * dt
        out[i + 1] = y
    times = t0 + dt * np.arange(steps + 1)
    return times, out[:, :3], out[:, 3:]


# ------------------------------------------------------------ ramp of the gait frequency
def dopri45(rhs, t0, y0, t1, rtol=1e-10, atol=1e-12, h0=1e-4, h_max=1e-2):
    """
    Adaptive Dormand-Prince 5(4) from t0 to exactly t1; returns (y(t1), steps, rejected).

    The error of each step is the embedded 4th-order estimate, scaled by atol + rtol*|y|;
    a step is accepted when its RMS is <= 1 and the next step size follows the usual
    0.9 * err**(-1/5) rule (clipped to [0.2, 5] and to h_max).
    """
    c = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)
    a = ((),
         (1 / 5,),
         (3 / 40, 9 / 40),
         (44 / 45, -56 / 15, 32 / 9),
         (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
         (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
         (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84))
    b5 = np.array((35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0))
    b4 = np.array((5179 / 57600, 0.0, 7571 / 16695, 393 / 640, -92097 / 339200, 187 / 2100,
                   1 / 40))
    t, y = float(t0), np.asarray(y0, dtype=float).copy()
    h = min(h0, t1 - t0)
    steps = rejected = 0
    k = np.empty((7, y.size))
    while t1 - t > 1e-15 * max(1.0, abs(t1)):
        h = min(h, t1 - t)
        for i in range(7):
            yi = y + h * sum(a[i][j] * k[j] for j in range(i)) if i else y
            k[i] = rhs(t + c[i] * h, yi)
        y5 = y + h * (b5 @ k)
        err = h * ((b5 - b4) @ k)
        scale = atol + rtol * np.maximum(np.abs(y), np.abs(y5))
        norm = float(np.sqrt(np.mean((err / scale) ** 2)))
        if norm <= 1.0:
            t = t + h if t1 - (t + h) > 1e-15 * max(1.0, abs(t1)) else t1
            y = y5
            steps += 1
        else:
            rejected += 1
        factor = 5.0 if norm == 0.0 else min(5.0, max(0.2, 0.9 * norm ** -0.2))
        h = min(h * factor, h_max)
    return y, steps, rejected


def ramp_cycle_means(model, omegas, winding_angle, wave_number, direction=1, rtol=1e-10,
                     atol=1e-12):
    """
    Run the paper's sweep protocol from rest: one cycle at each omega (rad/s) in turn.

    The joints follow the serpenoid at omega_n during cycle n, starting at its phase 0
    (the phase is continuous: it is 2*pi*n at every boundary); the head starts at rest
    (zero world velocity) in the pose (0, 0, 0). At a boundary the joint rates jump; the
    wheel forces are bounded, so the generalized momenta of the head coordinates
    M_ff sdot_f + M_fq qdot (linear momentum and angular momentum) carry over, and the
    head velocity jumps by v0(qdot_new) - v0(qdot_old), with v0 the zero-momentum
    velocity. Returns the cycle means of V_1x (body frame of the head, m/s), each the exact
    integral over its cycle (an extra state) divided by the period.
    """
    p = model.p
    y = np.zeros(7)          # x1, y1, theta1, xdot1, ydot1, thetadot1, integral of V_1x
    means = []
    t_start = 0.0
    previous_qd = None
    for omega in omegas:
        period = 2 * math.pi / omega

        def joints(t, omega=omega, t_start=t_start):
            return serpenoid(t - t_start, p, omega, winding_angle, wave_number, direction)

        q0, qd0, _ = joints(t_start)
        if previous_qd is not None:
            pose = y[:3]
            y[3:6] = (y[3:6] + model.zero_momentum_head_velocity(pose, q0, qd0)
                      - model.zero_momentum_head_velocity(pose, q0, previous_qd))

        def rhs(t, state, joints=joints):
            q, qd, qdd = joints(t)
            acc = model.world_acceleration(state[:3], state[3:6], q, qd, qdd)
            v1x = world_to_body_velocity(state[2], state[3:6])[0]
            return np.concatenate((state[3:6], acc, [v1x]))

        start = y[6]
        y, _, _ = dopri45(rhs, t_start, y, t_start + period, rtol=rtol, atol=atol)
        means.append((y[6] - start) / period)
        previous_qd = joints(t_start + period)[1]
        t_start += period
    return means
