"""Still water in a tank: the issue's hydrostatic acceptance test, and the paper's choices.

Acceptance (from the issue): a tank of at least 20 x 20 fluid particles, 1 s or more of
physical time; the time-mean pressure profile within 5 % (relative L2) of
``rho g (H - y)``; no particle leaves the tank; the maximum fluid speed stays below
``0.02 sqrt(g H)`` (0.028 m/s for H = 0.2 m).
"""

import pytest

from mpsflow.analysis.still_water import run_tank


def test_hydrostatic_tank_stays_still():
    # 20 x 20 fluid particles (d0 = 1 cm, H = W = 0.2 m), 1 s, case defaults (the
    # free-surface remedy, dt <= 1 ms); time mean over 0.5-1 s of each particle's
    # pressure against rho g (H - y) at its mean height
    r = run_tank(end_time=1.0)
    print(f"\nhydrostatic 20x20, 1 s: pressure L2 error {100 * r['l2']:.2f} %, max speed "
          f"{r['vmax']:.4f} m/s at t = {r['vmax_t']:.3f} s (limit {r['limit']:.4f}), "
          f"{r['steps']} steps")
    assert r["fluid"] >= 400
    assert r["outside"] == 0
    assert r["l2"] < 0.05
    assert r["vmax"] < r["limit"]


@pytest.mark.validation
def test_paper_choices_do_not_keep_still_water_still():
    # the paper's choices (number-density source, minimum-pressure gradient over the
    # whole kernel, all walls in the gradient) at the same step: the pressure is right
    # on average but the tank does not stay still (measured 0.3 m/s within 1 s)
    r = run_tank(end_time=1.0, scheme="gotoh-1999")
    print(f"\npaper's choices: pressure L2 error {100 * r['l2']:.2f} %, max speed "
          f"{r['vmax']:.4f} m/s")
    assert r["l2"] < 0.1
    assert r["vmax"] > r["limit"]
