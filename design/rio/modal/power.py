"""The human power balance after Theorem 3 on the periodic solution of the n-DOF RIO loop.

Notes
-----
The power identity after Theorem 3 is printed in the thesis as
``z_d'^T v_o - z_d'^T v_Delta = z_d'^T Delta z_d``; from the definitions
``v_o - v_Delta = Delta z_d'`` it is ``z_d'^T Delta z_d'`` (velocity on both
sides), which is ``>= 0`` because ``Delta = M E nabla E' M`` is positive
semidefinite.  The printed form ``z_d'^T Delta z_d`` has zero mean over a
period and changes sign; :func:`power_check` reports both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from cpgdesign.design.rio.modal.modes import mode_arrays
from cpgdesign.design.rio.modal.orbit import MultiOrbit, multi_orbit

if TYPE_CHECKING:
    from cpgdesign.design.rio.modal.procedure import RIOMultiDesign

__all__ = ["PowerCheck", "power_check"]


@dataclass(frozen=True)
class PowerCheck:
    """Human power with and without the RIO (thesis after Theorem 3), sampled over one period.

    Attributes
    ----------
    t : ndarray
        Grid over one period.
    p_open : ndarray
        ``z_d'^T v_o``: human power without assistance.
    p_linear : ndarray
        ``z_d'^T v_Delta``: with the linear limit ``u = Delta z'``.
    saved_linear : ndarray
        ``z_d'^T v_o - z_d'^T v_Delta`` (must be ``>= 0``).
    identity : ndarray
        ``z_d'^T Delta z_d'`` (equals ``saved_linear``).
    printed : ndarray
        ``z_d'^T Delta z_d`` as printed in the thesis (zero mean, changes sign).
    p_rio : ndarray
        ``z_d'^T u_d`` with the actual RIO output on the periodic solution.
    identity_defect : float
        ``max |saved_linear - identity|`` relative to ``max |identity|``.
    """

    t: np.ndarray
    p_open: np.ndarray
    p_linear: np.ndarray
    saved_linear: np.ndarray
    identity: np.ndarray
    printed: np.ndarray
    p_rio: np.ndarray
    identity_defect: float

    @property
    def inequality_holds(self) -> bool:
        """``z_d'^T v_o - z_d'^T v_Delta >= 0`` at every sample (to rounding)."""
        tol = 1e-12 * max(1.0, float(np.max(np.abs(self.identity))))
        return bool(np.min(self.saved_linear) >= -tol)

    @property
    def mean_rio(self) -> float:
        """Mean ``z_d'^T u_d`` over a period (> 0: the RIO supplies power)."""
        return float(np.mean(self.p_rio))

    @property
    def mean_linear(self) -> float:
        """Mean ``z_d'^T Delta z_d'`` over a period."""
        return float(np.mean(self.identity))

    @property
    def mean_open(self) -> float:
        """Mean human power without assistance, ``z_d'^T v_o``."""
        return float(np.mean(self.p_open))

    def summary(self) -> dict:
        """JSON-ready means and extremes."""
        return dict(mean_open=self.mean_open, mean_linear_saved=self.mean_linear, mean_rio=self.mean_rio,
                    mean_human_with_rio=float(np.mean(self.p_open - self.p_rio)),
                    min_saved_linear=float(np.min(self.saved_linear)), identity_defect=self.identity_defect,
                    printed_min=float(np.min(self.printed)), printed_max=float(np.max(self.printed)),
                    inequality_holds=self.inequality_holds, over_compensation=self.over_compensation)

    @property
    def over_compensation(self) -> bool:
        """The mean human power with the RIO is negative: the robot does net work on the person's hand."""
        return bool(np.mean(self.p_open - self.p_rio) < 0)


def power_check(design: "RIOMultiDesign", orbit: MultiOrbit | None = None) -> PowerCheck:
    """Evaluate the power balance after Theorem 3 on the periodic solution's grid.

    ``v_o = M z_d'' + D z_d' + K z_d`` (2.23), ``v_Delta = M z_d'' + (D - Delta) z_d' + K z_d``
    with ``Delta = M E nabla E' M``; ``u_d`` the RIO output on ``x_d``.

    Parameters
    ----------
    design : RIOMultiDesign
    orbit : MultiOrbit, optional
        ``multi_orbit(design)`` if not given.

    Returns
    -------
    PowerCheck
    """
    orbit = orbit or multi_orbit(design)
    mp = design.modal
    w = design.target.omega
    t = orbit.t[:-1]
    arg = w * t[:, None] + design.target_phase
    a = design.target_amplitude
    zd, zdot, zddot = a * np.sin(arg), a * w * np.cos(arg), -a * w**2 * np.sin(arg)
    Delta = mp.delta_matrix(mode_arrays(design.modes)["delta"])
    v_o = zddot @ mp.M.T + zdot @ mp.D.T + zd @ mp.K.T
    v_D = zddot @ mp.M.T + zdot @ (mp.D - Delta).T + zd @ mp.K.T
    p_open = np.einsum("ij,ij->i", zdot, v_o)
    p_lin = np.einsum("ij,ij->i", zdot, v_D)
    ident = np.einsum("ij,jk,ik->i", zdot, Delta, zdot)
    printed = np.einsum("ij,jk,ik->i", zdot, Delta, zd)
    p_rio = np.einsum("ij,ij->i", zdot, orbit.u[:-1])
    saved = p_open - p_lin
    defect = float(np.max(np.abs(saved - ident)) / max(float(np.max(np.abs(ident))), 1e-300))
    return PowerCheck(t=t, p_open=p_open, p_linear=p_lin, saved_linear=saved, identity=ident, printed=printed,
                      p_rio=p_rio, identity_defect=defect)
