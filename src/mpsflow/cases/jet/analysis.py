"""Plane-jet analysis on mean-velocity profiles: centreline velocity, half-width, spreading,
potential core, self-similar profile, flapping spectrum (MODEL.md section 5).

Conventions: ``b0`` is the nozzle HALF-width (the slot is ``B = 2 b0`` wide), ``x`` is
measured from the nozzle exit, ``y`` across the jet.  A mean profile ``u(y)`` (m/s) is given
on bin centres ``y`` (m).

- centreline velocity ``u_m`` and axis ``y_c``: the maximum of the profile, refined by the
  parabola through ``ln u`` at the three bins around it (exact for a Gaussian);
- half-width ``b_half``: the distance from ``y_c`` at which ``u = u_m/2`` on each side, with
  ``ln u`` interpolated linearly in ``(y - y_c)^2`` between the two bins that bracket it
  (again exact for a Gaussian), averaged over both sides;
- self-similar profile ``u/u_m = exp(-ln 2 (y/b_half)^2)`` (Rajaratnam 1976);
- far-field decay ``u_m/U0 = 3.5/sqrt(x/b0)`` (``= 2.47/sqrt(x/B)``);
- spreading rate ``d b_half/dx`` from a least-squares line over a range of ``x/b0``.
"""

from __future__ import annotations

import numpy as np

LN2 = float(np.log(2.0))
DECAY_CONSTANT = 3.5  # u_m/U0 = 3.5/sqrt(x/b0), Rajaratnam's 2.47/sqrt(x/B) with B = 2 b0


def gaussian_profile(y, u_m: float, y_c: float, b_half: float) -> np.ndarray:
    """``u_m exp(-ln2 ((y - y_c)/b_half)^2)``: the self-similar plane-jet profile (m/s)."""
    eta = (np.asarray(y, float) - y_c) / b_half
    return u_m * np.exp(-LN2 * eta * eta)


def centreline_decay(x_over_b0, constant: float = DECAY_CONSTANT) -> np.ndarray:
    """Far-field law ``u_m/U0 = constant/sqrt(x/b0)`` (dimensionless)."""
    return constant / np.sqrt(np.asarray(x_over_b0, float))


