"""The multi-DOF RIO (thesis sec. 2.5, Theorem 3): one RIO per mode, its pieces in one room.

``procedure`` (the design and its ``design.json``), ``modes`` (the per-mode 1-DOF designs), ``orbit``
(the full loop's periodic solution), ``floquet`` (its multipliers against the modes') and ``power``
(the power balance).  The procedure's public names are importable from here as well.
"""

from cpgdesign.design.rio.modal.procedure import *  # noqa: F401,F403
from cpgdesign.design.rio.modal.procedure import __all__  # noqa: F401
