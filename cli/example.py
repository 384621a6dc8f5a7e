"""The main job: every stage of the pipeline on one spec, with a report.

``cpgdesign example [SPEC] [--out DIR]`` runs, on the bundled physical-load
spec by default (the default spec of docs/spec.md: paper Sec. III-C3, model (23)):

1. ``region``: stability region of (17) and its zeta slices -> ``region/``;
2. ``rio conditions``: the averaged polynomial (27) and Routh conditions, as
   text and LaTeX -> ``conditions.txt``, ``conditions.tex``;
3. ``rio design``: the Theorem 2 design procedure -> ``design/``;
4. ``codegen``: the verified design as C99 (double and float) -> ``c/``;
5. ``verify``: the generated C in closed loop with the design's plant and human, on the
   host (double and float) and on an emulated Cortex-M4F (float, QEMU) -> ``verify/``.

``report.md`` at the top of DIR summarises every stage and links the plots.
The exit status is 0 when every stage verified, 3 otherwise.
"""

from __future__ import annotations

import contextlib
import io
from importlib import resources
from pathlib import Path

from cpgdesign.design.documents import ManifestDocument, VerifyDocument, load_design

__all__ = ["default_spec_path", "run_example"]


def default_spec_path() -> Path:
    """The bundled default example: ``physical_load.toml``."""
    return Path(str(resources.files("cpgdesign.design.spec").joinpath("examples/physical_load.toml")))


def _stage_region(spec, out: Path, lines: list) -> int:
    from cpgdesign.design.commands import run_region

    (out / "region").mkdir()
    log = io.StringIO()
    status = run_region(spec, out / "region", log=log)
    lines += ["## 1. Stability region (17) on the (varpi, r) plane", ""]
    lines += [f"    {ln}" for ln in log.getvalue().strip().splitlines()]
    lines += ["", "![region](region/region.png)", "", "![region by zeta](region/region_zeta.png)", ""]
    return status


def _stage_conditions(spec, out: Path, lines: list) -> int:
    from cpgdesign.design.commands import run_conditions

    text, tex = io.StringIO(), io.StringIO()
    status = run_conditions(spec, log=text)
    run_conditions(spec, latex=True, log=tex)
    (out / "conditions.txt").write_text(text.getvalue())
    (out / "conditions.tex").write_text(tex.getvalue())
    evaluated = text.getvalue().split("## Evaluated for", 1)[-1].splitlines()[1:]
    lines += ["## 2. Averaged polynomial (27) and Routh conditions", "",
              "Full derivation in [conditions.txt](conditions.txt) (LaTeX: [conditions.tex](conditions.tex)).", ""]
    lines += [f"    {ln.strip()}" for ln in evaluated if ln.strip()]
    lines.append("")
    return status


def _num(v, fmt: str) -> str:
    return "null" if v is None else format(v, fmt)


def _stage_design(spec, out: Path, lines: list) -> int:
    from cpgdesign.design.rio.design import run_design

    (out / "design").mkdir()
    with contextlib.redirect_stdout(io.StringIO()):
        status = run_design(spec, out / "design")
    doc = load_design(out / "design" / "design.json")
    p = doc.params
    lines += ["## 3. RIO design (Theorem 2 procedure)", "",
              "Full report: [design/report.md](design/report.md); design: [design/design.json](design/design.json).", "",
              "| g | h | mu | varpi | delta | kappa | zeta | floquet_max | verified |",
              "|---|---|---|---|---|---|---|---|---|",
              f"| {p.g:.6g} | {p.h:g} | {p.mu:g} | {p.varpi:g} | {p.delta:g} | {doc.kappa:.6g} "
              f"| {doc.zeta:.3g} | {_num(doc.floquet_max, '.4g')} | {doc.verified} |", "",
              "Conditions: " + ", ".join(f"{k} {'ok' if v else 'FAILS'}" for k, v in doc.conditions.items()), "",
              "![zeta scan](design/zeta_scan.png)", "", "![floquet](design/floquet.png)", "",
              "![orbit](design/orbit.png)", ""]
    return status


