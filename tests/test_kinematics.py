"""Tests of biped.kinematics: angles, rotation, forward kinematics and the leg swap."""

import casadi as ca
import numpy as np
import pytest

from biped import Model
from biped.dynamics import symbolic_functions
from biped.kinematics import (
    POINTS,
    absolute_angles,
    forward_kinematics_homogeneous,
    hip_flexion,
    knee_flexion,
    leg_swap_matrix,
    relative_angles,
    rotation,
)

RNG = np.random.default_rng(20261214)
STATES = RNG.uniform(-np.pi, np.pi, size=(100, 5))


def test_absolute_relative_round_trip():
    theta = absolute_angles(STATES)
    assert np.allclose(relative_angles(theta), STATES, atol=1e-14)
    assert np.allclose(theta[:, 2], STATES[:, :3].sum(axis=1))


def test_rotation_is_a_rotation_and_the_seed_matrix_is_not():
    for angle in RNG.uniform(-np.pi, np.pi, 20):
        R = rotation(angle)
        assert np.allclose(R @ R.T, np.eye(2), atol=1e-15)
        assert np.linalg.det(R) == pytest.approx(1.0)
        c, s = np.cos(angle), np.sin(angle)
        seed = np.array([[c, s], [s, c]])  # the seed's eq. 1 without the minus sign
        assert np.linalg.det(seed) == pytest.approx(np.cos(2 * angle))


def test_upright_configuration():
    m = Model()
    pts = m.points(np.zeros(5))
    assert np.allclose(pts["hip"], [0.0, 0.8])
    assert np.allclose(pts["trunk_top"], [0.0, 1.425])
    assert np.allclose(pts["swing_foot"], [0.0, 0.0])
    G = m.coms(np.zeros(5))
    assert np.allclose(G[:, 1], [0.272, 0.4 + 0.237, 1.0, 0.4 + 0.237, 0.272])


def test_forward_kinematics_matches_homogeneous_chain():
    m = Model()
    lengths = (0.4, 0.4, 0.625)
    for q in STATES[:30]:
        a = m.points(q)
        b = forward_kinematics_homogeneous(q, lengths)
        for name in POINTS:
            assert np.allclose(a[name], b[name], atol=1e-14), name


def test_link_lengths_are_preserved():
    m = Model()
    pts = m.points(STATES)
    dist = lambda a, b: np.linalg.norm(pts[a] - pts[b], axis=-1)
    assert np.allclose(dist("stance_foot", "stance_knee"), 0.4)
    assert np.allclose(dist("stance_knee", "hip"), 0.4)
    assert np.allclose(dist("hip", "trunk_top"), 0.625)
    assert np.allclose(dist("hip", "swing_knee"), 0.4)
    assert np.allclose(dist("swing_knee", "swing_foot"), 0.4)


def test_casadi_points_and_coms_match_numpy():
    m = Model(Model().params.with_ratio(1.3))
    fn = symbolic_functions()
    for q in STATES[:20]:
        P = np.array(fn.points(q, m.p))
        expected = np.stack([m.points(q)[k] for k in POINTS], axis=1)
        assert np.allclose(P, expected, atol=1e-13)
        assert np.allclose(np.array(fn.coms(q, m.p)), m.coms(q).T, atol=1e-13)


def test_leg_swap_is_an_involution_that_swaps_legs():
    S = leg_swap_matrix()
    assert np.array_equal(S @ S, np.eye(5))
    for q in STATES[:20]:
        th, th_swapped = absolute_angles(q), absolute_angles(S @ q)
        assert np.allclose(th_swapped, th[::-1])


def test_leg_swap_mirrors_the_figure_about_the_swing_foot():
    m = Model()
    q = relative_angles([-0.3, -0.25, 0.05, 0.3, 0.2])
    pts, swapped = m.points(q), m.points(leg_swap_matrix() @ q)
    foot = pts["swing_foot"]
    # the old swing foot becomes the origin; hip and trunk stay where they were
    assert np.allclose(swapped["hip"], pts["hip"] - foot)
    assert np.allclose(swapped["trunk_top"], pts["trunk_top"] - foot)
    assert np.allclose(swapped["swing_foot"], pts["stance_foot"] - foot)


def test_flexion_signs():
    m = Model()
    # a bent stance knee the human way puts the knee ahead of the foot-hip line
    q = relative_angles([-0.2, 0.2, 0.0, 0.2, -0.4])
    pts = m.points(q)
    stance, swing = knee_flexion(q)
    assert stance > 0 and swing > 0
    assert pts["stance_knee"][0] > 0.5 * (pts["stance_foot"][0] + pts["hip"][0])
    assert pts["swing_knee"][0] > 0.5 * (pts["swing_foot"][0] + pts["hip"][0])
    # swing thigh forward of the trunk line: positive swing hip flexion
    assert hip_flexion(q)[1] == pytest.approx(0.2)
    assert hip_flexion(ca.DM(q))[1] == pytest.approx(0.2)
