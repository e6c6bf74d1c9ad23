"""Kinematics of the planar 5-link walker in single stance.

Coordinates
-----------
The generalized coordinates are the five **relative joint angles**
``q = (q1, ..., q5)`` [rad], one per joint, in chain order from the stance
foot (the origin) upward and then down the swing leg:

====  ===============  ====================================================
q     joint            angle
====  ===============  ====================================================
q1    stance ankle     stance tibia relative to the ground (vertical)
q2    stance knee      stance femur relative to stance tibia
q3    stance hip       trunk relative to stance femur
q4    swing hip        swing femur relative to trunk
q5    swing knee       swing tibia relative to swing femur
====  ===============  ====================================================

Because each coordinate is the angle across one joint, a torque at joint
``j`` does work ``u_j dq_j``: the actuation matrix is a selection of columns
of the identity.

The **absolute angles** ``theta = (theta1, ..., theta5)`` of the links
stance tibia, stance femur, trunk, swing femur, swing tibia are the running
sums ``theta_i = q1 + ... + q_i``.  Each is measured counter-clockwise from
the upward vertical, for the vector pointing from the link's lower end to
its upper end (foot to knee, knee to hip, hip to trunk top); for the swing
links that is the same as the angle of the hanging link from the downward
vertical.  The walker walks in +x, gravity points in -y.

A link at absolute angle ``theta`` points along
``R(theta) e_y = (-sin theta, cos theta)`` with the rotation matrix

    R(theta) = [[cos theta, -sin theta],
                [sin theta,  cos theta]].

(The seed report's eq. 1 omits the minus sign; without it the matrix is not
a rotation: its determinant is ``cos 2 theta`` rather than 1.)
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "JOINTS",
    "LINKS",
    "POINTS",
    "absolute_angles",
    "relative_angles",
    "rotation",
    "homogeneous",
    "link_direction",
    "forward_kinematics",
    "forward_kinematics_homogeneous",
    "leg_swap_matrix",
    "knee_flexion",
    "hip_flexion",
]

#: Joint names in coordinate order.
JOINTS: tuple[str, ...] = ("stance_ankle", "stance_knee", "stance_hip", "swing_hip", "swing_knee")
#: Link names in the order of the absolute angles and of the centres of mass.
LINKS: tuple[str, ...] = ("stance_tibia", "stance_femur", "trunk", "swing_femur", "swing_tibia")
#: Names of the points returned by :func:`forward_kinematics`.
POINTS: tuple[str, ...] = ("stance_foot", "stance_knee", "hip", "swing_knee", "swing_foot", "trunk_top")

# running-sum matrix: theta = _CUMSUM @ q
_CUMSUM = np.tril(np.ones((5, 5)))


def _math(x: Any) -> Any:
    """The module whose sin/cos apply to ``x``: sympy, casadi or numpy."""
    items = x if isinstance(x, (list, tuple)) else [x]
    for item in items:
        mod = type(item).__module__
        if mod.startswith("sympy"):
            import sympy

            return sympy
        if mod.startswith("casadi"):
            import casadi

            return casadi
    return np


def absolute_angles(q: Any) -> Any:
    """Absolute link angles from relative joint angles.

    Parameters
    ----------
    q : array_like, shape (..., 5), or a list of 5 sympy/CasADi scalars
        Relative joint angles [rad].

    Returns
    -------
    Same type: absolute angles of stance tibia, stance femur, trunk, swing
    femur, swing tibia [rad].

    Examples
    --------
    >>> absolute_angles([0.1, 0.2, 0.3, 0.4, 0.5]).round(12).tolist()
    [0.1, 0.3, 0.6, 1.0, 1.5]
    """
    if isinstance(q, (list, tuple)):
        out, total = [], 0
        for qi in q:
            total = total + qi
            out.append(total)
        if _math(list(q)) is np:
            return np.asarray(out, dtype=float)
        return out
    return np.cumsum(np.asarray(q, dtype=float), axis=-1)


def relative_angles(theta: Any) -> Any:
    """Relative joint angles from absolute link angles (inverse of :func:`absolute_angles`).

    Parameters
    ----------
    theta : array_like, shape (..., 5)

    Returns
    -------
    ndarray, shape (..., 5)
    """
    if isinstance(theta, (list, tuple)) and _math(list(theta)) is not np:
        return [theta[0]] + [theta[i] - theta[i - 1] for i in range(1, 5)]
    theta = np.asarray(theta, dtype=float)
    return np.diff(theta, axis=-1, prepend=0.0)


def rotation(theta: Any) -> Any:
    """The 2-D rotation matrix ``R(theta)`` (counter-clockwise).

    Returns
    -------
    ndarray, shape (2, 2) (a sympy Matrix for a sympy angle)

    Examples
    --------
    >>> R = rotation(0.3)
    >>> round(float(np.linalg.det(R)), 12)
    1.0
    """
    m = _math(theta)
    c, s = m.cos(theta), m.sin(theta)
    if m is np:
        return np.array([[c, -s], [s, c]])
    if m.__name__ == "sympy":
        return m.Matrix([[c, -s], [s, c]])
    return m.vertcat(m.horzcat(c, -s), m.horzcat(s, c))


def homogeneous(theta: Any, x: float = 0.0, y: float = 0.0) -> np.ndarray:
    """Homogeneous transform: rotate by ``theta``, then translate by ``(x, y)``.

    The corrected form of the seed's eq. 1.

    Returns
    -------
    ndarray, shape (3, 3)
    """
    T = np.eye(3)
    T[:2, :2] = rotation(float(theta))
    T[:2, 2] = (x, y)
    return T


def link_direction(theta: Any) -> tuple[Any, Any]:
    """Unit vector ``R(theta) e_y = (-sin theta, cos theta)`` of a link at absolute angle ``theta``."""
    m = _math(theta)
    return -m.sin(theta), m.cos(theta)


def forward_kinematics(q: Any, lengths: Any, coms: Any) -> tuple[dict[str, tuple[Any, Any]], list[tuple[Any, Any]]]:
    """Positions of the joints and of the centres of mass.

    Works on numpy arrays (any leading batch shape), sympy symbols and CasADi
    symbols alike; it is the single kinematic description from which the
    dynamics are derived.

    Parameters
    ----------
    q : array_like, shape (..., 5), or a list of 5 symbols
        Relative joint angles [rad].
    lengths : sequence of 3
        Tibia, femur, trunk lengths [m].
    coms : sequence of 3
        Tibia, femur, trunk centre-of-mass distances from each link's lower
        end [m] (see :mod:`biped.params`).

    Returns
    -------
    points : dict
        ``name -> (x, y)`` for the names in :data:`POINTS`.
    centres : list of 5 (x, y)
        Centres of mass in the order of :data:`LINKS`.
    """
    if isinstance(q, (list, tuple)) and _math(list(q)) is not np:
        theta = absolute_angles(list(q))
    else:
        q = np.asarray(q, dtype=float)
        theta = np.moveaxis(absolute_angles(q), -1, 0)
    l_t, l_f, l_T = lengths
    c_t, c_f, c_T = coms
    d = [link_direction(theta[i]) for i in range(5)]

    def along(p: tuple[Any, Any], u: tuple[Any, Any], s: Any) -> tuple[Any, Any]:
        return p[0] + s * u[0], p[1] + s * u[1]

    foot = (0 * theta[0], 0 * theta[0])
    knee = along(foot, d[0], l_t)
    hip = along(knee, d[1], l_f)
    top = along(hip, d[2], l_T)
    swing_knee = along(hip, d[3], -l_f)
    swing_foot = along(swing_knee, d[4], -l_t)
    points = {
        "stance_foot": foot,
        "stance_knee": knee,
        "hip": hip,
        "swing_knee": swing_knee,
        "swing_foot": swing_foot,
        "trunk_top": top,
    }
    centres = [
        along(foot, d[0], c_t),
        along(knee, d[1], c_f),
        along(hip, d[2], c_T),
        along(swing_knee, d[3], c_f),  # c_f is measured from the knee
        along(swing_foot, d[4], c_t),
    ]
    return points, centres


def forward_kinematics_homogeneous(q: Any, lengths: Any) -> dict[str, np.ndarray]:
    """Joint positions by chaining homogeneous transforms of the *relative* angles.

    An independent route to :func:`forward_kinematics` (used in the tests and
    in the kinematics chapter): ``T = R(q1) Tr(l_t) R(q2) Tr(l_f) ...``, where
    composing rotations by relative angles yields the absolute angles.

    Parameters
    ----------
    q : array_like, shape (5,)
    lengths : sequence of 3

    Returns
    -------
    dict of name -> ndarray, shape (2,)
    """
    q = np.asarray(q, dtype=float)
    l_t, l_f, l_T = (float(v) for v in lengths)
    origin = np.array([0.0, 0.0, 1.0])
    T_knee = homogeneous(q[0]) @ homogeneous(0.0, 0.0, l_t)
    T_hip = T_knee @ homogeneous(q[1]) @ homogeneous(0.0, 0.0, l_f)
    T_trunk = T_hip @ homogeneous(q[2])
    T_top = T_trunk @ homogeneous(0.0, 0.0, l_T)
    T_swing_knee = T_trunk @ homogeneous(q[3]) @ homogeneous(0.0, 0.0, -l_f)
    T_swing_foot = T_swing_knee @ homogeneous(q[4]) @ homogeneous(0.0, 0.0, -l_t)
    frames = {
        "stance_foot": np.eye(3),
        "stance_knee": T_knee,
        "hip": T_hip,
        "swing_knee": T_swing_knee,
        "swing_foot": T_swing_foot,
        "trunk_top": T_top,
    }
    return {name: (T @ origin)[:2] for name, T in frames.items()}


def leg_swap_matrix() -> np.ndarray:
    """The relabelling ``q+ = S q-`` that swaps stance and swing leg.

    In absolute angles the swap exchanges the two tibias and the two femurs
    (the seed's theta1 <-> theta2, theta3 <-> theta4 in its own numbering;
    theta1 <-> theta5 and theta2 <-> theta4 in ours).  In relative angles it
    is ``S = D P C`` with ``C`` the running sum, ``P`` the reversal and ``D``
    the difference.  ``S @ S`` is the identity.

    Returns
    -------
    ndarray, shape (5, 5)
    """
    P = np.eye(5)[::-1]
    D = np.linalg.inv(_CUMSUM)
    return np.rint(D @ P @ _CUMSUM)


def _joint(q: Any, i: int) -> Any:
    if isinstance(q, (list, tuple)) and _math(list(q)) is np:
        q = np.asarray(q, dtype=float)
    return q[..., i] if isinstance(q, np.ndarray) else q[i]


def knee_flexion(q: Any) -> tuple[Any, Any]:
    """Flexion of the stance and swing knee [rad]; > 0 means the knee bends the human way.

    The human way puts the knee ahead (+x) of the line from hip to foot:
    stance flexion is ``q2 = theta2 - theta1``, swing flexion is
    ``-q5 = theta4 - theta5``.

    Parameters
    ----------
    q : array_like, shape (..., 5), or a CasADi vector

    Returns
    -------
    (stance, swing)
    """
    return _joint(q, 1), -_joint(q, 4)


def hip_flexion(q: Any) -> tuple[Any, Any]:
    """Flexion of the stance and swing hip [rad]; thigh ahead of the trunk's line is > 0.

    Stance hip flexion is ``theta2 - theta3 = -q3``; swing hip flexion is
    ``theta4 - theta3 = q4``.

    Parameters
    ----------
    q : array_like, shape (..., 5), or a CasADi vector

    Returns
    -------
    (stance, swing)
    """
    return -_joint(q, 2), _joint(q, 3)