def _stage_codegen(spec, out: Path, lines: list) -> int:
    from cpgdesign.codegen.generate import generate
    from cpgdesign.codegen.settings import CodegenSettings

    lines += ["## 4. Generated C (C API of docs/c_api.md)", "",
              "| build | files | sample time | RK4 substeps | u_max |", "|---|---|---|---|---|"]
    for real in ("double", "float"):
        target = out / "c" / real
        target.mkdir(parents=True)
        written = generate(out / "design" / "design.json", target, CodegenSettings(real=real))
        man = ManifestDocument.read(target / ManifestDocument.FILE)
        files = ", ".join(f"[{p.name}](c/{real}/{p.name})" for p in written)
        lines.append(f"| {real} | {files} | {man.dt:g} s | {man.substeps} | {man.u_max:.6g} |")
    lines.append("")
    return 0


def _stage_verify(spec, out: Path, lines: list) -> int:
    import shutil

    from cpgdesign.verification.commands import run_verify

    runs = [("double", "host"), ("float", "host")]
    if shutil.which("qemu-system-arm") and shutil.which("arm-none-eabi-gcc"):
        runs.append(("float", "qemu-cortex-m4"))
    else:
        lines += ["QEMU / arm-none-eabi-gcc not installed (tools/setup.sh installs them): Cortex-M4F run skipped.", ""]
    lines += ["## 5. Verification of the generated C (closed loop with the design's plant and human)", "",
              "| build | target | pass | max_rel_error | discretization_error | tracking_error | effort_ratio |",
              "|---|---|---|---|---|---|---|"]
    status = 0
    for real, target in runs:
        where = out / "verify" / f"{real}_{target}"
        where.mkdir(parents=True)
        with contextlib.redirect_stderr(io.StringIO()):
            st = run_verify(out / "c" / real, where, target=target)
        status = max(status, st)
        r = VerifyDocument.read(where / VerifyDocument.FILE)
        cell = lambda v: _num(v, ".3g")  # noqa: E731
        lines.append(f"| {real} | {target} | {'yes' if r.passed else '**NO**'} | {cell(r.max_rel_error)} | "
                     f"{cell(r.discretization_error)} | {cell(r.tracking_error)} | {cell(r.effort_ratio)} |")
    lines += ["", "Plots: " + ", ".join(f"[{r}_{t}](verify/{r}_{t}/verify.png)" for r, t in runs), "",
              "![verification](verify/float_" + runs[-1][1] + "/verify.png)", ""]
    return status


def run_example(spec, out_dir: Path) -> int:
    """Run every available stage on ``spec`` into ``out_dir`` and write ``report.md``.

    Returns
    -------
    int
        0 when every stage verified, 3 otherwise.
    """
    out = Path(out_dir)
    lines = [f"# cpgdesign report: {spec.name}", "", f"Spec: `{spec.source}`", ""]
    statuses = {}
    stages = (("region", _stage_region), ("conditions", _stage_conditions), ("design", _stage_design),
              ("codegen", _stage_codegen), ("verify", _stage_verify))
    for name, stage in stages:
        if name in ("codegen", "verify") and statuses["design"] != 0:
            lines += [f"## {name}", "", "Skipped: the design is not verified.", ""]
            statuses[name] = 3
            continue
        statuses[name] = stage(spec, out, lines)
    verdict = all(s == 0 for s in statuses.values())
    lines.insert(4, "**Verdict:** " + ("all stages verified." if verdict else "NOT verified: " + ", ".join(
        n for n, s in statuses.items() if s != 0) + ".") + "\n")
    (out / "report.md").write_text("\n".join(lines))
    print(f"{spec.name}: " + ", ".join(f"{n} {'ok' if s == 0 else 'NOT verified'}" for n, s in statuses.items()))
    return 0 if verdict else 3
