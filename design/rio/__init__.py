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
from cpgdesign.design.models.modal import (
    ModalPlant,
    modal_decomposition,
)
from cpgdesign.design.models.rio_modal import (
    rio_multi_function,
    closed_loop_multi_function,
)
from cpgdesign.design.rio.modal.modes import (
    MODE_PARAMS,
    ModalTarget,
    modal_targets,
    mode_parameters,
    ModeDesign,
    design_mode,
)
from cpgdesign.design.rio.modal.orbit import (
    MultiOrbit,
    multi_orbit,
    Simulation,
    simulate_multi,
)
from cpgdesign.design.rio.modal.floquet import (
    full_floquet,
    match_multipliers,
)
from cpgdesign.design.rio.modal.power import (
    PowerCheck,
    power_check,
)
from cpgdesign.design.rio.modal.procedure import (
    RIOMultiDesign,
    design_multi,
)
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
    "MODE_PARAMS",
    "ModalPlant",
    "modal_decomposition",
    "ModalTarget",
    "modal_targets",
    "mode_parameters",
    "ModeDesign",
    "design_mode",
    "rio_multi_function",
    "closed_loop_multi_function",
    "MultiOrbit",
    "multi_orbit",
    "full_floquet",
    "match_multipliers",
    "Simulation",
    "simulate_multi",
    "PowerCheck",
    "power_check",
    "RIOMultiDesign",
    "design_multi",
    "SWEEP_PARAMS",
    "SWEEP_COLUMNS",
    "RIOSweep",
    "rio_sweep",
    "sweep_from_spec",
]
