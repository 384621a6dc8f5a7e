"""The offset test against a sensor offset and a drift on the shipped physical_load C (issue 20: sensor faults).

The toolkit's rig scenario (the paper's rig: actuator lag, computation delay, encoder, Coulomb
friction; the controller initialised at the switch-on, t = 40 s) with a sensor fault from
t = 60 s: a constant offset of the reading, or a drift growing at a constant rate (both as a
fraction of the target's amplitude ``a``), closed with the generated C built for the host, two
builds side by side in the same run:

* ``shipped``: generated/physical_load/double, the offset test on (``OFFSET_MAX = a / 2``, two
  low-pass stages of ``offset_time = 10 / omega`` each, armed when the soft start is over);
* ``test off``: the same design generated with ``--offset-max 0``.

Per fault and build: the time from the fault's start to the FAULT (SENSOR_OFFSET), the tracking
error of the scenario's headline window (last 10 periods) and the largest ``|z - z_d|`` of the
arm after the fault's start (the person's motion, not the reading).  What the figures show: the
RIO is blind to a constant offset (a constant ``z`` moves no neuron's velocity), a drift is a
velocity bias the RIO compensates as if it were motion.

Run: ``.venv/bin/python benchmarks/sensor_offset.py``.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from cpgdesign.codegen import CodegenSettings, generate
from cpgdesign.codegen.discrete import STATUS_BITS
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.verification.run import closed_loop

DESIGN = GENERATED / "physical_load" / "design.json"
AMPLITUDE = 0.39269908169872414  # physical_load's target amplitude, pi / 8 (its design.json target.amplitude)
OMEGA = 1.5707963267948966  # its target frequency, pi / 2
START = 60.0  # s, the fault's start (after the switch-on at 40 s)
#: (label, offset in a, drift in a/s)
FAULTS = (("none", 0.0, 0.0), ("offset 0.1 a", 0.1, 0.0), ("offset 0.3 a", 0.3, 0.0), ("offset 1 a", 1.0, 0.0),
          ("drift 0.5 %/s", 0.0, 0.005), ("drift 1 %/s", 0.0, 0.01), ("drift 3 %/s", 0.0, 0.03))


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="cpgdesign-bench-offset-") as tmp:
        root = Path(tmp)
        dirs = {"shipped": GENERATED / "physical_load" / "double", "test off": root / "off"}
        generate(DESIGN, dirs["test off"], CodegenSettings(offset_max=0.0))
        print("physical_load (double, 1 kHz) on the rig scenario, a sensor fault from t = 60 s")
        print(f"{'fault':<14} | {'build':<8} | {'FAULT after':>11} | {'tracking':>9} | {'max |z - z_d| after':>19}")
        for label, off, drift in FAULTS:
            rig = root / "rig.toml"
            rig.write_text(f"[rig]\nmargins = false\nsensor_offset = {off * AMPLITUDE!r}\n"
                           f"sensor_drift = {drift * AMPLITUDE!r}\nsensor_fault_start = {START!r}\n")
            for build, gendir in dirs.items():
                res, windows = closed_loop(gendir, scenario="rig", rig=rig, build_dir=root / "build" / build)
                fault = np.flatnonzero((res.status & STATUS_BITS["FAULT"]) != 0)
                offset = bool(np.any((res.status & STATUS_BITS["SENSOR_OFFSET"]) != 0))
                after = res.t >= START
                dev = float(np.max(np.abs(res.z[after, 0] - AMPLITUDE * np.sin(OMEGA * res.t[after]))))
                when = (f"{res.t[fault[0]] - START:8.1f} s" + (" O" if offset else "  ")) if fault.size else "—"
                print(f"{label:<14} | {build:<8} | {when:>11} | {windows['last 10 periods']['tracking_error']:9.3g} | "
                      f"{dev / AMPLITUDE:17.3f} a")
    print("O: FAULT with SENSOR_OFFSET; after a FAULT the force ramps to 0 and the person carries the load")
    return 0


if __name__ == "__main__":
    sys.exit(main())
