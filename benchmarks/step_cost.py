"""What the step costs: host time per step, Cortex-M4F text and stack, the current generated C against a baseline.

Issue 22's target for the proof-friendly C (the bounds by comparisons of ``templates/controller.c.j2``): within
10 % of the C before it, on the host's speed and on the Cortex-M4F's size.  For each GENDIR, in the same run:

* **ns/step**: ``<name>_init``, then ``--steps`` calls of ``<name>_step`` on the test signal of the GENDIR's own
  bare-metal example (``<name>_example.c``: each ``z[i]`` the design orbit's amplitude at the design frequency, a
  signal inside the envelope, so the step takes its ordinary path), the inputs computed before the clock starts;
  the controller compiled with the host flags of the generated Makefile (:data:`~cpgdesign.codegen.targets.HOST_FLAGS`,
  ``gcc -O2``) into its own object; the best of ``--repeats`` runs, the two builds run in turn;
* **text**: ``arm-none-eabi-size``'s text (code and constants) of the object that ``make m4`` builds
  (:data:`~cpgdesign.codegen.targets.M4_FLAGS`), and the size of the ``<name>_step`` symbol in it;
* **stack**: the ``-fstack-usage`` figure of ``<name>_step`` in that build.

The plain alternative is the same GENDIR at ``--baseline REV`` (default: the merge base of HEAD and ``main``),
read with ``git archive``.  The last column of each figure is new / baseline.  A line also gives the steps
whose status was not 0 (0 or a few SATURATED samples on the test signal: the step's ordinary path).

Run: ``.venv/bin/python benchmarks/step_cost.py [--baseline REV] [--steps N] [--repeats N] [GENDIR ...]``
(GENDIR as ``physical_load/float``; default every GENDIR of ``generated/``).
"""

from __future__ import annotations

import argparse
import io
import re
import subprocess
import tarfile
import tempfile
from pathlib import Path

from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.codegen.targets import HOST_FLAGS, M4_FLAGS
from cpgdesign.verification.build import read_manifest

ROOT = GENERATED.parent

HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include <math.h>
#include "NAME.h"
static const double amplitude[BIG_NZ] = { AMPLITUDES };
int main(int argc, char **argv)
{
    long n = atol(argv[1]), k;
    int repeats = atoi(argv[2]), r, i, nonzero = 0;
    NAME_real *z = malloc(sizeof(NAME_real) * (size_t)n * BIG_NZ), u[BIG_NZ];
    NAME_state s;
    double best = 1e30, sum = 0.0;
    for (k = 0; k < n; ++k) {  /* the example's read_position, in double then rounded once */
        for (i = 0; i < BIG_NZ; ++i) {
            z[k * BIG_NZ + i] = (NAME_real)(amplitude[i] * sin(OMEGA * (double)k * (double)BIG_DT));
        }
    }
    for (r = 0; r < repeats; ++r) {
        struct timespec t0, t1;
        double ns;
        NAME_init(&s);
        nonzero = 0;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (k = 0; k < n; ++k) {
            nonzero += NAME_step(&s, &z[k * BIG_NZ], u) != 0;
            sum += (double)u[0];
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        ns = ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / (double)n;
        if (ns < best) {
            best = ns;
        }
    }
    printf("%.3f %d %.17g\n", best, nonzero, sum);
    free(z);
    return 0;
}
"""


def example_signal(gendir: Path, name: str) -> tuple[list[str], str]:
    """The amplitudes and omega (C literals) of the test signal of ``<name>_example.c``."""
    text = (gendir / f"{name}_example.c").read_text()
    amp = re.search(r"amplitude\[\w+\] = \{ ([^}]*) \};", text).group(1)
    omega = re.search(r"\)\(([-+0-9.eE]+)f? \* \(", text).group(1)
    return [a.strip().rstrip("f") for a in amp.split(",")], omega


def baseline_tree(rev: str, gendirs: list[str], into: Path) -> Path:
    """The GENDIRs of ``generated/`` at ``rev``, extracted under ``into``."""
    paths = [f"generated/{g}" for g in gendirs]
    tar = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, *paths], capture_output=True,
                         check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        t.extractall(into, filter="data")
    return into / "generated"


def build(gendir: Path, work: Path) -> dict:
    """Host timing binary, M4 object, text, step symbol size and stack of one GENDIR's C."""
    m = read_manifest(gendir)
    name, big = m.name, m.name.upper()
    work.mkdir(parents=True, exist_ok=True)
    amps, omega = example_signal(gendir, name)
    harness = (HARNESS.replace("BIG_", f"{big}_").replace("NAME", name).replace("AMPLITUDES", ", ".join(amps))
               .replace("OMEGA", omega))
    (work / "bench.c").write_text(harness)
    src = gendir / f"{name}.c"
    subprocess.run(["gcc", *HOST_FLAGS.split(), "-c", "-o", str(work / "ctl.o"), str(src)], check=True)
    subprocess.run(["gcc", "-std=gnu99", "-O2", f"-I{gendir}", "-o", str(work / "bench"), str(work / "bench.c"),
                    str(work / "ctl.o"), "-lm"], check=True)
    obj = work / "m4.o"
    subprocess.run(["arm-none-eabi-gcc", *M4_FLAGS.split(), "-fstack-usage", "-c", "-o", str(obj), str(src)],
                   check=True, cwd=work)
    size = subprocess.run(["arm-none-eabi-size", str(obj)], capture_output=True, text=True, check=True).stdout
    nm = subprocess.run(["arm-none-eabi-nm", "-S", str(obj)], capture_output=True, text=True, check=True).stdout
    symbol = re.search(rf"^\w+ (\w+) T {name}_step$", nm, re.M)
    stack = re.search(rf":{name}_step\s+(\d+)", (work / "m4.su").read_text())
    return dict(bench=work / "bench", text=int(size.splitlines()[1].split()[0]), symbol=int(symbol.group(1), 16),
                stack=int(stack.group(1)))


def timed(binary: Path, steps: int, repeats: int) -> tuple[float, int]:
    """(best ns per step, steps with a nonzero status) of one run of a timing binary."""
    out = subprocess.run([str(binary), str(steps), str(repeats)], capture_output=True, text=True, check=True).stdout
    ns, nonzero, _ = out.split()
    return float(ns), int(nonzero)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("gendirs", nargs="*", help="e.g. physical_load/float (default: all of generated/)")
    p.add_argument("--baseline", default=None, help="git revision of the baseline (default: merge-base HEAD main)")
    p.add_argument("--steps", type=int, default=200_000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--rounds", type=int, default=3, help="runs of each binary, taken in turn")
    a = p.parse_args(argv)
    gendirs = a.gendirs or sorted(str(d.relative_to(GENERATED)) for d in GENERATED.glob("*/*")
                                  if (d / "manifest.json").is_file())
    rev = a.baseline or subprocess.run(["git", "-C", str(ROOT), "merge-base", "HEAD", "main"], capture_output=True,
                                       text=True, check=True).stdout.strip()
    print(f"baseline {rev[:12]}; {a.steps} steps, best of {a.repeats} x {a.rounds} runs; ratio = new / baseline")
    print(f"{'GENDIR':<26} {'ns/step base':>12} {'new':>7} {'ratio':>6} | {'text base':>9} {'new':>5} {'ratio':>6} "
          f"| {'step sym base':>13} {'new':>5} | {'stack base':>10} {'new':>4} {'ratio':>6} | nonzero status")
    with tempfile.TemporaryDirectory() as tmp:
        base_root = baseline_tree(rev, gendirs, Path(tmp) / "base")
        for g in gendirs:
            b, n = build(base_root / g, Path(tmp) / "b" / g), build(GENERATED / g, Path(tmp) / "n" / g)
            tb, tn, zb, zn = [], [], 0, 0
            for _ in range(a.rounds):
                ns, zb = timed(b["bench"], a.steps, a.repeats)
                tb.append(ns)
                ns, zn = timed(n["bench"], a.steps, a.repeats)
                tn.append(ns)
            hb, hn = min(tb), min(tn)
            print(f"{g:<26} {hb:12.1f} {hn:7.1f} {hn / hb:6.3f} | {b['text']:9d} {n['text']:5d} "
                  f"{n['text'] / b['text']:6.3f} | {b['symbol']:13d} {n['symbol']:5d} | {b['stack']:10d} "
                  f"{n['stack']:4d} {n['stack'] / b['stack']:6.3f} | {zb} / {zn}")


if __name__ == "__main__":
    main()
