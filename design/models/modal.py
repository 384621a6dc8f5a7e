"""The one modal basis of an n-DOF plant ``M z'' + D z' + K z = f``, shared by the RIO and the AHO.

Both n-DOF controllers work in modal coordinates of ``(M, K)``:

* the multi-DOF RIO (thesis 2.21-2.28, Theorem 3) multiplexes one RIO per mode through
  ``z_m = E' M z`` and ``u = M E u_m`` (2.26), which needs all modes and Rayleigh damping
  ``D = rho K`` (:func:`modal_decomposition`, :class:`ModalPlant`);
* the AHO entrainment controller (3.26)-(3.28) entrains one mode ``e1`` and needs only an
  ``M``-orthonormal frame ``[e1, E2]`` around it
  (:func:`cpgdesign.design.models.aho.modal_transform`, which builds that frame with
  :func:`m_orthonormal_frame` from a column of this basis, or from a given mode shape).

Both start from :func:`modal_basis`, the only generalised eigen-decomposition of
``(K, M)`` in the design layer: through the Cholesky factor ``M = L L'``,
``L^{-1} K L^{-T} = V diag(omega^2) V'`` (``numpy.linalg.eigh``, increasing ``omega``)
and ``E = L^{-T} V``, so ``E' M E = I`` and ``E' K E = diag(omega^2)``.  Each mode shape
is signed so that its largest-magnitude entry is positive (LAPACK's sign is arbitrary).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from cpgdesign.design.errors import SpecError

__all__ = [
    "RAYLEIGH_RTOL",
    "ModalBasis",
    "modal_basis",
    "m_orthonormal_frame",
    "ModalPlant",
    "modal_decomposition",
]

#: Relative Frobenius residual ``|D - rho K| / |D|`` up to which D counts as Rayleigh.
RAYLEIGH_RTOL = 1e-8


@dataclass(frozen=True)
class ModalBasis:
    """Mode shapes and natural frequencies of ``(M, K)``.

    Attributes
    ----------
    M, K : ndarray, shape (n, n)
        Mass and stiffness.
    E : ndarray, shape (n, n)
        Mode shapes ``[e_1 .. e_n]`` by increasing frequency, ``E' M E = I``,
        ``E' K E = diag(omega^2)``, the largest-magnitude entry of each column positive.
    omega : ndarray, shape (n,)
        Undamped natural frequencies, increasing.
    """

    M: np.ndarray
    K: np.ndarray
    E: np.ndarray
    omega: np.ndarray

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return self.E.shape[0]

    @property
    def t_in(self) -> np.ndarray:
        """``E^{-1} = E' M``: physical to modal positions (2.26a)."""
        return self.E.T @ self.M

    @property
    def t_out(self) -> np.ndarray:
        """``M E``: modal to physical forces (2.26a)."""
        return self.M @ self.E

    def nearest_mode(self, omega: float) -> int:
        """Index of the mode whose natural frequency is nearest ``omega``."""
        return int(np.argmin(np.abs(self.omega - omega)))


def modal_basis(M, K, *, where: str = "[plant]", purpose: str = "") -> ModalBasis:
    """The modal basis of ``(M, K)`` (see the module docstring for the construction).

    Parameters
    ----------
    M, K : array_like, shape (n, n)
        Symmetric positive definite.
    where : str
        Table named in messages.
    purpose : str
        Appended to the message on a ``K`` that is not positive definite
        (e.g. ``" for the multi-DOF RIO (thesis 2.21)"``).

    Returns
    -------
    ModalBasis

    Raises
    ------
    SpecError
        ``M`` or ``K`` not positive definite (names the field).
    """
    M, K = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (M, K))
    n = M.shape[0]
    try:
        L = np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        raise SpecError(f"{where}.M: must be symmetric positive definite") from None
    Linv = np.linalg.inv(L)
    lam, V = np.linalg.eigh(Linv @ K @ Linv.T)
    scale = max(float(np.max(np.abs(lam))), 1e-300)
    if lam.min() <= 1e-12 * scale:
        raise SpecError(f"{where}.K: must be positive definite{purpose}: "
                        f"smallest eigenvalue of M^-1 K is {lam.min():.3g}")
    E = Linv.T @ V
    E = E * np.sign(E[np.argmax(np.abs(E), axis=0), np.arange(n)])
    return ModalBasis(M=M, K=K, E=E, omega=np.sqrt(lam))


