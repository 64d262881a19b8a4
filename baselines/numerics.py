"""Numerical building blocks shared by the numpy reference and the numba kernels.

Everything here is written so that the same arithmetic, in the same order, runs in the
readable numpy reference (``networks.py``) and in the compiled kernels (``kernels/``):
float32 throughout, float32 constants, sums taken over the presynaptic index in increasing
order. This keeps the kernels within their tolerance contract of the reference (bit for
bit while ``kernels.common.FASTMATH`` is empty, as now).

Shape convention (stated once, used everywhere in ``timegen.baselines``): a weight matrix
of a population is shaped ``(population, post, pre)``; activities are ``(population, n)``.
The kernels store the same numbers with the population as the last, contiguous axis
(``(post, pre, population)``), which is only a memory layout.
"""

from __future__ import annotations

import numpy as np

DTYPE = np.float32
"""Floating point type of all network state (weights, traces, membranes)."""

TANH_CLAMP = np.float32(4.97)
_T0 = np.float32(135135.0)
_T1 = np.float32(17325.0)
_T2 = np.float32(378.0)
_T3 = np.float32(62370.0)
_T4 = np.float32(3150.0)
_T5 = np.float32(28.0)

TINY = np.float32(np.finfo(np.float32).tiny)
"""Smallest normal float32; magnitudes below it are flushed to zero."""


def fast_tanh(x: np.ndarray) -> np.ndarray:
    """Rational tanh ``x(135135 + 17325x² + 378x⁴ + x⁶) / (135135 + 62370x² + 3150x⁴ + 28x⁶)``.

    Lambert's continued fraction truncated at order 7, on ``x`` clamped to ``[-4.97, 4.97]``;
    the absolute error is below 1e-4 everywhere and the result stays inside ``(-1, 1)``.
    About 3x cheaper than libm's tanh. Used by both the reference and the kernels.
    """
    xc = np.minimum(np.maximum(x, -TANH_CLAMP), TANH_CLAMP)
    x2 = xc * xc
    num = xc * (_T0 + x2 * (_T1 + x2 * (_T2 + x2)))
    den = _T0 + x2 * (_T3 + x2 * (_T4 + x2 * _T5))
    return num / den


def flush_subnormal(x: np.ndarray) -> np.ndarray:
    """Flush values whose magnitude is below the smallest normal float32 to exactly zero.

    Decaying traces and membranes otherwise become subnormal floats, which are ~14x slower.
    """
    return np.where(np.abs(x) < TINY, np.float32(0.0), x)


def matvec(w: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``y_i = Σ_j W_ij x_j``: ``w (P, post, pre)``, ``x (P, pre)`` -> ``(P, post)``.

    The sum runs over ``j`` in increasing order (no BLAS reordering) so the kernels match it
    exactly.
    """
    acc = np.zeros(w.shape[:2], dtype=w.dtype)
    for j in range(w.shape[2]):
        acc = acc + w[:, :, j] * x[:, j, None]
    return acc


def matvec_t(w: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``u_j = Σ_i W_ij y_i`` (``Wᵀ y``): ``w (P, post, pre)``, ``y (P, post)`` -> ``(P, pre)``.

    Summed over ``i`` in increasing order, like :func:`matvec`.
    """
    acc = np.zeros((w.shape[0], w.shape[2]), dtype=w.dtype)
    for i in range(w.shape[1]):
        acc = acc + w[:, i, :] * y[:, i, None]
    return acc


def nonfinite_rows(a: np.ndarray) -> np.ndarray:
    """Per individual: does ``a`` (shaped ``(P, ...)``) hold any inf or NaN?"""
    return ~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
