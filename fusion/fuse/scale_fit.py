"""Scale and shift of a depth net's output to metric mmWave depth samples.

A net's output x relates to metric depth d through an unknown affine map in its own
domain: d = s x + t for metric and relative-depth nets, 1/d = s x + t for
relative-disparity nets (the affine-invariant output of MiDaS / Depth Anything).
:func:`fit_ls` is the ordinary least-squares fit (the "global alignment" baseline of
depth-completion papers); :func:`fit_robust` minimises the Huber loss of the relative
residuals (s x + t - y) / y by a projected Newton method, so that
samples where the two sensors see different surfaces (glass, edges) do not pull the fit.
"""

from __future__ import annotations

import numpy as np

from mmfusion.errors import InputError
from mmfusion.fusion_types import NET_KINDS

HUBER_REL = 0.05
"""Relative residual [1] where the Huber loss turns from quadratic to linear."""


MIN_SCALE = 1e-3
"""Lower bound of the robust fit's scale: depth (or disparity) grows with the net's output,
so a fit that would flip it (s <= 0, a plane of constant depth fitted to a pane's returns)
is held at a small positive scale."""


def check_kind(kind: str) -> str:
    if kind not in NET_KINDS:
        raise InputError("depth_net.kind", f"must be one of {NET_KINDS}, got {kind!r}")
    return kind


def target(depth_m: np.ndarray, kind: str) -> np.ndarray:
    """Metric depth [m] mapped into the net's domain: depth, or disparity 1/d [1/m]."""
    d = np.asarray(depth_m, dtype=np.float64)
    if check_kind(kind) == "relative-disparity":
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(d > 0, 1.0 / d, np.nan)
    return d