def m_orthonormal_frame(M, e1) -> np.ndarray:
    """``E = [e1, E2]`` with ``E' M E = I``: ``e1`` and the Gram-Schmidt of the coordinate axes.

    ``E2`` is the Gram-Schmidt orthonormalisation, in the ``M`` inner product, of the
    coordinate axes after removing ``e1`` (two passes; an axis that is numerically in the
    span so far is skipped).  Any ``M``-orthonormal complement of ``e1`` satisfies the
    AHO's (3.26); this one gives ``E = I`` when ``M = I`` and ``e1`` is the first axis, as
    in thesis sec. 3.6.3.

    Parameters
    ----------
    M : ndarray, shape (n, n)
        Symmetric positive definite.
    e1 : ndarray, shape (n,)
        First column, with ``e1' M e1 = 1``.

    Returns
    -------
    ndarray, shape (n, n)
    """
    n = M.shape[0]
    cols = [e1]
    for i in range(n):
        v = np.eye(n)[:, i]
        for _ in range(2):
            for c in cols:
                v = v - (c @ M @ v) * c
        nv = np.sqrt(v @ M @ v)
        if nv > 1e-8 and len(cols) < n:
            cols.append(v / nv)
    return np.column_stack(cols)


@dataclass(frozen=True)
class ModalPlant(ModalBasis):
    """Modal decomposition of a Rayleigh-damped plant (thesis 2.25): the modal basis and ``D = rho K``.

    A :class:`ModalBasis` (``M``, ``K``, ``E``, ``omega``, ``t_in``, ``t_out``) with the damping.

    Attributes
    ----------
    D : ndarray, shape (n, n)
        The damping of (2.21).
    rho : float
        Rayleigh coefficient, ``D = rho K``.
    rayleigh_residual : float
        ``|D - rho K|_F / |D|_F`` of the least-squares ``rho``.
    """

    D: np.ndarray
    rho: float
    rayleigh_residual: float

    @property
    def modal_damping(self) -> np.ndarray:
        """``d_i = rho omega_i^2`` of (2.25)."""
        return self.rho * self.omega**2

    def delta_matrix(self, delta) -> np.ndarray:
        """``Delta = M E nabla E' M`` with ``nabla = diag(delta)``: the linear limit ``u = Delta z'``."""
        return self.t_out @ np.diag(np.broadcast_to(np.asarray(delta, float), (self.n,))) @ self.t_in


def modal_decomposition(M, D, K, *, rtol: float = RAYLEIGH_RTOL, where: str = "[plant]") -> ModalPlant:
    """Modal basis of ``(M, K)`` (:func:`modal_basis`, the same arrays) and the Rayleigh check ``D = rho K``.

    ``rho`` is the least-squares fit ``<D, K>_F / <K, K>_F``.

    Parameters
    ----------
    M, D, K : array_like, shape (n, n)
        Symmetric; ``M`` and ``K`` positive definite, ``D = rho K`` with ``rho > 0``.
    rtol : float
        Largest relative residual ``|D - rho K|_F / |D|_F`` accepted.
    where : str
        Table named in messages.

    Returns
    -------
    ModalPlant

    Raises
    ------
    SpecError
        ``M`` or ``K`` not positive definite, ``D`` not Rayleigh or ``rho <= 0`` (names the field).
    """
    basis = modal_basis(M, K, where=where, purpose=" for the multi-DOF RIO (thesis 2.21)")
    D = np.atleast_2d(np.asarray(D, dtype=float))
    K = basis.K
    rho = float(np.sum(D * K)) / float(np.sum(K * K))
    dn = float(np.linalg.norm(D))
    resid = float(np.linalg.norm(D - rho * K)) / dn if dn > 0 else 0.0
    if not resid <= rtol:
        raise SpecError(f"{where}.D: D is not Rayleigh (D = rho K): residual |D - rho K|/|D| = {resid:.3g} "
                        f"with least-squares rho = {rho:.6g} (tolerance {rtol:g})")
    if not rho > 0:
        raise SpecError(f"{where}.D: Rayleigh coefficient rho must be > 0 (D = rho K, got rho = {rho:.6g})")
    return ModalPlant(**{f.name: getattr(basis, f.name) for f in fields(ModalBasis)}, D=D, rho=rho,
                      rayleigh_residual=resid)
