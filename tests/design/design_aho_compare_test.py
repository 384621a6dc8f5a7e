"""AHO (3.17) vs Hebbian learning (3.34) on z = cos(30 t), thesis sec. 3.6.1 / Fig 3.2.

Sources: the thesis's input, gains and initial states (sec. 3.6.1) and its claims: for
(3.34), "the larger the parameter epsilon, the faster the convergence, but the larger the
error in the steady state"; the AHO's error "is zero at convergence".  Horizons are cut
to what epsilon >= 0.8 needs (the full set 0.4..100 runs in ``compare()`` by default).
"""

import numpy as np
from numpy.testing import assert_allclose

from cpgdesign.design.aho import hebbian as C
from cpgdesign.cli.commands.aho import write_comparison


def test_compare_tradeoff_hebbian_vs_aho(tmp_path):
    comp = C.compare(epsilons=(0.8, 1.0, 100.0), t_end=700.0, aho_t_end=20.0)
    aho, e08, e1, e100 = comp.rows
    assert aho.kind == "aho" and [r.epsilon for r in comp.rows[1:]] == [0.8, 1.0, 100.0]
    # Hebbian: faster with larger epsilon ...
    assert e100.convergence_time < e1.convergence_time < e08.convergence_time
    # ... but larger steady-state error (bias and ripple)
    assert abs(e08.steady_error) < abs(e1.steady_error) < abs(e100.steady_error)
    assert e08.ripple < e1.ripple < e100.ripple
    assert e100.time_to_1pct is None  # never within 1% of 30 rad/s
    # AHO: no trade-off, fast and exact
    assert abs(aho.steady_error) < 1e-6 and aho.ripple < 1e-6
    assert aho.time_to_1pct is not None and aho.time_to_1pct < e1.time_to_1pct / 100
    assert_allclose(aho.steady_value, 30.0, rtol=1e-7)
    table = C.format_table(comp)
    assert "Hebbian eps = 100" in table and "never" in table
    paths = write_comparison(comp, tmp_path)
    assert all(p.exists() for p in paths)
    rows = (tmp_path / "hebbian_comparison.csv").read_text().splitlines()
    assert rows[0].startswith("oscillator,epsilon,convergence_time") and len(rows) == 5


def test_learning_figures_on_known_decay():
    t = np.linspace(0, 50, 50001)
    est = 30 + 10 * np.exp(-t / 5) + 0.5  # settles to 30.5 (bias 0.5)
    row = C.learning_figures(t, est, 30.0, "hebbian", 1.0, None)
    assert_allclose(row.steady_error, 0.5, atol=1e-3)
    # within 5% of the initial distance (10) of 30.5: 10 exp(-t/5) <= 0.5 from t = 5 ln 20, plus the
    # half-window lag of the one-period average (pi/30)
    assert_allclose(row.convergence_time, 5 * np.log(20) + np.pi / 30, atol=0.02)
    assert row.time_to_1pct is None  # a bias of 0.5 rad/s is outside 1% of 30 rad/s
