"""RIO design procedures: Theorem 2 (1-DOF), h sweeps, Floquet grids, Theorem 3 (n-DOF, modal).
"""

from cpgdesign.design.rio.design import (
    DesignOptions,
    HChoice,
    RIODesign,
    CONDITIONS,
    pick_mu,
    h_candidates,
    theorem1_error,
    pick_h,
    floquet_tolerance,
    design_rio,
    format_report,
)
from cpgdesign.design.rio.grid import (
    FloquetRegion,
    floquet_region,
    DEFAULT_H_FACTORS,
    AGREEMENT_CLASSES,
)
from cpgdesign.design.rio.modal import procedure as _modal
from cpgdesign.design.rio.modal.procedure import *  # noqa: F401,F403 - the modal room's names, its __all__
from cpgdesign.design.rio.sweep import (
    SWEEP_PARAMS,
    SWEEP_COLUMNS,
    RIOSweep,
    rio_sweep,
    sweep_from_spec,
)

__all__ = [
    "DesignOptions",
    "HChoice",
    "RIODesign",
    "CONDITIONS",
    "pick_mu",
    "h_candidates",
    "theorem1_error",
    "pick_h",
    "floquet_tolerance",
    "design_rio",
    "format_report",
    "FloquetRegion",
    "floquet_region",
    "DEFAULT_H_FACTORS",
    "AGREEMENT_CLASSES",
    "SWEEP_PARAMS",
    "SWEEP_COLUMNS",
    "RIOSweep",
    "rio_sweep",
    "sweep_from_spec",
    *_modal.__all__,  # Theorem 3 (n DOF, modal): design/rio/modal/procedure.py names them
]
