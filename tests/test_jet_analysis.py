"""Plane-jet analysis functions on synthetic fields (no solver)."""

import numpy as np
import pytest

from mpsflow.cases.jet import analysis as ja
from mpsflow.cases.jet.recorder import EulerianGrid, particle_volume


@pytest.mark.parametrize("offset", [0.0, 0.003, -0.0047])
@pytest.mark.parametrize("b_half", [0.02, 0.045, 0.11])
def test_gaussian_profile_gives_back_its_peak_and_half_width(offset, b_half):
    y = (np.arange(68) + 0.5) * 0.01
    y_c = 0.34 + offset
    u = ja.gaussian_profile(y, 0.17, y_c, b_half)
    u_m, yc = ja.profile_peak(y, u)
    assert u_m == pytest.approx(0.17, rel=1e-9)
    assert yc == pytest.approx(y_c, abs=1e-9)
    b, lo, hi = ja.half_width(y, u)
    assert b == pytest.approx(b_half, rel=1e-9)
    assert lo == pytest.approx(b_half, rel=1e-9) and hi == pytest.approx(b_half, rel=1e-9)


def test_half_width_of_a_top_hat_and_an_asymmetric_profile():
    y = np.arange(-10, 11) * 1.0
    u = np.where(np.abs(y) <= 3, 1.0, 0.0)
    b, lo, hi = ja.half_width(y, u)
    assert 3.0 <= lo <= 4.0 and 3.0 <= hi <= 4.0
    u2 = np.where(y < 0, ja.gaussian_profile(y, 1.0, 0.0, 2.0),
                  ja.gaussian_profile(y, 1.0, 0.0, 4.0))
    b2, lo2, hi2 = ja.half_width(y, u2, 1.0, 0.0)
    assert lo2 == pytest.approx(2.0, rel=1e-9) and hi2 == pytest.approx(4.0, rel=1e-9)
    assert b2 == pytest.approx(3.0, rel=1e-9)


def test_empty_and_negative_profiles():
    y = np.arange(5.0)
    assert np.isnan(ja.profile_peak(y, np.full(5, np.nan))[0])
    assert np.isnan(ja.half_width(y, -np.ones(5))[0])
    # no crossing on one side: the other side alone
    u = np.array([1.0, 0.9, 0.6, 0.3, 0.1])
    b, lo, hi = ja.half_width(y, u, 1.0, 0.0)
    assert np.isnan(lo) and b == pytest.approx(hi) and 2 < hi < 3


def test_centreline_growth_and_decay_of_a_self_similar_jet():
    b0 = 0.04
    x = np.arange(0, 101) * 0.01
    y = (np.arange(68) + 0.5) * 0.01
    xb = np.maximum(x / b0, 1e-9)
    u_m = np.minimum(1.0, ja.centreline_decay(xb))
    b_half = 0.11 * (x + 2 * b0)
    grid = np.stack([ja.gaussian_profile(y, u_m[i], 0.34, b_half[i]) for i in range(len(x))])
    line = ja.centreline(x, y, grid)
    assert np.allclose(line["u_m"], u_m, rtol=1e-9)
    assert np.allclose(line["b_half"], b_half, rtol=1e-9)
    slope, intercept = ja.growth_rate(line["x"], line["b_half"], (0.4, 0.8))
    assert slope == pytest.approx(0.11, rel=1e-9)
    assert intercept == pytest.approx(0.11 * 2 * b0, rel=1e-9)
    assert ja.potential_core_end(xb, u_m, 0.98) == pytest.approx(3.5**2 / 0.98**2, rel=0.02)
    assert ja.value_at(xb, u_m, 20.0) == pytest.approx(3.5 / np.sqrt(20.0), rel=1e-3)


def test_potential_core_end_is_the_last_fall_below_the_threshold():
    x = np.arange(10.0)
    r = np.array([0.9, 1.0, 1.0, 0.97, 0.99, 0.97, 0.8, 0.7, 0.6, 0.5])
    assert ja.potential_core_end(x, r, 0.98) == pytest.approx(4.5)
    assert np.isnan(ja.potential_core_end(x, np.ones(10), 0.98))
    assert np.isnan(ja.potential_core_end(x, np.full(10, 0.5), 0.98))


def test_spectrum_finds_the_frequency_of_an_unevenly_sampled_sine():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.004, 0.006, 4000))
    v = 0.02 * np.sin(2 * np.pi * 0.8 * t)
    f, psd = ja.spectrum(t, v, t_start=2.0)
    assert ja.dominant_frequency(f, psd) == pytest.approx(0.8, abs=1.0 / (t[-1] - 2.0))


def test_grid_means_are_time_weighted_and_blocked():
    g = EulerianGrid(0.01, 0.1, 0.05, n_blocks=2)
    pos = np.array([[0.0, 0.005], [0.0, 0.006], [0.1, 0.045], [0.2, 0.01]])
    vel = np.array([[1.0, 0.0], [3.0, 1.0], [2.0, -1.0], [9.0, 9.0]])
    k = np.array([0.5, 0.5, 2.0, 9.0])
    tag = np.array([1, 0, 1, 1])
    g.add(0, pos, vel, k, tag, weight=0.002)
    g.add(1, pos, 2 * vel, k, tag, weight=0.006)
    m = g.means()
    assert m["u"][0, 0] == pytest.approx((0.002 * 4 + 0.006 * 8) / (0.008 * 2))
    assert m["tag"][0, 0] == pytest.approx(0.5)
    assert m["uu"][10, 4] == pytest.approx((0.002 * 4 + 0.006 * 16) / 0.008)
    assert np.isnan(m["u"][5, 2])  # empty bin
    assert g.means(slice(0, 1))["u"][10, 4] == pytest.approx(2.0)
    assert m["weight"].sum() == pytest.approx(3 * 0.008)  # the particle beyond x_max is out


def test_particle_volume_of_a_lattice_is_its_area():
    d0 = 0.01
    ij = np.stack(np.meshgrid(np.arange(-4, 24), np.arange(-4, 24), indexing="ij"), -1)
    pos = (ij.reshape(-1, 2) + 0.5) * d0
    inner = np.all((pos > 0) & (pos < 0.2), axis=1)
    from mpsflow.kernels.operators import lattice_reference

    n0, _ = lattice_reference(2, 2.1 * d0, d0)
    assert particle_volume(pos, inner, 2.1 * d0, n0, d0) == pytest.approx(0.04, rel=1e-12)
    squeezed = pos * 0.99
    assert particle_volume(squeezed, inner, 2.1 * d0, n0, d0) < 0.04 * 0.99
