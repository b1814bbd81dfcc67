"""Jet statistics from the Eulerian grid: profiles, centreline, convergence, and their files.

Files written into the output folder when the averaging window closes:

``jet_grid.csv``
    one row per bin: ``x_m, y_m, weight_s`` (particle seconds), means ``u_m_s, v_m_s``,
    ``uu, vv, uv`` (m^2/s^2, means of the products), ``k_m2_s2`` (SPS energy), ``tag``
    (fraction of fluid that started in the pipe).
``jet_profiles.csv``
    the columns at the stations: ``station`` (x/b0 asked), ``x_over_b0`` (of the column),
    ``y_over_b0`` (from the nozzle axis), ``u_U0, v_U0``, ``urms_U0, vrms_U0`` (resolved
    fluctuations ``sqrt(<u^2> - <u>^2)/U0``), ``sps_intensity = sqrt(2k/3)/U0``, ``tag``.
``jet_centreline.csv``
    every column: ``x_over_b0, u_m_U0, y_c_over_b0`` (axis offset from the nozzle axis),
    ``b_half_over_b0``, ``b_lower_over_b0, b_upper_over_b0``.
``jet_blocks.csv``
    the same centreline per block (``kind = block``) and for windows growing from the
    window start by one block at a time (``kind = window``): ``kind, start_s, end_s,
    x_over_b0, u_m_U0, b_half_over_b0``.
``jet_statistics.json``
    the numbers of :func:`summarize`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ...io.atomic import atomic_write_text
from . import analysis as ja

PROFILE_COLUMNS = ("station", "x_over_b0", "y_m", "y_over_b0", "u_U0", "v_U0", "urms_U0",
                   "vrms_U0", "sps_intensity", "tag", "weight_s")
CENTRELINE_COLUMNS = ("x_over_b0", "u_m_U0", "y_c_over_b0", "b_half_over_b0",
                      "b_lower_over_b0", "b_upper_over_b0")


def bookkeeping_columns() -> list[str]:
    return ["time_s", "U_m_s", "exit_velocity_m_s", "exit_flux_velocity_m_s", "piston_x_m",
            "far_wall_x_m",
            "container_volume_m2", "particle_volume_m2", "number_density_volume_m2",
            "pipe_fill", "tank_fill", "fluid_inside", "fluid_escaped",
            "mean_pressure_Pa", "max_speed_m_s"]


def probe_columns(stations) -> list[str]:
    cols = ["time_s"]
    for s in stations:
        cols += [f"u_x{s:g}_m_s", f"v_x{s:g}_m_s"]
    return cols


def _nozzle_axis(params) -> float:
    j = params.jet
    return 0.5 * j.tank_height if j.nozzle_y is None else j.nozzle_y


def _station_column(grid, x: float) -> int:
    return int(np.clip(np.rint(x / grid.width), 0, grid.nx - 1))


def _scalar(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def centreline_of(grid, params, blocks: slice | None = None) -> dict[str, np.ndarray]:
    """:func:`mpsflow.cases.jet.analysis.centreline` of the mean ``u`` grid, dimensionless."""
    j = params.jet
    line = ja.centreline(grid.x, grid.y, grid.means(blocks)["u"])
    return {"x_over_b0": line["x"] / j.b0, "u_m_U0": line["u_m"] / j.U0,
            "y_c_over_b0": (line["y_c"] - _nozzle_axis(params)) / j.b0,
            "b_half_over_b0": line["b_half"] / j.b0, "b_lower_over_b0": line["b_lower"] / j.b0,
            "b_upper_over_b0": line["b_upper"] / j.b0}


def jet_numbers(line: dict, params) -> dict:
    """Decay, spreading and core length of one centreline (dimensionless)."""
    j = params.jet
    x, u, b = line["x_over_b0"], line["u_m_U0"], line["b_half_over_b0"]
    slope, intercept = ja.growth_rate(x, b, j.growth_fit)
    fit = (x >= j.growth_fit[0]) & (x <= j.growth_fit[1]) & np.isfinite(u)
    out = {
        "growth_rate": _scalar(slope),
        "virtual_origin_x_over_b0": _scalar(-intercept / slope) if slope else None,
        "decay_constant": _scalar(np.mean(u[fit] * np.sqrt(x[fit]))) if fit.any() else None,
        "potential_core_end_x_over_b0": {
            "0.98": _scalar(ja.potential_core_end(x, u, 0.98)),
            "0.95": _scalar(ja.potential_core_end(x, u, 0.95)),
        },
    }
    at = {}
    for s in j.stations:
        um = ja.value_at(x, u, s)
        law = float(ja.centreline_decay(s))
        at[f"{s:g}"] = {"u_m_U0": _scalar(um), "b_half_over_b0": _scalar(ja.value_at(x, b, s)),
                        "decay_law_3.5": law,
                        "ratio_to_law": _scalar(um / law) if np.isfinite(um) else None}
    out["stations"] = at
    return out


def station_profiles(grid, params) -> list[dict]:
    """Profiles and their peak numbers at every station (SI means made dimensionless)."""
    j = params.jet
    m = grid.means()
    y_n = _nozzle_axis(params)
    out = []
    for s in j.stations:
        i = _station_column(grid, s * j.b0)
        u = m["u"][i]
        u_m, y_c = ja.profile_peak(grid.y, u)
        b, lo, hi = ja.half_width(grid.y, u, u_m, y_c)
        urms = np.sqrt(np.maximum(m["uu"][i] - u * u, 0.0))
        vrms = np.sqrt(np.maximum(m["vv"][i] - m["v"][i] ** 2, 0.0))
        sps = np.sqrt(2.0 * np.maximum(m["k"][i], 0.0) / 3.0) / j.U0
        eta = (grid.y - y_c) / b if np.isfinite(b) else np.full_like(grid.y, np.nan)
        core = np.abs(eta) <= 1.25
        if np.isfinite(u_m) and core.any():
            dev = u[core] / u_m - ja.gaussian_profile(grid.y[core], 1.0, y_c, b)
            gauss_rms = float(np.sqrt(np.nanmean(dev * dev)))
        else:
            gauss_rms = float("nan")
        k_peak = int(np.nanargmax(np.where(np.isfinite(sps), sps, -1.0)))
        out.append({
            "station": s, "column": i, "x_over_b0": grid.x[i] / j.b0,
            "y": grid.y, "y_over_b0": (grid.y - y_n) / j.b0,
            "u_U0": u / j.U0, "v_U0": m["v"][i] / j.U0, "urms_U0": urms / j.U0,
            "vrms_U0": vrms / j.U0, "sps_intensity": sps, "tag": m["tag"][i],
            "weight": m["weight"][i],
            "numbers": {
                "x_over_b0": _scalar(grid.x[i] / j.b0),
                "u_m_U0": _scalar(u_m / j.U0), "y_c_over_b0": _scalar((y_c - y_n) / j.b0),
                "b_half_over_b0": _scalar(b / j.b0),
                "b_lower_over_b0": _scalar(lo / j.b0), "b_upper_over_b0": _scalar(hi / j.b0),
                "u_min_U0": _scalar(np.nanmin(u) / j.U0) if np.isfinite(u).any() else None,
                "gaussian_rms_deviation": _scalar(gauss_rms),
                "sps_intensity_peak": _scalar(sps[k_peak]),
                "sps_intensity_peak_y_over_b0": _scalar((grid.y[k_peak] - y_n) / j.b0),
                "urms_peak_U0": _scalar(np.nanmax(urms) / j.U0) if np.isfinite(urms).any()
                else None,
            },
        })
    return out


def convergence(grid, params) -> list[dict]:
    """Numbers of each block alone and of windows growing block by block."""
    j = params.jet
    rows = []
    filled = [b for b in range(grid.sums.shape[0]) if grid.sums[b, 0].sum() > 0]
    for kind in ("block", "window"):
        for b in filled:
            sel = slice(b, b + 1) if kind == "block" else slice(0, b + 1)
            start = j.window_start + (b if kind == "block" else 0) * j.block_length
            end = min(j.window_start + (b + 1) * j.block_length, j.window_end)
            line = centreline_of(grid, params, sel)
            rows.append({"kind": kind, "start_s": start, "end_s": end, "line": line,
                         "numbers": jet_numbers(line, params)})
    return rows


def summarize(grid, params, samples: int, sampled_time: float) -> dict:
    """Everything ``jet_statistics.json`` holds (dimensionless unless a unit is named)."""
    j = params.jet
    line = centreline_of(grid, params)
    summary = {
        "case": params.case, "U0_m_s": j.U0, "b0_m": j.b0,
        "window_s": [j.window_start, j.window_end], "block_length_s": j.block_length,
        "samples": int(samples), "sampled_time_s": float(sampled_time),
        "through_s": float(min(j.window_end, j.window_start + sampled_time)),
        "bin_width_m": grid.width,
        "sps_intensity_definition": "sqrt(2 k / 3) / U0, k the SPS kinetic energy (eq. 20)",
        "centreline_definition": "u_m = peak of the mean u profile across the jet (parabola "
                                 "in ln u); b_half = distance from the peak to u_m/2, mean "
                                 "of both sides",
        "jet": jet_numbers(line, params) if samples else None,
        "stations": ({f"{p['station']:g}": p["numbers"] for p in station_profiles(grid, params)}
                     if samples else None),
        "convergence": ([{"kind": r["kind"], "start_s": r["start_s"], "end_s": r["end_s"],
                          **{k: r["numbers"][k] for k in ("growth_rate", "decay_constant")},
                          "stations": r["numbers"]["stations"]}
                         for r in convergence(grid, params)] if samples else None),
    }
    return summary


def _table(path: Path, columns, rows) -> None:
    lines = [",".join(columns)]
    for row in rows:
        lines.append(",".join("" if isinstance(v, float) and not np.isfinite(v)
                              else (repr(float(v)) if isinstance(v, float | np.floating)
                                    else str(v)) for v in row))
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_files(folder: Path, grid, params, summary: dict) -> None:
    folder = Path(folder)
    atomic_write_text(folder / "jet_statistics.json",
                      json.dumps(summary, indent=2, sort_keys=True))
    if not summary["samples"]:
        return
    m = grid.means()
    X, Y = np.meshgrid(grid.x, grid.y, indexing="ij")
    names = ("weight", "u", "v", "uu", "vv", "uv", "k", "tag")
    cols = np.stack([X.ravel(), Y.ravel()] + [m[n].ravel() for n in names], axis=1)
    _table(folder / "jet_grid.csv", ("x_m", "y_m", "weight_s", "u_m_s", "v_m_s", "uu", "vv",
                                     "uv", "k_m2_s2", "tag"), cols.tolist())
    rows = []
    for p in station_profiles(grid, params):
        for k in range(grid.ny):
            rows.append([p["station"], p["x_over_b0"], p["y"][k], p["y_over_b0"][k],
                         *(float(p[c][k]) for c in PROFILE_COLUMNS[4:10]), p["weight"][k]])
    _table(folder / "jet_profiles.csv", PROFILE_COLUMNS, rows)
    line = centreline_of(grid, params)
    _table(folder / "jet_centreline.csv", CENTRELINE_COLUMNS,
           np.stack([line[c] for c in CENTRELINE_COLUMNS], axis=1).tolist())
    rows = []
    for r in convergence(grid, params):
        ln = r["line"]
        for i in range(grid.nx):
            rows.append([r["kind"], r["start_s"], r["end_s"], ln["x_over_b0"][i],
                         ln["u_m_U0"][i], ln["b_half_over_b0"][i]])
    _table(folder / "jet_blocks.csv", ("kind", "start_s", "end_s", "x_over_b0", "u_m_U0",
                                       "b_half_over_b0"), rows)


def read_table(path: Path) -> dict[str, np.ndarray]:
    """A CSV written here (or by the recorder, ``#`` lines skipped) as columns; numeric
    columns as float arrays (empty cells NaN), others as string arrays."""
    lines = [ln for ln in Path(path).read_text(encoding="utf-8").splitlines()
             if ln and not ln.startswith("#")]
    header = lines[0].split(",")
    cells = [ln.split(",") for ln in lines[1:]]
    out = {}
    for c, name in enumerate(header):
        col = [row[c] for row in cells]
        try:
            out[name] = np.array([float(v) if v else np.nan for v in col])
        except ValueError:
            out[name] = np.array(col)
    return out
