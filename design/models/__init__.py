"""CasADi models: plant (1), human (6), RIO (7)-(8) and the closed loop (13); the modal basis of an
n-DOF plant and the multi-DOF RIO (2.26) on it; the AHO of thesis ch. 3.
"""

from cpgdesign.design.models.aho import (
    OscillatorModel,
    ControllerModel,
    LoopModel,
    HebbianModel,
    ModalTransform,
    adaptive_oscillator,
    entrainment_controller,
    entrainment_loop,
    EntrainmentTarget,
    entrainment_target,
    hebbian_oscillator,
    modal_transform,
    oscillator_state_names,
    controller_state_names,
)
from cpgdesign.design.models.modal import (
    RAYLEIGH_RTOL,
    ModalBasis,
    modal_basis,
    m_orthonormal_frame,
    ModalPlant,
    modal_decomposition,
)
from cpgdesign.design.models.schedule import (
    PlantPhase,
    as_phases,
)
from cpgdesign.design.models.rio_modal import (
    rio_multi_function,
    closed_loop_multi_function,
)
from cpgdesign.design.models.rio import (
    PLANT_PARAMS,
    HUMAN_PARAMS,
    RIO_PARAMS,
    psi,
    plant_function,
    human_function,
    rio_core_function,
    rio_function,
    rio_scalar_function,
    closed_loop_function,
    closed_loop_split,
    L_VECTOR,
)

__all__ = [
    "PlantPhase",
    "as_phases",
    "OscillatorModel",
    "ControllerModel",
    "LoopModel",
    "HebbianModel",
    "ModalTransform",
    "adaptive_oscillator",
    "entrainment_controller",
    "entrainment_loop",
    "EntrainmentTarget",
    "entrainment_target",
    "hebbian_oscillator",
    "modal_transform",
    "oscillator_state_names",
    "controller_state_names",
    "RAYLEIGH_RTOL",
    "ModalBasis",
    "modal_basis",
    "m_orthonormal_frame",
    "ModalPlant",
    "modal_decomposition",
    "rio_multi_function",
    "closed_loop_multi_function",
    "PLANT_PARAMS",
    "HUMAN_PARAMS",
    "RIO_PARAMS",
    "psi",
    "plant_function",
    "human_function",
    "rio_core_function",
    "rio_function",
    "rio_scalar_function",
    "closed_loop_function",
    "closed_loop_split",
    "L_VECTOR",
]
