"""``identify plant`` by output error: 5 % output noise, intervals on m, d, k, and the refusal of what a record cannot resolve.

Ground truth: plant (1) simulated here with scipy ``solve_ivp`` (DOP853) under the
exponential chirp of tests/design/design_identify_test.py (``_plant_csv``: 2 pi / 50 to
50 rad/s over 50 s, non-uniform 0.5..1.5 ms steps), output noise 5 % of the
output's standard deviation; and, for a record that cannot resolve (m, d, k), a
single sinusoid recorded only after its transient has died out (20 s after the
start: the stiff plant's free response has decayed by e^-25), where the data
hold one complex gain, two numbers for three parameters.
"""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cpgdesign.cli.commands.identify import run_identify_plant
from design_identify_test import _plant_csv, _write_csv

NOISE = 0.05


@pytest.mark.parametrize("mdk, output, seed", [
    ((2.0, 5.0, 16.0), "z", 2),       # the IV4 start is off by 88 % on m (m = 0.237): output error corrects it
    ((1.18, 25.8, 0.0), "zdot", 1),   # the paper's model (23), no spring
])
def test_five_percent_noise_accepted_within_five_percent(tmp_path, mdk, output, seed):
    """Exit 0; m, d, k within 5 % (k = 0: its 2-SE interval holds 0 and is narrow against d w over the band);
    the errors within 3 standard errors; the held-out blocks are predicted.

    Measured (these seeds): m, d, k within 0.1 % (k = 16) and k <= 0.004 for k = 0; errors of
    0.3..2.5 SE (model (23)'s d: 25.784 +- 0.0063); over 4 seeds of each plant at 5 % noise the
    largest error was 0.6 %.
    """
    csv = _plant_csv(tmp_path / "p.csv", *mdk, output, NOISE, seed)
    status = run_identify_plant(csv, tmp_path / "out")
    doc = json.loads((tmp_path / "out" / "identified.json").read_text())
    assert status == 0, doc["failed"]
    assert doc["estimator"].startswith("output error")
    truth = dict(zip("mdk", mdk))
    se = doc["output_error"]["stderr"]
    for k, v in truth.items():
        lo, hi = doc["intervals"][k]
        assert hi - lo <= 4 * se[k] * (1 + 1e-12)          # estimate +- 2 SE (clipped at 0 for k)
        assert abs(doc[k] - v) <= 3 * se[k], (k, doc[k], v, se[k])
        if v > 0:
            assert doc[k] == pytest.approx(v, rel=0.05)
        else:
            assert hi < 0.01 * truth["d"] * doc["fit"]["band"][0]
    assert doc["output_error"]["holdout"]["r2"] > 0.9
    assert doc["output_error"]["residual"]["ljung_box_p"] > 1e-5
    plant = tomllib.loads((tmp_path / "out" / "plant.toml").read_text())["plant"]
    assert plant == {"m": doc["m"], "d": doc["d"], "k": doc["k"]}


def _steady_sine_csv(path, output, seed, m=2.0, d=5.0, k=16.0, w=3.0, skip=20.0, T=40.0):
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.0005, 0.0015, 50000)])
    t = t[t <= T]

    def u(tt):
        return 10.0 * np.sin(w * tt)

    sol = solve_ivp(lambda tt, x: [x[1], (u(tt) - d * x[1] - k * x[0]) / m], (0.0, t[-1]), [0.0, 0.0], t_eval=t,
                    method="DOP853", rtol=1e-10, atol=1e-12, max_step=0.002)
    y = sol.y[1] if output == "zdot" else sol.y[0]
    y = y + NOISE * np.std(y) * rng.standard_normal(t.size)
    keep = t >= skip
    return _write_csv(path, ["t", "u_total", output], [t[keep] - skip, u(t[keep]), y[keep]])


@pytest.mark.parametrize("output", ["z", "zdot"])
def test_single_frequency_record_is_refused_with_the_reason(tmp_path, output, capsys):
    """A steady sinusoid determines k - m w^2 and d only: exit 3, a one-line reason per failure, no [plant] table."""
    csv = _steady_sine_csv(tmp_path / "s.csv", output, 1)
    status = run_identify_plant(csv, tmp_path / "out")
    out = capsys.readouterr().out
    doc = json.loads((tmp_path / "out" / "identified.json").read_text())
    assert status == 3
    assert not doc["accepted"] and doc["failed"]
    assert all(("not resolved" in f) or ("does not resolve" in f) or ("cannot separate" in f)
               for f in doc["failed"] if "white" not in f and "R^2" not in f), doc["failed"]
    assert any(("resolve" in f) or ("separate" in f) for f in doc["failed"])
    assert "NOT accepted" in out
    assert "plant" not in tomllib.loads((tmp_path / "out" / "plant.toml").read_text())
