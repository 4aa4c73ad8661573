"""
The snake as the one entity of simulation_interfaces: EntityState in and out.

Pure conversions between an EntityState message (head_link in odom) and the model's
head state (pose (x, y, theta_1) and twist (V_1x, V_1y, omega_1) in frame F_1), and the
checks of a state to set; no rclpy. head_link is F_1 turned by pi about z.
"""

import math

ENTITY = 'snake'
WORLD_FRAME = ''                   # the world frame in the standard, here odom
# Largest |x|, |y| accepted in odom (as the initial_x/initial_y parameters), m.
POSITION_LIMIT = 1.0e6
# A quaternion whose norm is this close to 1 is normalised; one farther off is refused.
QUATERNION_NORM_TOLERANCE = 1.0e-3
# Largest roll/pitch component (x, y of the unit quaternion) taken as a pure yaw.
TILT_TOLERANCE = 1.0e-6
# Kinds of error of entity_state_error: the pose is invalid, or the request fails.
INVALID_POSE = 'invalid pose'
FAILED = 'failed'


def _finite(*values) -> bool:
    return all(math.isfinite(v) for v in values)


def fill_entity_state(state, frame_id, stamp, pose, eta, acceleration) -> None:
    """
    Write head_link's pose, twist and acceleration in odom axes into ``state``.

    ``stamp`` is (sec, nanosec); ``pose``, ``eta`` and ``acceleration`` (a_1x, a_1y,
    alpha_1, in F_1) are the model's head state.
    """
    x, y, theta = pose
    v_x, v_y, omega = eta
    a_x, a_y, alpha = acceleration
    c, s = math.cos(theta), math.sin(theta)
    state.header.frame_id = frame_id
    state.header.stamp.sec, state.header.stamp.nanosec = int(stamp[0]), int(stamp[1])
    yaw = theta + math.pi
    state.pose.position.x, state.pose.position.y = x, y
    state.pose.orientation.z = math.sin(0.5 * yaw)
    state.pose.orientation.w = math.cos(0.5 * yaw)
    # Twist of head_link in odom axes: R(theta_1) (V_1x, V_1y); acceleration likewise,
    # with the transport term of the turning frame F_1.
    state.twist.linear.x = c * v_x - s * v_y
    state.twist.linear.y = s * v_x + c * v_y
    state.twist.angular.z = omega
    ax, ay = a_x - omega * v_y, a_y + omega * v_x
    state.acceleration.linear.x = c * ax - s * ay
    state.acceleration.linear.y = s * ax + c * ay
    state.acceleration.angular.z = alpha


def head_state_of(state) -> tuple:
    """(pose, eta) of the model's head from a checked EntityState (see entity_state_error)."""
    o = state.pose.orientation
    yaw = 2.0 * math.atan2(o.z, o.w)
    theta = yaw - math.pi              # head_link is F_1 turned by pi about z
    c, s = math.cos(theta), math.sin(theta)
    vx, vy = state.twist.linear.x, state.twist.linear.y
    eta = (c * vx + s * vy, -s * vx + c * vy, state.twist.angular.z)   # R(theta_1)^T v
    theta = math.atan2(math.sin(theta), math.cos(theta))
    return (state.pose.position.x, state.pose.position.y, theta), eta


def entity_state_error(state, odom_frame='odom'):
    """(INVALID_POSE or FAILED, one-line reason) for a state that cannot be set, or None."""
    frame = state.header.frame_id
    if frame not in (WORLD_FRAME, odom_frame):
        return FAILED, (f"state.header.frame_id = '{frame}' is not allowed: use "
                        f"'{odom_frame}' or '' (the world frame)")
    p, o = state.pose.position, state.pose.orientation
    for name, value in (('x', p.x), ('y', p.y), ('z', p.z)):
        if not _finite(value):
            return INVALID_POSE, f'state.pose.position.{name} = {value} is not allowed: not finite'
    for name, value in (('x', p.x), ('y', p.y)):
        if abs(value) > POSITION_LIMIT:
            return INVALID_POSE, (f'state.pose.position.{name} = {value:g} is not allowed: '
                                  f'|{name}| <= {POSITION_LIMIT:g} m')
    if p.z != 0.0:
        return INVALID_POSE, (f'state.pose.position.z = {p.z:g} is not allowed: the robot '
                              'moves in the plane z = 0')
    quaternion = (o.x, o.y, o.z, o.w)
    if not _finite(*quaternion):
        return INVALID_POSE, f'state.pose.orientation = {quaternion} is not allowed: not finite'
    norm = math.sqrt(sum(v * v for v in quaternion))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        return INVALID_POSE, (f'state.pose.orientation = {quaternion} is not allowed: not a '
                              f'unit quaternion (norm {norm:.6g})')
    if abs(o.x) / norm > TILT_TOLERANCE or abs(o.y) / norm > TILT_TOLERANCE:
        return INVALID_POSE, (f'state.pose.orientation = {quaternion} is not allowed: it tilts '
                              'the robot out of the plane (only a rotation about z)')
    t = state.twist
    for name, value in (('linear.x', t.linear.x), ('linear.y', t.linear.y),
                        ('linear.z', t.linear.z), ('angular.x', t.angular.x),
                        ('angular.y', t.angular.y), ('angular.z', t.angular.z)):
        if not _finite(value):
            return FAILED, f'state.twist.{name} = {value} is not allowed: not finite'
    for name, value in (('linear.z', t.linear.z), ('angular.x', t.angular.x),
                        ('angular.y', t.angular.y)):
        if value != 0.0:
            return FAILED, (f'state.twist.{name} = {value:g} is not allowed: the robot '
                            'moves in the plane (must be 0)')
    return None
