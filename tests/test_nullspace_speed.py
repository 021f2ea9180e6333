"""The null-space solver's shortcuts give the numbers of the formulas they stand for, bit for
bit (wbcf.linalg: damped_inverse, whitened_rows's negligible rows)."""

from __future__ import annotations

import numpy as np
import pytest

from wbcf.linalg import NEGLIGIBLE_ROW, damped_inverse, singular_damping, thin_svd, whitened_rows


@pytest.mark.parametrize("threshold", [0.0, 1e-3, 0.05, 0.3, 1.0, 10.0])
def test_damped_inverse_is_the_damped_formula_bit_for_bit(threshold: float) -> None:
    """σ / (σ² + μ²) with μ² of singular_damping, whether some σ is damped or none is."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        S = thin_svd(rng.standard_normal((6, 7)) * rng.uniform(1e-4, 3.0))[1]
        mu = rng.uniform(0.0, 1e-2)
        with np.errstate(divide="ignore"):  # σ / 0 = inf: μ² = 0 (threshold 0)
            expected = S / (S * S + singular_damping(S, threshold, mu))
        assert damped_inverse(S, threshold, mu).tobytes() == expected.tobytes()


def test_damped_inverse_at_the_threshold_and_below_it() -> None:
    """σ exactly at the threshold is not damped (μ² = 0: 1/σ); below, the gain is bounded."""
    S = np.array([2.0, 0.5])
    assert damped_inverse(S, 0.5, 1e-2).tolist() == [0.5, 2.0]
    gains = damped_inverse(np.array([2.0, 1e-9]), 0.5, 1e-2)
    assert gains[0] == 0.5
    assert gains[1] == pytest.approx(1e-9 / 1e-4, rel=1e-9)  # σ / μ², not 1 / σ = 1e9


def test_whitened_rows_zeroes_negligible_rows_only() -> None:
    """A row of rounding noise gets c = 0; the others √(w / D), each a row of norm √w."""
    rng = np.random.default_rng(4)
    L = np.linalg.cholesky(np.diag(rng.uniform(0.5, 2.0, 6)))
    Lit = np.linalg.inv(L).T
    J = rng.standard_normal((4, 6))
    J[2] = 1e-20 * rng.standard_normal(6)  # zero up to rounding
    w = np.array([1.0, 2.0, 3.0, 4.0])
    Jt, c, D = whitened_rows(J, w, Lit, float((Lit * Lit).sum(axis=1).max()))
    assert c[2] == 0.0 and not Jt[2].any()
    live = [0, 1, 3]
    assert np.allclose(np.linalg.norm(Jt[live], axis=1), np.sqrt(w[live]), rtol=1e-14)
    assert D[2] <= (NEGLIGIBLE_ROW**2) * D.max()


def test_whitened_rows_keeps_every_row_of_a_regular_level_and_an_empty_one() -> None:
    rng = np.random.default_rng(5)
    J, w, Lit = rng.standard_normal((3, 6)), np.ones(3), np.eye(6)
    Jt, c, D = whitened_rows(J, w, Lit, 1.0)
    assert (c > 0).all()
    assert c.tobytes() == np.sqrt(w / D).tobytes()
    Jt, c, D = whitened_rows(np.zeros((0, 6)), np.zeros(0), Lit, 1.0)
    assert Jt.shape == (0, 6) and c.shape == (0,) and D.shape == (0,)


def test_whitened_rows_with_a_nan_row_marks_no_row_negligible() -> None:
    """A NaN D makes the floor NaN (as max D did before the sort): no row is dropped, not
    even a zero one, and the NaN shows in c (the solver checks its terms' finiteness first)."""
    J = np.array([[1.0, 0.0], [np.nan, 0.0], [0.0, 0.0]])
    with np.errstate(divide="ignore", invalid="ignore"):
        c = whitened_rows(J, np.ones(3), np.eye(2), 1.0)[1]
    assert c[0] == 1.0 and np.isnan(c[1]) and np.isinf(c[2])
