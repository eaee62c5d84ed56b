"""Smooth scalar curves the motion designs are built from (all vectorised over time).

Point-to-point movements use the minimum-jerk profile (Flash & Hogan 1985), which people follow
when they reach or step: zero velocity and acceleration at both ends, so chained pieces are C2.
Bumps are C2 too. Times in seconds, angles in radians, lengths in metres.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d


def minjerk(u: np.ndarray) -> np.ndarray:
    """Minimum-jerk ease 0 -> 1 of ``u`` (clipped to [0, 1])."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u * u)


def bump(u: np.ndarray) -> np.ndarray:
    """C2 bump ``64 u^3 (1-u)^3``: 0 outside [0, 1], 1 at u = 0.5."""
    u = np.clip(u, 0.0, 1.0)
    return 64.0 * (u * (1.0 - u)) ** 3


def window(s: np.ndarray, start: float, stop: float) -> np.ndarray:
    """:func:`bump` stretched over ``[start, stop]`` of ``s``."""
    return bump((np.asarray(s) - start) / (stop - start))


def skewed_window(s: np.ndarray, start: float | np.ndarray, stop: float | np.ndarray,
                  peak: float | np.ndarray) -> np.ndarray:
    """A :func:`window` over ``[start, stop]`` whose maximum (1) is at ``peak`` instead of the
    middle (a power warp of the coordinate; keep ``peak`` within 30-80% of the interval)."""
    u = np.clip((np.asarray(s) - start) / (np.asarray(stop) - start), 0.0, 1.0)
    rel = np.clip((np.asarray(peak) - start) / (np.asarray(stop) - start), 0.2, 0.8)
    return bump(u ** (np.log(0.5) / np.log(rel)))


def ramp(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Minimum-jerk ease from 0 at ``t0`` to 1 at ``t1``."""
    return minjerk((np.asarray(t) - t0) / max(t1 - t0, 1e-9))


def envelope(t: np.ndarray, start: float, stop: float, ease_s: float) -> np.ndarray:
    """1 on ``[start + ease_s, stop - ease_s]``, easing to 0 at ``start`` and ``stop`` (C2)."""
    ease_s = max(min(ease_s, 0.5 * (stop - start)), 1e-3)
    return ramp(t, start, start + ease_s) * (1.0 - ramp(t, stop - ease_s, stop))


def keyframes(t: np.ndarray, key_t: np.ndarray, key_v: np.ndarray) -> np.ndarray:
    """Minimum-jerk moves between keyframes: (T,) times, (K,) key times, (K, ...) key values -> (T, ...).

    The value rests at each key (zero velocity), like a person moving from pose to pose; it holds
    the first and last key outside their range.
    """
    key_t = np.asarray(key_t, dtype=np.float64)
    key_v = np.asarray(key_v, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if key_t.size == 1:
        return np.broadcast_to(key_v[0], t.shape + key_v.shape[1:]).copy()
    i = np.clip(np.searchsorted(key_t, t, side="right") - 1, 0, key_t.size - 2)
    u = minjerk((t - key_t[i]) / np.maximum(key_t[i + 1] - key_t[i], 1e-9))
    u = u.reshape(u.shape + (1,) * (key_v.ndim - 1))
    return key_v[i] + (key_v[i + 1] - key_v[i]) * u


def smooth_noise(t: np.ndarray, rng: np.random.Generator, channels: int,
                 band_hz: tuple[float, float] = (0.08, 0.6), terms: int = 4) -> np.ndarray:
    """Band-limited noise (T,) -> (T, channels) with unit RMS: a few random sinusoids per channel.

    Sums of sinusoids are smooth at every derivative and independent of the frame rate, so the
    same seed gives the same continuous motion sampled at any fps.
    """
    freq = rng.uniform(*band_hz, size=(terms, channels))
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(terms, channels))
    amp = rng.normal(size=(terms, channels))
    amp *= np.sqrt(2.0 / np.maximum(np.sum(amp * amp, axis=0, keepdims=True), 1e-12))
    return np.einsum("kc,tkc->tc", amp, np.sin(2.0 * np.pi * freq * t[:, None, None] + phase))


def gaussian_smooth(x: np.ndarray, sigma_s: float, fps: float) -> np.ndarray:
    """Zero-phase Gaussian smoothing along axis 0 with standard deviation ``sigma_s`` seconds.

    Ends are padded with the end values, so a signal that is constant near an end stays exact.
    """
    sigma = sigma_s * fps
    if sigma < 1e-3:
        return np.array(x, dtype=np.float64)
    return gaussian_filter1d(np.asarray(x, dtype=np.float64), sigma, axis=0, mode="nearest", truncate=3.0)


def smooth_upper_bound(x: np.ndarray, sigma_s: float, fps: float) -> np.ndarray:
    """A smooth curve >= ``x`` (T,) everywhere: a running max over the kernel's reach, then Gaussian.

    Each output sample averages values that are all >= the input at that sample, so the bound
    holds exactly; away from peaks the output equals ``x`` when ``x`` is locally constant.
    """
    sigma = sigma_s * fps
    if sigma < 1e-3:
        return np.array(x, dtype=np.float64)
    radius = int(np.ceil(2.0 * sigma))
    dilated = maximum_filter1d(np.asarray(x, dtype=np.float64), size=2 * radius + 1, mode="nearest")
    return gaussian_filter1d(dilated, sigma, mode="nearest", truncate=radius / sigma)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def smooth_abs(x: np.ndarray, eps: float) -> np.ndarray:
    """``sqrt(x^2 + eps^2) - eps``: |x| rounded at 0 (exactly 0 there), never above |x|."""
    return np.sqrt(np.asarray(x) ** 2 + eps * eps) - eps
