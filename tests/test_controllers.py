"""The control-basis update: the fast 3x3 solve equals kappa * pinv(J) @ dphi."""

from __future__ import annotations

import numpy as np

from atglab.seeding import make_rng
from collect.controllers import control_basis_floats, control_basis_step


def test_the_update_is_the_pseudo_inverse_step() -> None:
    rng = make_rng(12)
    for _ in range(200):
        jacobian, dphi = rng.normal(size=(3, 3)), rng.normal(size=3)
        expected = 2.5 * np.linalg.pinv(jacobian) @ dphi
        assert np.allclose(control_basis_step(jacobian, dphi, 2.5), expected, rtol=1e-9, atol=1e-12)


def test_singular_and_non_square_jacobians_take_the_pseudo_inverse() -> None:
    singular = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    assert control_basis_step(singular, np.ones(3), 1.0).tolist() == [1.0, 1.0, 0.0]
    wide = np.array([[1.0, 0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    dphi = np.array([2.0, 1.0, 3.0])
    assert np.allclose(control_basis_step(wide, dphi, 1.0), np.linalg.pinv(wide) @ dphi)


def test_float_update_is_the_array_update_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    cases = [rng.normal(size=(3, 3)) for _ in range(200)]
    cases += [np.diag([1.0, 1.0, 0.0]), rng.normal(size=(2, 3))]  # singular, wide: pinv
    for jacobian in cases:
        dphi = rng.normal(size=jacobian.shape[0])
        floats = control_basis_floats(jacobian, dphi, 0.7)
        assert floats == control_basis_step(jacobian, dphi, 0.7).tolist()
