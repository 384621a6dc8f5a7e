"""Default output limit of the generated AHO: 2 x the largest orbit force over the plant and its schedule.

Sources of the asserted numbers:

* thesis sec. 3.6.2 (Fig. 3.3): ``m z'' + d z' + k z = u`` with ``(m, d, k) = (1, 2, 4)``
  switching to ``(1, 5, 16)`` at ``t = 30``, ``alpha = 1`` (``design/spec/examples/thesis_fig33.toml``).
  On the natural oscillation ``z = alpha sin(omega_n t)``, ``omega_n = sqrt(k/m)``, the
  plant's inertia and stiffness cancel (``m z'' + k z = 0``), so the force is ``u = d z'``
  with amplitude ``alpha omega_n d``: 1 * 2 * 2 = 4 before the switch, 1 * 4 * 5 = 20
  after it, so the default limit is 2 * 20 = 40 (it was 2 * 4 = 8, from the design orbit alone).
* thesis sec. 3.6.3 (Fig. 3.4): ``M = I``, mode ``e1 = (1, 0, 0)``, ``omega_1 = 3``; with
  ``M = I`` and ``e1`` the first axis the modal transform is the identity, so the
  controller's estimates on the natural oscillation are ``(d, delta) = D[:, 0]`` and the
  force is ``alpha omega_1 D[:, 0]``, largest entry ``alpha omega_1 max_i |D[i, 0]|``.
"""

from __future__ import annotations

import copy
import json
import math

import pytest

from cpgdesign.codegen.controllers import U_MAX_FACTOR, continuous_controller
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design.errors import SpecError


def _doc(example: str) -> dict:
    return json.loads((GENERATED / example / "design.json").read_text())


def _orbit_force_1dof(alpha: float, m: float, d: float, k: float) -> float:
    """Force amplitude on z = alpha sin(omega_n t) of m z'' + d z' + k z = u: u = d z'."""
    return alpha * math.sqrt(k / m) * d


def test_fig33_default_u_max_covers_the_plant_schedule():
    doc = _doc("thesis_fig33")
    alpha = 1.0  # thesis sec. 3.6.2
    entries = [(1.0, 2.0, 4.0), (1.0, 5.0, 16.0)]  # (m, d, k) before and after t = 30
    expected = 2.0 * max(_orbit_force_1dof(alpha, *e) for e in entries)
    assert expected == 40.0
    assert continuous_controller(doc).u_max == pytest.approx(expected, rel=1e-12)
    for real in ("double", "float"):
        manifest = json.loads((GENERATED / "thesis_fig33" / real / "manifest.json").read_text())
        assert manifest["u_max"] == pytest.approx(expected, rel=1e-12)
        header = (GENERATED / "thesis_fig33" / real / "thesis_fig33.h").read_text()
        assert "#define THESIS_FIG33_U_MAX 40.0" in header
        assert "each plant_schedule entry" in header


def test_aho_default_u_max_without_echoed_plant_is_the_design_orbit():
    """Older design.json files (no plant, no plant_schedule) keep 2 x the design orbit's force."""
    doc = _doc("thesis_fig33")
    del doc["plant"], doc["plant_schedule"]
    c = continuous_controller(doc)
    assert c.u_max == pytest.approx(2.0 * _orbit_force_1dof(1.0, 1.0, 2.0, 4.0), rel=1e-12)  # 8
    assert "design orbit" in c.description["u_max"] and "plant_schedule" not in c.description["u_max"]


def test_aho_default_u_max_schedule_entry_with_other_mass():
    """omega_n = sqrt(k/m) and u = d z' for an entry with m != 1: (0.5, 6, 18) -> 1 * 6 * 6 = 36."""
    doc = _doc("thesis_fig33")
    doc["plant_schedule"].append({"t": 45.0, "M": [[0.5]], "D": [[6.0]], "K": [[18.0]]})
    assert continuous_controller(doc).u_max == pytest.approx(2.0 * _orbit_force_1dof(1.0, 0.5, 6.0, 18.0),
                                                             rel=1e-12)


def test_aho_default_u_max_n_dof_schedule():
    doc = _doc("thesis_fig34")
    alpha, omega1 = 1.0, 3.0  # thesis sec. 3.6.3
    D0 = doc["plant"]["D"]
    base = U_MAX_FACTOR * alpha * omega1 * max(abs(r[0]) for r in D0)  # 2 * 3 * 2 = 12
    assert continuous_controller(doc).u_max == pytest.approx(base, rel=1e-12)
    # a damping change that keeps the mode: force alpha omega1 max |D[:, 0]| = 3 * 7
    D1 = copy.deepcopy(D0)
    D1[0][0], D1[1][0], D1[0][1] = 7.0, -1.5, -1.5
    entry = {"t": 10.0, "M": doc["plant"]["M"], "D": D1, "K": doc["plant"]["K"]}
    doc["plant_schedule"] = [entry]
    assert continuous_controller(doc).u_max == pytest.approx(U_MAX_FACTOR * alpha * omega1 * 7.0, rel=1e-12)
    # a stiffness change that couples e1 to the other axes: no natural oscillation of the mode
    K2 = copy.deepcopy(doc["plant"]["K"])
    K2[0][1] = K2[1][0] = 1.0
    doc["plant_schedule"] = [{"t": 10.0, "M": doc["plant"]["M"], "D": D1, "K": K2}]
    c = continuous_controller(doc)
    assert c.u_max == pytest.approx(base, rel=1e-12)
    assert "not counted): plant_schedule[0]" in c.description["u_max"]


@pytest.mark.parametrize("edit, match", [
    (lambda d: d["plant_schedule"][0].update(D=[[1.0, 2.0]]), r"plant_schedule\[0\]\.D: must have shape \(1, 1\)"),
    (lambda d: d["plant_schedule"][0].pop("t"), r"plant_schedule\[0\]\.t: missing"),
    (lambda d: d.update(plant_schedule={"t": 1}), r"plant_schedule: must be an array"),
    (lambda d: d["plant"].update(M=[[0.0]]), r"plant\.M: must be invertible"),
    (lambda d: d["plant"].update(K="x"), r"plant\.K: must be a numeric array"),
])
def test_aho_bad_echoed_plant_is_a_spec_error(edit, match):
    doc = _doc("thesis_fig33")
    edit(doc)
    with pytest.raises(SpecError, match=match):
        continuous_controller(doc, "design.json")