def to_depth(value: np.ndarray, kind: str) -> np.ndarray:
    """Values in the net's (aligned) domain back to metric depth [m]; NaN where <= 0
    (float32 stays float32)."""
    v = np.asarray(value)
    if not np.issubdtype(v.dtype, np.floating):
        v = v.astype(np.float64)
    nan = v.dtype.type(np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        if check_kind(kind) == "relative-disparity":
            return np.where(v > 0, v.dtype.type(1) / v, nan)
        return np.where(v > 0, v, nan)


def _usable(x, y, w):
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    w = np.ones_like(y) if w is None else np.asarray(w, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(w) & (w > 0) & (y > 0)
    return x[ok], y[ok], w[ok]


def fit_ls(x, y, w=None) -> tuple[float, float]:
    """(s, t) minimising sum w (s x + t - y)^2; (1, 0) with fewer than 2 usable samples,
    (mean(y)/mean(x), 0) when x is constant."""
    x, y, w = _usable(x, y, w)
    if x.size < 2:
        return 1.0, 0.0
    a = np.stack([x, np.ones_like(x)], axis=1) * np.sqrt(w)[:, None]
    sol, _, rank, _ = np.linalg.lstsq(a, y * np.sqrt(w), rcond=None)
    if rank < 2:
        mx = float(np.average(x, weights=w))
        return (float(np.average(y, weights=w)) / mx if mx else 1.0), 0.0
    return float(sol[0]), float(sol[1])


def fit_robust(x, y, w=None, huber_rel: float = HUBER_REL, near_weight: float = 1.0,
               disparity: bool = False, shift: bool = True) -> tuple[float, float]:
    """(s, t) minimising sum Huber(sqrt(w) b (s x + t - y) / y), the Huber loss of scale
    ``huber_rel`` (quadratic within it, linear beyond), with s >= :data:`MIN_SCALE`,
    started from the least-squares fit.

    b = ``near_weight`` where the sample is nearer than the aligned net (s x + t > y in
    depth) and 1 elsewhere: a net that sees through glass is farther than mmWave there,
    never nearer, so such residuals are the likelier outliers. (In disparity the sign
    flips; the caller passes y and x in the net's domain and b applies to depth-nearer.)

    The loss is convex and piecewise quadratic in (s, t), so a projected Newton method
    with a backtracking line search (:func:`_newton_huber`) reaches its minimum in a few
    steps, the one scipy's ``least_squares(loss="huber")`` finds
    (tests/test_scale_fit.py), in a tenth of the time of scipy's quasi-Newton
    ``minimize``.

    With ``shift`` False, t = 0 and s alone is fitted (started from the weighted mean
    ratio): the fit for a metric net's own scale."""
    x, y, w = _usable(x, y, w)
    if shift:
        s0, t0 = fit_ls(x, y, w)
        if x.size < 3 or np.ptp(x) == 0:
            return s0, t0
        start = np.array([max(s0, MIN_SCALE * 10.0), t0])
    else:
        if not np.any(x > 0):
            return 1.0, 0.0
        start = np.array([max(float(np.sum(w * y) / np.sum(w * x)), MIN_SCALE), 0.0])
    return _newton_huber(x, y, np.sqrt(w) / y, float(huber_rel), float(near_weight),
                         -1.0 if disparity else 1.0, start, shift=shift)


def _newton_huber(x, y, sw, d, near_weight, sign, p, max_steps: int = 100, shift: bool = True):
    """Minimise sum Huber_d(c (s x + t - y)), c = ``sw`` x (``near_weight`` where
    ``sign`` x residual > 0, else 1), over s >= MIN_SCALE from ``p`` = (s, t) (t held
    where it starts unless ``shift``).

    Newton steps on the quadratic pieces (the Hessian sums c^2 [x 1][x 1]^T over the
    residuals within d; the linear pieces add none), s held at its bound while the
    gradient pushes it below, each step halved until the loss falls (Armijo). The
    minimum of a convex piecewise quadratic is reached once the pieces stop changing."""
    def parts(q):
        e = q[0] * x + q[1] - y
        c = np.where(sign * e > 0, near_weight * sw, sw)
        r = c * e
        quad = np.abs(r) <= d
        cost = 0.5 * np.sum(np.where(quad, r * r, 2.0 * d * np.abs(r) - d * d))
        return cost, c, r, quad

    p = np.asarray(p, dtype=np.float64)
    cost, c, r, quad = parts(p)
    for _ in range(max_steps):
        gi = np.where(quad, r, d * np.sign(r)) * c  # d cost / d residual
        g0, g1 = float(gi @ x), float(gi.sum())
        hq = np.where(quad, c * c, 0.0)
        h00, h01, h11 = float(hq @ (x * x)), float(hq @ x), float(hq.sum())
        det = h00 * h11 - h01 * h01
        if not shift:  # s alone
            if p[0] <= MIN_SCALE and g0 > 0:
                break
            step = np.array([-g0 / h00 if h00 > 0 else -np.sign(g0) * d * max(p[0], MIN_SCALE), 0.0])
        elif p[0] <= MIN_SCALE and g0 > 0:  # s held at its bound: t alone
            step = np.array([0.0, -g1 / h11 if h11 > 0 else -g1 * d / max(abs(g1), 1e-300)])
        elif det > 1e-12 * (h00 + h11) ** 2:
            step = np.array([(h01 * g1 - h11 * g0) / det, (h01 * g0 - h00 * g1) / det])
        else:  # no residual within d (or one x): a gradient step of a sensible size
            step = -np.array([g0, g1]) * (d / max(np.hypot(g0, g1), 1e-300))
        g = np.array([g0, g1])
        slope = float(g @ step)
        if slope >= 0:
            break
        alpha = 1.0
        while True:
            q = p + alpha * step
            q[0] = max(q[0], MIN_SCALE)
            new = parts(q)
            if new[0] <= cost + 1e-4 * alpha * slope or alpha < 1e-12:
                break
            alpha *= 0.5
        done = np.all(np.abs(q - p) <= 1e-13 * (1.0 + np.abs(p)))
        p = q
        if new[0] >= cost and done:
            break
        cost, c, r, quad = new
        if done:
            break
    return float(p[0]), float(p[1])
