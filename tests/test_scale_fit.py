"""Robust scale and shift (mmfusion.fuse.scale_fit.fit_robust) against its truths: the
affine map of clean data, the inliers' map under outliers, and scipy's own
``least_squares(loss="huber")`` on the same objective (an independent solver)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares

from mmfusion.fuse.scale_fit import MIN_SCALE, fit_ls, fit_robust


def _data(n=800, outliers=0.0, seed=0):
    """Net outputs x in [0.5, 4] and metric depth y = 1.7 x + 0.3 (1 % noise); a share
    ``outliers`` of the samples reads 40-70 % nearer (mmWave on a pane the net sees
    through)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0.5, 4.0, n)
    y = (1.7 * x + 0.3) * (1 + 0.01 * rng.standard_normal(n))
    bad = rng.uniform(size=n) < outliers
    y[bad] *= rng.uniform(0.3, 0.6, bad.sum())
    return x, y, rng.uniform(0.2, 1.0, n)


def _scipy_huber(x, y, w, huber_rel, near_weight, disparity=False):
    """The same objective minimised by scipy's trust-region least squares."""
    s0, t0 = fit_ls(x, y, w)
    sw = np.sqrt(w) / y
    sign = -1.0 if disparity else 1.0

    def resid(p):
        r = (p[0] * x + p[1] - y) * sw
        return np.where(sign * r > 0, near_weight * r, r)

    res = least_squares(resid, x0=[max(s0, 10 * MIN_SCALE), t0], loss="huber", f_scale=huber_rel,
                        x_scale="jac", bounds=([MIN_SCALE, -np.inf], [np.inf, np.inf]),
                        ftol=1e-14, xtol=1e-14, gtol=1e-14)
    return res.x


def test_clean_data_gives_its_affine_map():
    x, y, w = _data()
    s, t = fit_robust(x, y, w)
    assert abs(s - 1.7) < 0.01 and abs(t - 0.3) < 0.02


def test_a_fifth_of_near_outliers_hardly_pulls_the_fit():
    """20 % of the samples 40-70 % nearer: the robust map stays within 2 % of the truth
    at x = 1 and 4 (a Huber loss still gives outliers a bounded pull), where least
    squares is off by more than 10 %."""
    x, y, w = _data(outliers=0.2)
    s, t = fit_robust(x, y, w, 0.05, 0.3)
    sl, tl = fit_ls(x, y, w)
    for xq in (1.0, 4.0):
        truth = 1.7 * xq + 0.3
        assert abs(s * xq + t - truth) < 0.02 * truth
        assert abs(sl * xq + tl - truth) > 0.10 * truth


@pytest.mark.parametrize("near_weight, disparity, outliers", [
    (1.0, False, 0.0), (0.3, False, 0.3), (0.3, True, 0.3), (1.0, False, 0.5)])
def test_the_minimum_is_the_one_scipy_least_squares_finds(near_weight, disparity, outliers):
    """Same (s, t) as scipy's least_squares on the same Huber objective: within 1e-5
    relative in s and 1e-4 m of the map over the data's range."""
    x, y, w = _data(outliers=outliers, seed=2)
    if disparity:
        x, y = 1.0 / (1.7 * x + 0.3) * 2.0 + 0.05, 1.0 / y
    s, t = fit_robust(x, y, w, 0.05, near_weight, disparity)
    s2, t2 = _scipy_huber(x, y, w, 0.05, near_weight, disparity)
    assert abs(s - s2) <= 1e-5 * abs(s2)
    xs = np.array([x.min(), x.max()])
    assert np.max(np.abs((s * xs + t) - (s2 * xs + t2))) < 1e-4


def test_a_fit_that_would_flip_the_scale_is_held_at_the_least_scale():
    """Depth falling as the net's output grows (a plane of constant depth fitted to a
    pane's returns would tilt either way): s stays at MIN_SCALE, t fits the rest."""
    rng = np.random.default_rng(4)
    x = rng.uniform(1.0, 3.0, 300)
    y = 5.0 - 0.8 * x
    s, t = fit_robust(x, y, np.ones(300))
    assert s == pytest.approx(MIN_SCALE, abs=1e-9)
    s2, t2 = _scipy_huber(x, y, np.ones(300), 0.05, 1.0)
    assert abs(t - t2) < 1e-4


@pytest.mark.parametrize("near_weight, outliers", [(1.0, 0.0), (0.3, 0.3)])
def test_scale_only_fit_is_the_minimum_of_its_loss(near_weight, outliers):
    """shift=False: t = 0 and s minimises the same Huber loss with t = 0, as scipy's
    bounded scalar search finds it (within 1e-6 relative); on clean data y = 1.4 x it
    is 1.4."""
    from scipy.optimize import minimize_scalar

    x, y, w = _data(outliers=outliers, seed=7)
    y = 1.4 * x * (1 + 0.01 * np.random.default_rng(1).standard_normal(x.size)) if outliers == 0 else y
    s, t = fit_robust(x, y, w, 0.05, near_weight, shift=False)
    assert t == 0.0
    sw = np.sqrt(w) / y

    def loss(sc):
        e = sc * x - y
        r = np.where(e > 0, near_weight, 1.0) * sw * e
        return np.sum(np.where(np.abs(r) <= 0.05, 0.5 * r * r, 0.05 * np.abs(r) - 0.5 * 0.05 ** 2))

    ref = minimize_scalar(loss, bounds=(0.1, 10.0), method="bounded", options={"xatol": 1e-10}).x
    assert abs(s - ref) <= 1e-6 * ref
    if outliers == 0:
        assert abs(s - 1.4) < 0.005