def profile_peak(y, u) -> tuple[float, float]:
    """``(u_m, y_c)``: the maximum of the profile ``u(y)`` and where it lies.

    The largest finite bin (the middle one of a flat top) and its two neighbours give a
    parabola in ``ln u`` (all three positive and the parabola concave) or else in ``u``;
    its vertex is the peak, kept within half a bin of the largest bin.  ``(nan, nan)`` for
    an all-NaN profile.
    """
    y = np.asarray(y, float)
    u = np.asarray(u, float)
    ok = np.isfinite(u)
    if not ok.any():
        return float("nan"), float("nan")
    vals = np.where(ok, u, -np.inf)
    ties = np.nonzero(vals == vals.max())[0]
    i = int(ties[len(ties) // 2])  # the middle of a flat top
    if i == 0 or i == len(u) - 1 or not (ok[i - 1] and ok[i + 1]):
        return float(u[i]), float(y[i])
    h = y[i + 1] - y[i]
    triple = u[i - 1 : i + 2]
    f = np.log(triple) if np.all(triple > 0) else triple
    curv = f[0] - 2 * f[1] + f[2]
    if curv >= 0:
        return float(u[i]), float(y[i])
    s = float(np.clip(0.5 * (f[0] - f[2]) / curv, -0.5, 0.5))
    peak = f[1] + 0.5 * (f[2] - f[0]) * s + 0.5 * curv * s * s
    u_m = float(np.exp(peak)) if np.all(triple > 0) else float(peak)
    return u_m, float(y[i] + s * h)


def _crossing(y, u, y_c: float, level: float, i0: int, step: int) -> float:
    """Distance from ``y_c`` where ``u`` first falls to ``level`` walking from bin ``i0``
    in direction ``step``; nan when it never does."""
    n = len(u)
    i = i0
    while 0 <= i + step < n:
        a, b = u[i], u[i + step]
        if not (np.isfinite(a) and np.isfinite(b)):
            return float("nan")
        if a >= level > b or a > level >= b:
            sa, sb = (y[i] - y_c) ** 2, (y[i + step] - y_c) ** 2
            if a > 0 and b > 0:
                fa, fb, fl = np.log(a), np.log(b), np.log(level)
            else:
                fa, fb, fl = a, b, level
            s = sa + (fl - fa) * (sb - sa) / (fb - fa)
            return float(np.sqrt(max(s, 0.0)))
        i += step
    return float("nan")


def half_width(y, u, u_m: float | None = None, y_c: float | None = None
               ) -> tuple[float, float, float]:
    """``(b_half, lower, upper)``: half-velocity distances from the axis (m).

    ``lower``/``upper`` are measured below/above ``y_c``; ``b_half`` is their mean (or the
    one that exists).  ``u_m``, ``y_c`` default to :func:`profile_peak`.
    """
    y = np.asarray(y, float)
    u = np.asarray(u, float)
    if u_m is None or y_c is None:
        u_m, y_c = profile_peak(y, u)
    if not np.isfinite(u_m) or u_m <= 0:
        return float("nan"), float("nan"), float("nan")
    level = 0.5 * u_m
    below = np.nonzero(y <= y_c)[0]
    above = np.nonzero(y >= y_c)[0]
    lower = _crossing(y, u, y_c, level, int(below[-1]), -1) if below.size else float("nan")
    upper = _crossing(y, u, y_c, level, int(above[0]), +1) if above.size else float("nan")
    sides = [s for s in (lower, upper) if np.isfinite(s)]
    b = float(np.mean(sides)) if sides else float("nan")
    return b, lower, upper


def centreline(x, y, u_grid) -> dict[str, np.ndarray]:
    """Peak and half-width of every column of a mean-velocity grid.

    ``u_grid`` has shape ``(len(x), len(y))`` (m/s, NaN where empty).  Returns arrays
    ``x``, ``u_m``, ``y_c``, ``b_half``, ``b_lower``, ``b_upper`` (SI).
    """
    out = {k: np.full(len(x), np.nan) for k in ("u_m", "y_c", "b_half", "b_lower", "b_upper")}
    for i in range(len(x)):
        u_m, y_c = profile_peak(y, u_grid[i])
        out["u_m"][i], out["y_c"][i] = u_m, y_c
        b, lo, hi = half_width(y, u_grid[i], u_m, y_c)
        out["b_half"][i], out["b_lower"][i], out["b_upper"][i] = b, lo, hi
    out["x"] = np.asarray(x, float)
    return out


def growth_rate(x, b_half, x_range) -> tuple[float, float]:
    """``(slope, intercept)`` of the least-squares line ``b_half = slope x + intercept``
    over ``x_range[0] <= x <= x_range[1]`` (finite points only; nan if fewer than 2)."""
    x = np.asarray(x, float)
    b = np.asarray(b_half, float)
    sel = (x >= x_range[0]) & (x <= x_range[1]) & np.isfinite(b)
    if np.count_nonzero(sel) < 2:
        return float("nan"), float("nan")
    slope, intercept = np.polyfit(x[sel], b[sel], 1)
    return float(slope), float(intercept)


def potential_core_end(x, u_m_over_U0, threshold: float = 0.98) -> float:
    """Where ``u_m/U0`` falls below ``threshold`` for good: linear interpolation between the
    last column at or above the threshold and the next one; nan when no column reaches the
    threshold or the last one is still above it."""
    x = np.asarray(x, float)
    r = np.asarray(u_m_over_U0, float)
    above = np.nonzero(r >= threshold)[0]
    if above.size == 0 or above[-1] == len(r) - 1:
        return float("nan")
    i = int(above[-1])
    return float(x[i] + (threshold - r[i]) * (x[i + 1] - x[i]) / (r[i + 1] - r[i]))


def value_at(x, f, x0: float) -> float:
    """``f`` linearly interpolated at ``x0`` (nan outside ``x`` or next to NaN)."""
    x = np.asarray(x, float)
    f = np.asarray(f, float)
    if x0 < x[0] or x0 > x[-1]:
        return float("nan")
    return float(np.interp(x0, x, f))


def spectrum(t, v, t_start: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(f (Hz), PSD (units^2/Hz))`` of the signal ``v(t)`` after ``t_start``.

    The samples (possibly unevenly spaced) are interpolated onto an even grid at their mean
    spacing, the mean removed, a Hann window applied; one-sided periodogram.
    """
    t = np.asarray(t, float)
    v = np.asarray(v, float)
    sel = (t >= t_start) & np.isfinite(v)
    t, v = t[sel], v[sel]
    if t.size < 8:
        return np.zeros(0), np.zeros(0)
    dt = (t[-1] - t[0]) / (t.size - 1)
    grid = t[0] + dt * np.arange(t.size)
    s = np.interp(grid, t, v)
    s = s - s.mean()
    w = np.hanning(s.size)
    f = np.fft.rfftfreq(s.size, dt)
    psd = 2.0 * dt * np.abs(np.fft.rfft(s * w)) ** 2 / (w * w).sum()
    return f, psd


def dominant_frequency(f, psd) -> float:
    """Frequency (Hz) of the largest PSD value above zero frequency; nan if none."""
    f = np.asarray(f)
    if f.size < 2:
        return float("nan")
    return float(f[1 + int(np.argmax(psd[1:]))])
