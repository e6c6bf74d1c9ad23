"""Heel-strike impact: the rigid, instantaneous, inelastic map and the leg swap.

At heel strike the swing foot hits the ground and becomes the new stance
foot.  The impact is modelled as rigid and instantaneous (Hurmuzlu and
Marghitu 1994; Westervelt, Grizzle et al. 2007): the configuration does not
change, the velocities jump, and the ground exerts an impulse ``F`` on the
striking foot such that it stops.  In extended coordinates
``q_e = (q, x_st, y_st)``, in which the old stance foot is free, with the
extended mass matrix ``D_e`` and the swing-foot Jacobian ``E``,

    [ D_e  -E^T ] [ dq_e+ ]   [ D_e dq_e- ]
    [ E      0  ] [   F   ] = [     0     ]

with ``dq_e- = (dq-, 0, 0)`` because the old stance foot was at rest.
Then the legs are relabelled, ``q+ = S q-`` and ``dq+ = S dq_e+[:5]``
(:func:`biped.kinematics.leg_swap_matrix`).

The seed report's eq. 15, ``M(q+) dq+ = M(q-) dq-``, conserves a momentum
that is not conserved: it leaves out the impulse at the new stance foot, so
that foot keeps moving after the "impact".  It is provided as
:func:`seed_impact` for comparison.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from .dynamics import Model, symbolic_functions
from .kinematics import leg_swap_matrix
from .params import PARAM_NAMES

__all__ = [
    "heel_strike",
    "seed_impact",
    "relabel",
    "impact_velocities",
    "casadi_heel_strike",
    "GROUND_TOLERANCE",
]

#: Largest swing-foot height [m] accepted as "on the ground" by :func:`heel_strike`.
GROUND_TOLERANCE = 1e-6

_S = leg_swap_matrix()


def relabel(x: Any) -> np.ndarray:
    """Swap stance and swing leg in a state ``x = (q, dq)`` (no velocity jump).

    Parameters
    ----------
    x : array_like, shape (10,)

    Returns
    -------
    ndarray, shape (10,)
    """
    x = np.asarray(x, dtype=float)
    return np.concatenate([_S @ x[:5], _S @ x[5:]])


def impact_velocities(model: Model, q: Any, dq_minus: Any) -> tuple[np.ndarray, np.ndarray]:
    """Solve the rigid impact in extended coordinates, before relabelling.

    Parameters
    ----------
    model : Model
    q : array_like, shape (5,)
        Configuration at impact (old labels).
    dq_minus : array_like, shape (5,)
        Joint rates just before impact.

    Returns
    -------
    dqe_plus : ndarray, shape (7,)
        Extended rates just after impact (old labels); entries 5, 6 are the
        velocity of the old stance foot, which is now free.
    impulse : ndarray, shape (2,)
        Impulse of the ground on the striking foot [N s].
    """
    q = np.asarray(q, dtype=float)
    De = model.extended_mass_matrix(q)
    E = model.swing_foot_jacobian(q)
    K = np.zeros((9, 9))
    K[:7, :7] = De
    K[:7, 7:] = -E.T
    K[7:, :7] = E
    rhs = np.zeros(9)
    rhs[:7] = De @ np.concatenate([np.asarray(dq_minus, dtype=float), [0.0, 0.0]])
    sol = np.linalg.solve(K, rhs)
    return sol[:7], sol[7:]


def heel_strike(model: Model, x_minus: Any, *, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The heel-strike map: rigid impact, then the leg swap.

    Parameters
    ----------
    model : Model
    x_minus : array_like, shape (10,)
        State ``(q, dq)`` just before impact, in the model's coordinates.
    check : bool
        When true (default), reject states whose swing foot is not on the
        ground (``|y| > GROUND_TOLERANCE``) or not moving downward.

    Returns
    -------
    x_plus : ndarray, shape (10,)
        State just after impact, relabelled so that the striking foot is the
        new stance foot at the origin.
    impulse : ndarray, shape (2,)
        Impulse of the ground on the new stance foot [N s].

    Raises
    ------
    ValueError
        For a non-finite state, or (with ``check``) a swing foot off the
        ground or moving upward.
    """
    x_minus = np.asarray(x_minus, dtype=float)
    if x_minus.shape != (10,):
        raise ValueError(f"x_minus must have shape (10,), got {x_minus.shape}")
    if not np.all(np.isfinite(x_minus)):
        raise ValueError(f"x_minus must be finite, got {x_minus}")
    q, dq = x_minus[:5], x_minus[5:]
    if check:
        height = model.points(q)["swing_foot"][1]
        if abs(height) > GROUND_TOLERANCE:
            raise ValueError(
                f"heel strike needs the swing foot on the ground: its height is {height:.3g} m "
                f"(tolerance {GROUND_TOLERANCE:g} m)"
            )
        vy = (model.swing_foot_jacobian(q)[:, :5] @ dq)[1]
        if vy >= 0:
            raise ValueError(
                f"heel strike needs the swing foot moving down: its vertical velocity is {vy:.3g} m/s"
            )
    dqe, impulse = impact_velocities(model, q, dq)
    x_plus = np.concatenate([_S @ q, _S @ dqe[:5]])
    return x_plus, impulse


def seed_impact(model: Model, x_minus: Any) -> np.ndarray:
    """The seed's eq. 15: leg swap and ``M(q+) dq+ = M(q-) dq-``.

    Not a physical impact (no impulse at the new stance foot); kept to show
    the difference.

    Parameters
    ----------
    model : Model
    x_minus : array_like, shape (10,)

    Returns
    -------
    ndarray, shape (10,)
    """
    x_minus = np.asarray(x_minus, dtype=float)
    q_minus, dq_minus = x_minus[:5], x_minus[5:]
    q_plus = _S @ q_minus
    dq_plus = np.linalg.solve(model.mass_matrix(q_plus), model.mass_matrix(q_minus) @ dq_minus)
    return np.concatenate([q_plus, dq_plus])


@functools.lru_cache(maxsize=1)
def casadi_heel_strike() -> Any:
    """CasADi Function ``(x_minus[10], p[13]) -> (x_plus[10], impulse[2])``.

    The same map as :func:`heel_strike` (without the checks), for use in
    optimisation constraints such as periodicity ``x(0) = Delta(x(T))``.
    """
    import casadi as ca

    fn = symbolic_functions()
    x = ca.SX.sym("x_minus", 10)
    p = ca.SX.sym("p", len(PARAM_NAMES))
    q, dq = x[:5], x[5:]
    De = fn.extended_mass_matrix(q, p)
    E = fn.swing_foot_jacobian(q, p)
    K = ca.blockcat([[De, -E.T], [E, ca.SX.zeros(2, 2)]])
    rhs = ca.vertcat(De @ ca.vertcat(dq, 0, 0), 0, 0)
    sol = ca.solve(K, rhs)
    S = ca.DM(_S)
    x_plus = ca.vertcat(S @ q, S @ sol[:5])
    return ca.Function("heel_strike", [x, p], [x_plus, sol[7:]], ["x_minus", "p"], ["x_plus", "impulse"])
