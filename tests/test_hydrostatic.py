"""Still water in a tank: the issue's hydrostatic acceptance test, and the paper's choices.

Acceptance (from the issue): a tank of at least 20 x 20 fluid particles, 1 s or more of
physical time; the time-mean pressure profile within 5 % (relative L2) of
``rho g (H - y)``; no particle leaves the tank; the maximum fluid speed stays below
``0.02 sqrt(g H)`` (0.028 m/s for H = 0.2 m).  The issue "One modern MPS scheme" tightened
the pressure to 1 % and asked for 10 s, a wide tank and a 3D one: the tests below assert
those targets with the case's scheme.
"""

import math

import pytest

from mpsflow.analysis.still_water import run_tank

G = 9.81


@pytest.fixture(scope="module")
def ten_seconds():
    """The case as it is (scheme "consistent", the adaptive step at cfl = 0.2, no dt_max),
    10 s: the still-water criterion of the issue "One modern MPS scheme"."""
    return run_tank(end_time=10.0)


def assert_still(r, name: str):
    """The issue's still-water targets: after 0.5 s the largest fluid speed below
    ``0.005 sqrt(g H)``, the time-mean pressure within 1 % (relative L2) of
    ``rho g (H - y)``, the pressure scatter at most 2 % of ``rho g H``, no particle out of
    the tank."""
    after = float(r["speed"][r["t"] >= 0.5].max())
    limit = 0.005 * math.sqrt(G * r["depth"])
    print(f"\n{name}: max speed after 0.5 s {after:.5f} m/s (limit {limit:.5f}), "
          f"pressure L2 {100 * r['l2']:.2f} %, scatter {100 * r['scatter']:.3f} %, "
          f"{r['steps']} steps")
    assert r["outside"] == 0
    assert after < limit
    assert r["l2"] < 0.01
    assert r["scatter"] <= 0.02


@pytest.mark.validation
def test_hydrostatic_tank_stays_still_for_ten_seconds_at_the_adaptive_step(ten_seconds):
    # measured 2026-12-20 with one thread: 0.0003 sqrt(g H), pressure L2 0.28 % (4.1 %
    # with p = 0 at the surface particles), scatter 0.027 % (without the velocity filter
    # 0.0048 sqrt(g H); docs/model.md section 6)
    assert_still(ten_seconds, "hydrostatic 20x20, 10 s, adaptive step")


@pytest.mark.validation
def test_wide_tank_from_the_dam_break_stays_still_for_ten_seconds():
    # the second still tank: the dam-break tank with the column filling it (80 x 20
    # at d0 = L/20 = 7.3 mm), scheme "consistent" (the library default is still the 1999
    # scheme, which loses this tank within 0.3 s), adaptive step, 10 s; measured
    # 2026-12-20 with one thread: 0.0018 sqrt(g H), scatter 0.06 %, L2 0.27 % (without the
    # velocity filter the tank was lost at 4.1 s)
    r = run_tank(end_time=10.0, case="dam-break", particle_distance=0.146 / 20,
                 scheme="consistent", threads=1)
    assert r["fluid"] == 1600
    assert_still(r, "dam-break tank filled 80x20, 10 s, adaptive step")


@pytest.mark.validation
def test_hydrostatic_tank_stays_still_in_3d():
    # the 3D tank: the hydrostatic case in 3D, 20 x 10 x 20 fluid at d0 = 1 cm,
    # 2 s, adaptive step; measured 2026-12-20 with one thread: 0.0011 sqrt(g H), L2
    # 0.24 %, scatter 0.05 %
    r = run_tank(end_time=2.0, dim=3, gravity=[0.0, 0.0, -G], threads=1)
    assert r["fluid"] == 4000
    assert_still(r, "hydrostatic 20x10x20, 2 s, adaptive step")


def test_hydrostatic_tank_stays_still():
    # 20 x 20 fluid particles (d0 = 1 cm, H = W = 0.2 m), 1 s, case defaults (the
    # scheme "consistent" at the adaptive step); time mean over 0.5-1 s of each
    # particle's pressure against rho g (H - y) at its mean height: the 1 %;
    # measured 2026-12-20: 0.23 % (4.2 % with p = 0 at the surface particles, which sit
    # d0/2 below the surface they stand for)
    r = run_tank(end_time=1.0)
    print(f"\nhydrostatic 20x20, 1 s: pressure L2 error {100 * r['l2']:.2f} %, max speed "
          f"{r['vmax']:.4f} m/s at t = {r['vmax_t']:.3f} s (limit {r['limit']:.4f}), "
          f"{r['steps']} steps")
    assert r["fluid"] >= 400
    assert r["outside"] == 0
    assert r["l2"] < 0.01
    assert r["vmax"] < r["limit"]


@pytest.mark.validation
def test_paper_choices_do_not_keep_still_water_still():
    # the paper's choices (number-density source, minimum-pressure gradient over the
    # whole kernel, all walls in the gradient) at a step of at most 1 ms (at the adaptive
    # step they blow up within 0.3 s): the pressure is right on average but the tank
    # does not stay still (measured 0.3 m/s within 1 s)
    r = run_tank(end_time=1.0, scheme="gotoh-1999", dt_max=1e-3)
    print(f"\npaper's choices: pressure L2 error {100 * r['l2']:.2f} %, max speed "
          f"{r['vmax']:.4f} m/s")
    assert r["l2"] < 0.1
    assert r["vmax"] > r["limit"]
