"""Figures of the jet report (see :mod:`mpsflow.cases.jet.report`): matplotlib, Agg backend, PNG.

Every function takes plain arrays and dicts (read from the run's files) and a path.
Lengths on axes are in cm or in units of ``b0``; velocities in units of ``U0``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

TANK_COLOUR = "#7fb3d5"  # fluid that started in the tank (tag 0)
PIPE_COLOUR = "#d35400"  # fluid that started in the pipe (tag 1)
WALL_COLOUR = "0.55"


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _marker_size(ax, fig, d0: float) -> float:
    """Scatter size (points^2) of a disc about ``0.9 d0`` across in data units."""
    fig.canvas.draw()
    bbox = ax.get_window_extent()
    x0, x1 = ax.get_xlim()
    points_per_unit = bbox.width / abs(x1 - x0) * 72.0 / fig.dpi
    return float((0.9 * d0 * points_per_unit) ** 2)


def binned_vectors(pos, vel, cell: float, lo, hi):
    """Mean velocity of the particles in square cells of side ``cell`` (m): ``(X, Y, U, V)``
    at the centres of the non-empty cells."""
    i = np.floor((pos[:, 0] - lo[0]) / cell).astype(int)
    j = np.floor((pos[:, 1] - lo[1]) / cell).astype(int)
    nx = int(np.ceil((hi[0] - lo[0]) / cell))
    ny = int(np.ceil((hi[1] - lo[1]) / cell))
    ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
    key = i[ok] * ny + j[ok]
    n = np.bincount(key, minlength=nx * ny)
    su = np.bincount(key, weights=vel[ok, 0], minlength=nx * ny)
    sv = np.bincount(key, weights=vel[ok, 1], minlength=nx * ny)
    has = n > 0
    idx = np.nonzero(has)[0]
    X = lo[0] + (idx // ny + 0.5) * cell
    Y = lo[1] + (idx % ny + 0.5) * cell
    return X, Y, su[has] / n[has], sv[has] / n[has]


def draw_particles(ax, fig, frame: dict, view, d0: float, U0: float, vectors: bool = True):
    """Fluid by origin (tank/pipe), walls grey, cell-mean velocity vectors; lengths in cm."""
    pts, kind, tag = frame["points"], frame["kind"], frame["tag"]
    lo, hi = view
    ax.set_xlim(100 * lo[0], 100 * hi[0])
    ax.set_ylim(100 * lo[1], 100 * hi[1])
    ax.set_aspect("equal")
    size = _marker_size(ax, fig, 100 * d0)
    fluid = kind == 0
    for mask, colour in ((kind != 0, WALL_COLOUR), (fluid & (tag == 0), TANK_COLOUR),
                         (fluid & (tag == 1), PIPE_COLOUR)):
        ax.scatter(100 * pts[mask, 0], 100 * pts[mask, 1], s=size, c=colour, linewidths=0,
                   rasterized=True)
    if vectors:
        cell = 4 * d0
        X, Y, U, V = binned_vectors(pts[fluid], frame["velocity"][fluid], cell, lo, hi)
        keep = np.hypot(U, V) > 0.02 * U0
        q = ax.quiver(100 * X[keep], 100 * Y[keep], U[keep] / U0, V[keep] / U0,
                      angles="xy", scale_units="xy", scale=1.0 / (100 * cell), width=0.0018,
                      color="k")
        return q
    return None


def snapshots(path: Path, frames: list[tuple[float, dict]], view, d0: float, U0: float,
              dpi: int = 110) -> None:
    """Paper Fig. 2: particles by origin and velocity vectors at the chosen times."""
    plt = _plt()
    n = len(frames)
    width = 100 * (view[1][0] - view[0][0])
    height = 100 * (view[1][1] - view[0][1])
    fig, axes = plt.subplots(n, 1, figsize=(7.5, 0.3 + n * 7.5 * height / width * 1.05),
                             squeeze=False, constrained_layout=True)
    q = None
    for ax, (t, frame) in zip(axes[:, 0], frames, strict=True):
        q = draw_particles(ax, fig, frame, view, d0, U0) or q
        ax.set_title(f"t = {t:g} s", fontsize=9, loc="left")
        ax.set_ylabel("y (cm)")
        ax.tick_params(labelsize=8)
    axes[-1, 0].set_xlabel("x (cm), from the nozzle exit")
    if q is not None:
        axes[0, 0].quiverkey(q, 0.86, 1.04, 1.0, f"U0 = {100 * U0:g} cm/s", labelpos="E",
                             fontproperties={"size": 8})
    handles = [plt.Line2D([], [], ls="", marker="o", color=c, label=lab)
               for c, lab in ((PIPE_COLOUR, "fluid from the pipe"),
                              (TANK_COLOUR, "fluid from the tank"), (WALL_COLOUR, "walls"))]
    axes[-1, 0].legend(handles=handles, loc="lower right", fontsize=7, framealpha=0.9)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    _palette(path)


def _palette(path: Path, colours: int = 64) -> None:
    """Rewrite a PNG with an adaptive palette (a few flat colours: 2-3 times smaller)."""
    from PIL import Image

    with Image.open(path) as im:
        small = im.convert("RGB").quantize(colors=colours)
    small.save(path, optimize=True)


def station_profiles(path: Path, profiles: dict, numbers: dict, quantity: str, label: str,
                     gaussian: bool, ylim: float, dpi: int = 110) -> None:
    """One panel per station: ``quantity`` against ``y/b0`` (from the nozzle axis)."""
    plt = _plt()
    stations = sorted(profiles)
    fig, axes = plt.subplots(1, len(stations), figsize=(2.0 * len(stations) + 0.6, 3.8),
                             sharey=True, constrained_layout=True, squeeze=False)
    for ax, s in zip(axes[0], stations, strict=True):
        prof = profiles[s]
        num = numbers.get(f"{s:g}", {})
        ax.plot(prof[quantity], prof["y_over_b0"], "o", ms=2.5, color="C0", label="MPS-SPS")
        if gaussian and num.get("u_m_U0") and num.get("b_half_over_b0"):
            eta = np.linspace(-ylim, ylim, 400)
            yc = num["y_c_over_b0"]
            g = num["u_m_U0"] * np.exp(-np.log(2.0) * ((eta - yc) / num["b_half_over_b0"]) ** 2)
            ax.plot(g, eta, "-", color="C3", lw=1.2, label="Gaussian, measured u_m, b_1/2")
        ax.axvline(0.0, color="0.7", lw=0.6)
        ax.set_title(f"x/b0 = {s:g}", fontsize=9)
        ax.set_xlabel(label, fontsize=8)
        ax.tick_params(labelsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylim(-ylim, ylim)
    axes[0, 0].set_ylabel("y/b0 (from the nozzle axis)")
    axes[0, 0].legend(fontsize=6.5, loc="lower left")
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def centreline(path: Path, line: dict, ahmed: np.ndarray, fit: dict, band=(0.10, 0.12),
               fit_range=(10.0, 20.0), dpi: int = 110) -> None:
    """Centreline decay with ``3.5/sqrt(x/b0)`` and Ahmed's data; half-width growth."""
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(9.0, 3.6), constrained_layout=True)
    x = line["x_over_b0"]
    a.plot(x, line["u_m_U0"], "o", ms=2.5, label="MPS-SPS, t-averaged")
    xs = np.linspace(4.0, max(30.0, float(np.nanmax(x))), 200)
    a.plot(xs, np.minimum(3.5 / np.sqrt(xs), 1.2), "k--", lw=1, label="3.5/sqrt(x/b0)")
    a.plot(2 * ahmed[:, 0], ahmed[:, 1], "s", mfc="none", color="C2", ms=5,
           label="Ahmed et al., AR 19 jet (x/b0 = 2 x/h)")
    a.set_xlabel("x/b0")
    a.set_ylabel("u_m/U0")
    a.set_ylim(0, 1.25)
    a.set_xlim(0, max(30.0, float(np.nanmax(x))))
    a.grid(alpha=0.3)
    a.legend(fontsize=7)
    b.plot(x, line["b_half_over_b0"], "o", ms=2.5, label="MPS-SPS")
    slope, origin = fit.get("growth_rate"), fit.get("virtual_origin_x_over_b0")
    if slope is not None and origin is not None:
        xf = np.linspace(fit_range[0], fit_range[1], 20)
        b.plot(xf, slope * (xf - origin), "C3-", lw=1.5, label=f"fit: d b_1/2/dx = {slope:.3f}")
        mid = 0.5 * (fit_range[0] + fit_range[1])
        bm = slope * (mid - origin)
        xl = np.linspace(0, max(25.0, float(np.nanmax(x))), 50)
        b.fill_between(xl, bm + band[0] * (xl - mid), bm + band[1] * (xl - mid), color="0.8",
                       alpha=0.6, label=f"slope {band[0]:.2f}-{band[1]:.2f} (plane jets)")
    b.set_xlabel("x/b0")
    b.set_ylabel("b_1/2 / b0")
    b.set_ylim(0, None)
    b.grid(alpha=0.3)
    b.legend(fontsize=7)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def flapping(path: Path, probes: dict, spectra: dict, U0: float, dpi: int = 110) -> None:
    """Transverse velocity on the axis against time, and its spectrum."""
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(9.0, 3.4), constrained_layout=True)
    t = probes["time_s"]
    f_max = 3.0
    for i, (name, (f, psd, st)) in enumerate(spectra.items()):
        if st and f.size:
            f_max = min(float(f[-1]), max(f_max, 2.0 * st["frequency_Hz"]))
        a.plot(t, probes[name] / U0, lw=0.7, color=f"C{i}", label=name)
        if f.size:
            b.semilogy(f[1:], psd[1:] / U0**2, lw=0.9, color=f"C{i}",
                       label=f"{name}: peak {st['frequency_Hz']:.2f} Hz" if st else name)
    a.set_xlabel("t (s)")
    a.set_ylabel("v/U0 on the nozzle axis")
    a.grid(alpha=0.3)
    a.legend(fontsize=7)
    b.set_xlabel("f (Hz)")
    b.set_ylabel("PSD of v/U0 (1/Hz)")
    b.set_xlim(0, f_max)
    b.grid(alpha=0.3)
    b.legend(fontsize=7)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def convergence(path: Path, rows: list[dict], stations=("15", "20"), dpi: int = 110) -> None:
    """Statistics against the length of the averaging window (and of single blocks)."""
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(9.0, 3.4), constrained_layout=True)
    for kind, style in (("window", "-o"), ("block", "x")):
        sel = [r for r in rows if r["kind"] == kind]
        if not sel:
            continue
        length = np.array([r["end_s"] - r["start_s"] for r in sel])
        xval = length if kind == "window" else np.array([r["end_s"] for r in sel])
        for i, s in enumerate(stations):
            y = [r["stations"].get(s, {}).get("u_m_U0") for r in sel]
            y = np.array([np.nan if v is None else v for v in y])
            a.plot(xval, y, style, color=f"C{i}", ms=4,
                   label=f"x/b0 = {s}, {'window from start' if kind == 'window' else 'block'}")
        g = np.array([np.nan if r["growth_rate"] is None else r["growth_rate"] for r in sel])
        b.plot(xval, g, style, color="C3", ms=4,
               label="window from start" if kind == "window" else "single block (at its end)")
    a.set_xlabel("window length (s); blocks: end time (s)")
    a.set_ylabel("u_m/U0")
    a.grid(alpha=0.3)
    a.legend(fontsize=6.5)
    b.axhspan(0.10, 0.12, color="0.85", label="0.10-0.12")
    b.set_xlabel("window length (s); blocks: end time (s)")
    b.set_ylabel("d b_1/2 / dx")
    b.grid(alpha=0.3)
    b.legend(fontsize=6.5)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def animation(path: Path, frames, view, d0: float, U0: float, fps: int = 8) -> None:
    """A GIF of the particles by origin through the snapshots (pillow writer)."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter

    width = view[1][0] - view[0][0]
    height = view[1][1] - view[0][1]
    fig, ax = plt.subplots(figsize=(6.0, 6.0 * height / width + 0.4), dpi=70)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.1, top=0.92)

    def draw(k):
        ax.clear()
        t, load = frames[k]
        draw_particles(ax, fig, load(), view, d0, U0, vectors=False)
        ax.set_title(f"t = {t:.2f} s", fontsize=9)
        ax.set_xlabel("x (cm)", fontsize=8)
        ax.tick_params(labelsize=7)

    anim = FuncAnimation(fig, draw, frames=len(frames))
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
