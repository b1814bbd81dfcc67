"""``mpsflow report DIR``: figures and ``metrics.json`` from the files of a finished jet run.

Reads only the output folder (``parameters.json``, the ``.pvd``/``.vtu`` snapshots and the
files of :class:`~mpsflow.cases.jet.recorder.JetRecorder`) and writes into
``DIR/report`` (or ``--out``):

- ``snapshots.png``: fluid from the pipe and from the tank in two colours, walls grey, mean
  velocity vectors in cells of ``4 d0`` (paper Fig. 2), at ``--times`` (0, 1, 4, 8.5 s);
- ``profiles.png``: ``u/U0`` against ``y/b0`` at the stations with the Gaussian
  ``u_m exp(-ln2 ((y - y_c)/b_half)^2)`` of the measured ``u_m``, ``b_half`` (Fig. 3);
- ``sps_intensity.png``: ``sqrt(2k/3)/U0`` (``k`` the SPS energy, eq. 20) (Fig. 4);
- ``centreline.png``: ``u_m/U0`` against ``x/b0`` with ``3.5/sqrt(x/b0)`` and Ahmed's
  rectangular-jet data (``x/b0 = 2 x/h``), and ``b_half/b0`` with the fitted growth and
  the 0.10-0.12 band;
- ``flapping.png``: on-axis transverse velocity and its spectrum;
- ``convergence.png``: the statistics against the averaging-window length (when the window
  holds more than one block);
- ``animation.gif`` (unless ``--no-animation``);
- ``metrics.json``: every number the figures show.

A folder that is not the output of a jet run ends with one line on stderr and status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from ...io.reader import OutputFolderError, read_series, read_vtu
from . import analysis as ja
from .statistics import jet_numbers, read_table

PROG = "mpsflow report"
JET_CASES = ("jet", "jet-long")
REQUIRED = ("jet_statistics.json", "jet_bookkeeping.csv", "jet_probes.csv")
SETTLE = 0.5  # s after the ramp before the exit velocity is judged


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", metavar="DIR", help="output folder of a finished jet run")
    parser.add_argument("--out", "-o", metavar="DIR", help="where to write (default: DIR/report)")
    parser.add_argument("--times", type=float, nargs="+", default=[0.0, 1.0, 4.0, 8.5],
                        metavar="T", help="snapshot times in s (default: 0 1 4 8.5)")
    parser.add_argument("--no-animation", action="store_true", help="skip animation.gif")
    parser.add_argument("--dpi", type=int, default=110, help="resolution of the PNGs")
    parser.add_argument("--spectrum-start", type=float, default=2.0, metavar="T",
                        help="probe samples before T (s) are left out of the spectrum")


# ------------------------------------------------------------------ reading


def _json(path: Path) -> dict:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise OutputFolderError(f"{path}: not readable JSON ({exc})") from None


def load_run(folder: Path):
    """``(params, series, statistics)`` of a jet run, or :class:`OutputFolderError`."""
    series = read_series(folder)
    prov = folder / "parameters.json"
    if not prov.is_file():
        raise OutputFolderError(f"{folder}: not an mpsflow output folder (no parameters.json)")
    tree = _json(prov).get("parameters", {})
    name = tree.get("case")
    if name not in JET_CASES:
        raise OutputFolderError(f"{folder}: the output of case '{name}', not of a jet case"
                                f" ({', '.join(JET_CASES)})")
    missing = [f for f in REQUIRED if not (folder / f).is_file()]
    if missing:
        raise OutputFolderError(f"{folder}: no {missing[0]} (has the jet run reached the end"
                                " of its averaging window?)")
    from .. import get_case

    try:
        params = get_case(name).parameters.model_validate(tree)
    except Exception as exc:
        first = str(exc).splitlines()[0]
        raise OutputFolderError(f"{prov}: parameters not valid for case '{name}' ({first})") \
            from None
    return params, series, _json(folder / "jet_statistics.json")


def frame(path: Path) -> dict:
    points, data, _ = read_vtu(path)
    return {"points": points[:, :2], "velocity": np.asarray(data["velocity"])[:, :2],
            "kind": np.asarray(data["kind"]), "tag": np.asarray(data["tag"])}


def nearest_frames(series, times) -> list[tuple[float, float, Path]]:
    """``(asked, found, path)`` for each asked time that a snapshot lies close to."""
    all_t = np.array([t for t, _ in series])
    gap = float(np.median(np.diff(all_t))) if len(all_t) > 1 else 0.0
    out = []
    for t in times:
        k = int(np.argmin(np.abs(all_t - t)))
        if abs(all_t[k] - t) <= 0.51 * gap + 1e-9:
            out.append((t, float(all_t[k]), series[k][1]))
    return out


# ------------------------------------------------------------------ numbers


def mirror_asymmetry(frame: dict, axis: float, d0: float, x_max: float) -> dict:
    """How far the pipe fluid in the tank is from mirror symmetry about the nozzle axis.

    ``A = sum |c(x, y) - c(x, 2 y_n - y)| / sum (c(x, y) + c(x, 2 y_n - y))`` over cells of
    ``2 d0`` (``c`` = pipe-fluid count): 0 symmetric, 1 no overlap with the mirror image;
    ``centroid_over_b0``: mean ``y - y_n`` of that fluid, in ``b0`` units of the caller.
    """
    sel = (frame["kind"] == 0) & (frame["tag"] == 1) & (frame["points"][:, 0] >= 0)
    p = frame["points"][sel]
    if p.shape[0] == 0:
        return {"asymmetry": None, "centroid_m": None, "particles": 0}
    cell = 2 * d0
    i = np.floor(p[:, 0] / cell).astype(int)
    dy = p[:, 1] - axis
    j = np.floor(dy / cell).astype(int)
    jm = np.floor(-dy / cell).astype(int)
    nx = int(np.ceil(x_max / cell)) + 1
    off = int(np.abs(np.concatenate([j, jm])).max()) + 1
    c = np.zeros((nx, 2 * off + 1))
    m = np.zeros_like(c)
    ok = (i >= 0) & (i < nx)
    np.add.at(c, (i[ok], j[ok] + off), 1.0)
    np.add.at(m, (i[ok], jm[ok] + off), 1.0)
    a = float(np.abs(c - m).sum() / (c + m).sum())
    return {"asymmetry": a, "centroid_m": float(dy.mean()), "particles": int(p.shape[0])}


def bookkeeping_numbers(book: dict, params) -> dict:
    j = params.jet
    t = book["time_s"]
    after = t >= j.ramp_time + SETTLE
    u = book["exit_velocity_m_s"][after] / j.U0
    q = book["exit_flux_velocity_m_s"][after] / j.U0
    v0 = book["container_volume_m2"][0]
    f0 = book["number_density_volume_m2"][0]
    n0 = book["fluid_inside"][0]
    return {
        "rows": int(t.size), "t_end_s": float(t[-1]),
        "fluid_particles_initial": int(n0),
        "fluid_inside_min": int(book["fluid_inside"].min()),
        "fluid_escaped_max": int(book["fluid_escaped"].max()),
        "particle_volume_ratio_min": float(book["fluid_inside"].min() / n0),
        "container_volume_ratio": [float(book["container_volume_m2"].min() / v0),
                                   float(book["container_volume_m2"].max() / v0)],
        "particle_over_container_volume": [
            float((book["particle_volume_m2"] / book["container_volume_m2"]).min()),
            float((book["particle_volume_m2"] / book["container_volume_m2"]).max())],
        "number_density_volume_ratio": [float(book["number_density_volume_m2"].min() / f0),
                                        float(book["number_density_volume_m2"].max() / f0)],
        "number_density_volume_ratio_end": float(book["number_density_volume_m2"][-1] / f0),
        "pipe_fill_max": float(np.nanmax(book["pipe_fill"])),
        "pipe_fill_end": float(book["pipe_fill"][-1]),
        "tank_fill_range": [float(np.nanmin(book["tank_fill"])),
                            float(np.nanmax(book["tank_fill"]))],
        "exit_velocity_after_ramp_U0": {
            "from_s": j.ramp_time + SETTLE,
            "mean": float(u.mean()) if u.size else None,
            "rms_deviation": float(np.sqrt(np.mean((u - u.mean()) ** 2))) if u.size else None,
            "min": float(u.min()) if u.size else None, "max": float(u.max()) if u.size else None,
        },
        "exit_flux_velocity_after_ramp_U0": {
            "mean": float(q.mean()) if q.size else None,
            "min": float(q.min()) if q.size else None, "max": float(q.max()) if q.size else None,
        },
        "mean_pressure_Pa_end": float(book["mean_pressure_Pa"][-1]),
        "max_speed_U0": float(book["max_speed_m_s"].max() / j.U0),
    }


def bulk_exit_velocity(crossed, params) -> float | None:
    """Volume flux out of the nozzle over ``U0 2 b0``: the slope of a least-squares line
    through ``d0^2 N(t)`` (``N`` the pipe fluid particles already in the tank, one count per
    snapshot) for ``t >= ramp_time + 0.5 s``, divided by ``2 b0 U0``."""
    j = params.jet
    t = np.array([c[0] for c in crossed], float)
    n = np.array([c[1] for c in crossed], float)
    sel = t >= j.ramp_time + SETTLE
    if np.count_nonzero(sel) < 2:
        return None
    slope = np.polyfit(t[sel], n[sel] * params.particle_distance**2, 1)[0]
    return float(slope / (2 * j.b0 * j.U0))


def flapping_numbers(probes: dict, params, line: dict, t_start: float):
    j = params.jet
    spectra, numbers = {}, {}
    for s in j.probe_stations:
        name = f"v_x{s:g}_m_s"
        f, psd = ja.spectrum(probes["time_s"], probes[name], t_start)
        peak = ja.dominant_frequency(f, psd)
        um = ja.value_at(line["x_over_b0"], line["u_m_U0"], s) * j.U0
        bh = ja.value_at(line["x_over_b0"], line["b_half_over_b0"], s) * j.b0
        st = None
        if np.isfinite(peak):
            st = {"frequency_Hz": peak, "record_s": float(probes["time_s"][-1] - t_start),
                  "resolution_Hz": 1.0 / max(float(probes["time_s"][-1] - t_start), 1e-9),
                  "strouhal_b_half_u_m": float(peak * bh / um) if um > 0 else None}
        windows = {}
        for lo, hi in ((0.5, 1.5), (3.5, 4.5), (j.window_start, j.window_end)):
            sel = (probes["time_s"] >= lo) & (probes["time_s"] <= hi)
            v = probes[name][sel]
            v = v[np.isfinite(v)]
            windows[f"{lo:g}-{hi:g}"] = float(np.sqrt(np.mean(v * v)) / j.U0) if v.size else None
        numbers[f"{s:g}"] = {"spectrum": st, "v_rms_U0": windows}
        spectra[name] = (f, psd, st)
    return numbers, spectra


def comparison(stats: dict) -> dict:
    """The targets against the plane-jet data (MODEL.md section 5)."""
    jet = stats.get("jet") or {}
    out = {}
    for s in ("15", "20"):
        at = (jet.get("stations") or {}).get(s) or {}
        r = at.get("ratio_to_law")
        out[f"u_m_at_{s}_over_3.5_law"] = r
        out[f"u_m_at_{s}_within_15_percent"] = None if r is None else bool(abs(r - 1) <= 0.15)
    g = jet.get("growth_rate")
    out["growth_rate"] = g
    out["growth_rate_in_0.08_0.14"] = None if g is None else bool(0.08 <= g <= 0.14)
    core = (jet.get("potential_core_end_x_over_b0") or {}).get("0.98")
    out["potential_core_end_0.98"] = core
    out["potential_core_end_between_5_and_10"] = None if core is None else bool(5 <= core <= 10)
    return out


# ------------------------------------------------------------------ main


def _profiles(folder: Path) -> dict:
    tab = read_table(folder / "jet_profiles.csv")
    out = {}
    for s in np.unique(tab["station"]):
        sel = tab["station"] == s
        out[float(s)] = {k: v[sel] for k, v in tab.items()}
    return out


def _view(params) -> tuple[np.ndarray, np.ndarray]:
    j = params.jet
    d0 = params.particle_distance
    return (np.array([-4 * j.b0, -3 * d0]),
            np.array([j.tank_length + 0.05 * j.tank_length, j.tank_height + 3 * d0]))


def build_report(folder: Path, out: Path, times, animation: bool, spectrum_start: float,
                 dpi: int = 110) -> dict:
    from ...data import load_reference
    from . import plots as rp

    params, series, stats = load_run(folder)
    j = params.jet
    d0 = params.particle_distance
    axis = 0.5 * j.tank_height if j.nozzle_y is None else j.nozzle_y
    out.mkdir(parents=True, exist_ok=True)
    view = _view(params)
    written = []

    chosen = nearest_frames(series, times)
    frames = [(found, frame(path)) for _, found, path in chosen]
    if frames:
        rp.snapshots(out / "snapshots.png", frames, view, d0, j.U0, dpi=dpi)
        written.append("snapshots.png")
    symmetry = {}
    for asked, found, _path in chosen:
        fr = dict(frames)[found]
        m = mirror_asymmetry(fr, axis, d0, j.tank_length)
        m["centroid_over_b0"] = None if m["centroid_m"] is None else m["centroid_m"] / j.b0
        symmetry[f"{asked:g}"] = {"snapshot_time_s": found, **m}
    history, crossed = [], []
    for k, (t, path) in enumerate(series):
        fr = frame(path)
        crossed.append((t, int(np.count_nonzero((fr["kind"] == 0) & (fr["tag"] == 1)
                                                & (fr["points"][:, 0] > 0)))))
        if k % max(1, len(series) // 40) == 0:
            history.append([t, mirror_asymmetry(fr, axis, d0, j.tank_length)["asymmetry"]])

    metrics = {"folder": folder.name, "case": params.case, "U0_m_s": j.U0, "b0_m": j.b0,
               "particle_distance_m": d0, "snapshots": symmetry, "asymmetry_history": history}
    summary = folder / "summary.json"
    if summary.is_file():
        s = _json(summary)
        metrics["run"] = {k: s.get(k) for k in ("steps", "time", "wall_seconds", "threads",
                                                 "particles", "particles_by_kind",
                                                 "us_per_particle_step", "lost_particles",
                                                 "solver_iterations_mean", "dt_min", "dt_max")}
        metrics["run"]["notes"] = s.get("notes")
    metrics["bookkeeping"] = bookkeeping_numbers(read_table(folder / "jet_bookkeeping.csv"),
                                                 params)
    metrics["bookkeeping"]["bulk_exit_velocity_U0"] = bulk_exit_velocity(crossed, params)
    keys = ("window_s", "through_s", "complete", "samples", "sampled_time_s", "bin_width_m",
            "block_length_s", "sps_intensity_definition", "centreline_definition")
    metrics["statistics"] = {k: stats.get(k) for k in keys}
    metrics["stations"] = stats.get("stations")
    if (folder / "jet_centreline.csv").is_file():  # recomputed: the run may be older
        stats["jet"] = jet_numbers(read_table(folder / "jet_centreline.csv"), params)
    metrics["jet"] = stats.get("jet")
    metrics["comparison"] = comparison(stats)
    if stats.get("samples"):
        profiles = _profiles(folder)
        lim = 0.5 * j.tank_height / j.b0
        rp.station_profiles(out / "profiles.png", profiles, stats["stations"], "u_U0",
                            "u/U0", True, lim, dpi=dpi)
        rp.station_profiles(out / "sps_intensity.png", profiles, stats["stations"],
                            "sps_intensity", "sqrt(2k/3)/U0", False, lim, dpi=dpi)
        line = read_table(folder / "jet_centreline.csv")
        _, ahmed, _ = load_reference("jet/ahmed_rectangular_jet_centerline.csv")
        rp.centreline(out / "centreline.png", line, ahmed, stats["jet"],
                      fit_range=tuple(j.growth_fit), dpi=dpi)
        written += ["profiles.png", "sps_intensity.png", "centreline.png"]
        metrics["ahmed_comparison"] = [
            {"x_over_b0": float(2 * xh), "ahmed_u_m_U0": float(u),
             "mps_u_m_U0": ja.value_at(line["x_over_b0"], line["u_m_U0"], 2 * xh) or None}
            for xh, u in ahmed[:, :2] if 2 * xh <= line["x_over_b0"][-1]]
        probes = read_table(folder / "jet_probes.csv")
        metrics["flapping"], spectra = flapping_numbers(probes, params, line, spectrum_start)
        rp.flapping(out / "flapping.png", probes, spectra, j.U0, dpi=dpi)
        written.append("flapping.png")
        conv = stats.get("convergence") or []
        metrics["convergence"] = conv
        if sum(r["kind"] == "window" for r in conv) > 1:
            rp.convergence(out / "convergence.png", conv, dpi=dpi)
            written.append("convergence.png")
    if animation and len(series) > 1:
        step = max(1, len(series) // 90)
        rp.animation(out / "animation.gif",
                     [(t, (lambda p=p: frame(p))) for t, p in series[::step]], view, d0, j.U0)
        written.append("animation.gif")
    metrics["figures"] = written
    from ...io.atomic import atomic_write_json

    atomic_write_json(out / "metrics.json", _clean(metrics))
    return metrics


def _clean(obj):
    """NaN and infinities as null, NumPy numbers as Python numbers."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def main(args: argparse.Namespace) -> int:
    folder = Path(args.folder)
    out = Path(args.out) if args.out else folder / "report"
    try:
        metrics = build_report(folder, out, args.times, not args.no_animation,
                               args.spectrum_start, args.dpi)
    except OutputFolderError as exc:
        print(f"mpsflow: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    print(f"{PROG}: wrote {len(metrics['figures'])} figures and metrics.json to {out}")
    return 0
