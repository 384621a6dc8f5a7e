"""The input screen against sensor noise on the shipped physical_load C (issue 20: a screen built for sensors).

The toolkit's rig scenario (the paper's rig: actuator lag, computation delay, encoder, Coulomb
friction) with white noise added to the encoder's reading at 1, 3, 5 and 10 % of the target's
amplitude, closed with the generated C built for the host, three screens side by side in the same run:

* ``shipped``: generated/physical_load/double, the jump test with its noise allowance
  (``dz_noise = 5 sigma``, ``sigma`` the default stated sensor noise, 5 % of the amplitude);
* ``no allowance``: the same design generated with ``--sensor-noise 0``, the screen as it was
  before the allowance (a jump of 6 x the orbit's speed x dt);
* ``screen off``: the same design with ``--dz-max 2 --sensor-noise 0`` (no sample is ever a jump).

Per screen and noise level: the share of samples with INPUT_REJECTED, the FAULT samples, the
tracking error of the scenario's headline window (last 10 periods) and its ratio to the screen
off's (issue 20's targets at 1-5 %: under 1 % rejected, within 1.5 x, no FAULT).

Run: ``.venv/bin/python benchmarks/sensor_noise.py``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cpgdesign.codegen import CodegenSettings, generate
from cpgdesign.codegen.discrete import STATUS_BITS
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.verification.run import closed_loop

NOISE = (0.01, 0.03, 0.05, 0.10)
DESIGN = GENERATED / "physical_load" / "design.json"
AMPLITUDE = 0.39269908169872414  # physical_load's target amplitude, pi / 8 (its design.json target.amplitude)


def _gendirs(root: Path) -> dict[str, Path]:
    out = {"shipped": GENERATED / "physical_load" / "double"}
    for label, settings in (("no allowance", CodegenSettings(sensor_noise=0.0)),
                            ("screen off", CodegenSettings(dz_max=2.0, sensor_noise=0.0))):
        generate(DESIGN, root / label.replace(" ", "_"), settings)
        out[label] = root / label.replace(" ", "_")
    return out


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="cpgdesign-bench-noise-") as tmp:
        root = Path(tmp)
        dirs = _gendirs(root)
        rows = []
        for frac in NOISE:
            rig = root / f"rig_{frac:g}.toml"
            rig.write_text(f"[rig]\nnoise_std = {frac * AMPLITUDE!r}\n")
            row = {"noise": frac}
            for label, gendir in dirs.items():
                tic = time.perf_counter()
                res, windows = closed_loop(gendir, scenario="rig", rig=rig, build_dir=root / "build" / label)
                st = res.status
                row[label] = {"rejected": float(np.mean((st & STATUS_BITS["INPUT_REJECTED"]) != 0)),
                              "fault": int(np.sum((st & STATUS_BITS["FAULT"]) != 0)),
                              "tracking": windows["last 10 periods"]["tracking_error"],
                              "seconds": time.perf_counter() - tic}
            rows.append(row)
    print("physical_load (double, 1 kHz) on the rig scenario, white sensor noise as % of the amplitude")
    print(f"{'noise':>6} | {'screen':<13} | {'rejected':>9} | {'FAULT':>6} | {'tracking':>9} | {'x screen off':>12}"
          f" | {'loop s':>6}")
    for row in rows:
        off = row["screen off"]["tracking"]
        for label in ("shipped", "no allowance", "screen off"):
            r = row[label]
            print(f"{row['noise'] * 100:5.0f}% | {label:<13} | {r['rejected'] * 100:8.2f}% | {r['fault']:6d} | "
                  f"{r['tracking']:9.3g} | {r['tracking'] / off:12.2f} | {r['seconds']:6.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
