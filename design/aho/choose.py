"""The AHO gains and initial estimates a spec leaves out, chosen by stated rules (thesis Theorems 4-6).

``[aho]`` needs only ``mode`` and ``amplitude``.  Every gain left out (``mu, gamma, eta,
kappa`` and, for ``n`` DOF, ``zeta``), the default initial state of the simulation and its
horizon are chosen here from the plant's natural frequency, its damping and the amplitude,
so a load at any scale gets gains of the same dimensionless size.  A value the spec gives is
held fixed.  :func:`choose_aho` returns the gains and a ``choices`` record (value, source
``"spec"`` or ``"picked"``, why) that ``design.json`` and ``summary.json`` carry.

Entrainment (Theorems 5, 6)
---------------------------
Write the loop in the controller's coordinates ``z = t_in q`` (``t_in = 1`` for one DOF,
``E' M`` for ``n`` DOF): ``z'' + D_z z' + K_z z = G u``.  The entrained mode has
``omega = sqrt(K_z[0, 0])`` (``sqrt(k/m)`` for one DOF), the damping estimate ``y2`` converges
to ``d = m_e D_z[0, 0]`` with ``m_e = 1 / G[0, 0]`` (``m`` for one DOF, 1 for the modal
coordinates of (3.26)), and its damping ratio is ``zeta_p = D_z[0, 0] / (2 omega)``.  In the
time ``tau = omega t`` and the states ``z / alpha``, ``x / alpha``, ``y1 / omega``,
``y2 / (m_e omega)`` the loop (3.19) + (3.21) depends on ``zeta_p`` and on the dimensionless
gains only::

    mu^ = mu alpha^2 / omega,     gamma^ = gamma / omega,
    eta^ = eta alpha^2 / omega^2, kappa^ = kappa alpha^2 / (m_e omega^2).

Lemma 1 splits the linearisation about (3.22) into fast states (the amplitude ``r`` and the
tracking errors ``e1, e2``) and slow states (the estimates).

* **Fast rate.**  ``A1`` of Theorem 5 is block triangular: the amplitude decays at
  ``2 mu alpha^2`` and the errors at the plant's own rate, ``rho_p omega`` with
  ``rho_p = min(-Re lambda) / omega`` over the eigenvalues ``lambda`` of
  ``[[0, I], [-K_z, -D_z]]`` (one DOF: ``rho_p = zeta_p`` when ``zeta_p <= 1``, else
  ``zeta_p - sqrt(zeta_p^2 - 1)``).
* **Slow rates.**  Theorem 5's averaged matrix ``B = -(T/2) diag(2 eta~/d, kappa~/(omega d))``
  with ``eps (eta~, kappa~) = (eta alpha^2, 2 kappa alpha^2 omega)`` (the factor 2 of the
  (1, 1) entry, which the printed proof drops, is derived in ``tests/design/design_aho_lemma_test.py``)
  gives, per unit time and with the mass put back (``d -> d/m``, ``kappa -> kappa/m``), the
  rates ``lambda_1 = eta alpha^2 m_e / d`` of the frequency estimate and
  ``lambda_2 = kappa alpha^2 / d`` of the damping estimate; in ``tau`` units
  ``lambda_1^ = eta^ / (2 zeta_p)`` and ``lambda_2^ = kappa^ / (2 zeta_p)``.

The rules, with :data:`RATE_FRACTION` ``c = 0.3``, :data:`FAST_CAP` ``0.5`` and
:data:`DRIFT_FRACTION` ``f = 1/4``:

1. the damping estimate's rate is ``lambda^ = c min(rho_p, 1/2)``: a fixed fraction of the
   slowest fast rate, as Lemma 1 asks (``eps`` small against ``A1``), and at most
   ``0.15 omega`` so that the estimates move little over one period (the averaging behind
   ``B``); the frequency estimate's rate is ``2 lambda^`` (it must win the race of rule 3):
   ``eta = 4 zeta_p lambda^ omega^2 / alpha^2``, ``kappa = 2 zeta_p lambda^ m_e omega^2 / alpha^2``;
2. ``mu = omega / alpha^2`` (``mu^ = 1``): the amplitude rate ``2 mu alpha^2 = 2 omega`` is
   at least twice the fastest plant rate (``rho_p <= 1``), so ``r`` stays a fast state
   (the thesis's Fig. 3.3 gains have ``mu^ = 1`` on their first plant);
3. ``gamma = omega min(rho_p, f / (4 zeta_p))``.  Before the plant moves (``z ~ 0``) the
   oscillator keeps its amplitude against the ``-gamma x1`` term with ``sigma ~ gamma/2``,
   so ``<x1 x2> = <sigma x2^2> / y1 ~ gamma alpha^2 / (4 y1)`` and (3.21b) gives
   ``d(y1^2)/dt ~ -eta gamma alpha^2 / 2``: the frequency estimate sinks while the force
   builds up.  The force reaches the damping it must compensate when ``y2 ~ d``, after
   ``t_b ~ 2 d / (kappa alpha^2)`` (``y2' ~ kappa alpha^2 / 2``), i.e. ``tau_b = 2 / lambda^``;
   the fall of ``(y1 / omega)^2`` over ``tau_b`` is ``eta^ gamma^ / lambda^ = 4 zeta_p gamma^``,
   which rule 3 keeps at most ``f``.  ``gamma`` is also at most the fast rate (Theorem 5
   treats it as small);
4. ``n`` DOF: ``zeta = 2 kappa``, so that Theorem 6's normalised gains
   ``eps (kappa~, zeta~) = (2 kappa alpha^2 omega_1, zeta alpha^2 omega_1)`` are equal and
   ``y3`` adapts at the rate of ``y2``.

The **initial estimates** (the default initial state, when ``[simulation]`` does not give
it) are the state the generated C starts from (``<name>_init``) with the plant at rest:
``z = z' = 0``, ``x = (0, alpha)``, ``y1 = omega`` (the design plant's natural frequency, the
best prior the design has), ``y2 = y3 = 0`` (no damping compensation yet: the first force
is 0).  The **horizon** is ``t_end = max(50 T, 12 / lambda)`` with ``lambda`` the slower of
the two slow rates of the gains in use (given or chosen), in 1/s (``n`` DOF: also the
slowest rate ``-max Re eig(B) / T`` of Lemma 1's ``B``, which covers ``y3``): from the default state the
estimates settle to 1 % within about 3.5-5.2 / lambda over ``zeta_p`` from 0.01 to 30
(measured with these rules), so 12 / lambda leaves more than twice that.

All of this is local: Lemma 1 and the Floquet multipliers certify the natural oscillation
for small perturbations only.  What the rules buy away from it is measured, not proved:
:func:`cpgdesign.design.aho.basin.basin_estimate` reports the fraction of a grid of initial
estimates that entrains, and ``aho design`` checks the run from the default initial state.

Oscillator (Theorem 4)
----------------------
For the adaptive oscillator (3.17) driven by ``z = A sin(omega t)`` (``[input]``), ``A1 =
[[-gamma, omega], [-omega, 0]]`` decays at ``gamma / 2`` and ``B`` has the eigenvalues
``-A^2 eta / gamma`` and ``-2 A kappa`` (Theorem 4 with ``kappa~ = 2 kappa``, as its own
``C2`` fixes it).  Rules: ``gamma = omega`` (fast rate ``omega / 2``), both slow rates
``lambda = c omega / 2``: ``eta = lambda gamma / A^2``, ``kappa = lambda / (2 A)``, and ``mu = lambda / A^2`` (``mu`` enters only ``B1``, an ``eps`` term; ``mu = 0``
is allowed by Theorem 4).  The oscillator's initial state keeps its defaults.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from cpgdesign.design.errors import SpecError
from cpgdesign.design.models.aho import entrainment_target, modal_transform

__all__ = [
    "RATE_FRACTION",
    "FAST_CAP",
    "DRIFT_FRACTION",
    "HORIZON_TIME_CONSTANTS",
    "MIN_PERIODS",
    "LoadScales",
    "AHOChoice",
    "load_scales",
    "choose_aho",
    "slow_rate",
    "default_horizon",
    "default_initial_state",
    "spec_plant_entrainment",
]

#: ``c``: each slow (adaptation) rate is this fraction of the slowest fast rate.
RATE_FRACTION = 0.3
#: The fast rate used in rule 1 is at most this multiple of ``omega``.
FAST_CAP = 0.5
#: ``f``: the largest fall of ``(y1 / omega)^2`` allowed while the force builds up (rule 3).
DRIFT_FRACTION = 0.25
#: The default horizon is this many slow time constants ``1 / lambda`` ...
HORIZON_TIME_CONSTANTS = 12.0
#: ... and at least this many natural periods.
MIN_PERIODS = 50

_GAINS = ("mu", "gamma", "eta", "kappa", "zeta")


@dataclass(frozen=True)
class LoadScales:
    """The scales of the entrained mode the rules are written in.

    Attributes
    ----------
    omega : float
        Natural frequency of the entrained mode (rad/s), ``sqrt(k/m)`` for one DOF.
    d : float
        The value ``y2`` converges to (``d`` for one DOF, ``nabla[0, 0]`` for ``n`` DOF).
    m_e : float
        ``1 / G[0, 0]`` (``m`` for one DOF, 1 in the modal coordinates of (3.26)).
    zeta_p : float
        Damping ratio of the entrained mode, ``D_z[0, 0] / (2 omega)``.
    rho_p : float
        Slowest decay rate of the plant in the controller's coordinates, over ``omega``.
    amplitude : float
        ``alpha``.
    n : int
    """

    omega: float
    d: float
    m_e: float
    zeta_p: float
    rho_p: float
    amplitude: float
    n: int

    def to_dict(self) -> dict:
        """JSON-ready record."""
        return {k: getattr(self, k) for k in ("omega", "d", "m_e", "zeta_p", "rho_p", "amplitude", "n")}


@dataclass
class AHOChoice:
    """The gains in use and how each was chosen.

    Attributes
    ----------
    gains : dict
        ``amplitude, mu, gamma, eta, kappa, zeta`` (``zeta`` None for one DOF and in
        oscillator mode, where ``amplitude`` is None too).
    choices : dict
        ``{name: {"value", "source": "spec" | "picked", "why"}}`` for every gain and, in
        entrainment mode, ``t_end`` and the initial estimates ``y1_0``, ``y2_0`` (and
        ``y3_0`` for ``n`` DOF) of the default initial state.
    scales : LoadScales or None
        Entrainment mode: the scales the rules used.
    rates : dict
        The rates behind the rules (1/s): ``fast``, ``slow_target`` (what rule 1 aims at)
        and ``slow`` (the slower slow rate of the gains in use).
    """

    gains: dict
    choices: dict
    scales: LoadScales | None = None
    rates: dict = field(default_factory=dict)

    @property
    def picked(self) -> list[str]:
        """Names of the values the spec left out."""
        return [k for k, v in self.choices.items() if v["source"] == "picked"]


def _target_stub(M, D, K, mode_shape):
    n = M.shape[0]
    if n == 1:
        return SimpleNamespace(t_in=np.eye(1), t_out=np.eye(1))
    tr = modal_transform(M, D, K, mode_shape)
    return SimpleNamespace(t_in=tr.t_in, t_out=tr.t_out)


def load_scales(M, D, K, amplitude: float, mode_shape=None) -> LoadScales:
    """The scales of the entrained mode of ``(M, D, K)`` (module docstring).

    Raises
    ------
    SpecError
        When the plant has no natural oscillation for the controller.
    """
    M, D, K = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (M, D, K))
    ctl = _target_stub(M, D, K, mode_shape)
    tgt = entrainment_target(ctl, M, D, K)
    if tgt is None:
        raise SpecError("[plant]: the entrained mode is not a mode of the plant, so no gains can be chosen")
    t_in = ctl.t_in
    t_in_inv = np.linalg.inv(t_in)
    Minv = np.linalg.inv(M)
    Kz, Dz = t_in @ Minv @ K @ t_in_inv, t_in @ Minv @ D @ t_in_inv
    G = t_in @ Minv @ ctl.t_out
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Kz, -Dz]])
    rho = float(np.min(-np.real(np.linalg.eigvals(A)))) / tgt.omega
    return LoadScales(omega=tgt.omega, d=tgt.d, m_e=float(1.0 / G[0, 0]), zeta_p=float(Dz[0, 0] / (2 * tgt.omega)),
                      rho_p=rho, amplitude=float(amplitude), n=n)


def slow_rate(gains: dict, s: LoadScales) -> float:
    """The slower of Theorem 5's averaged rates ``eta alpha^2 m_e / d`` and ``kappa alpha^2 / d`` (1/s)."""
    a2 = s.amplitude**2
    return float(min(gains["eta"] * a2 * s.m_e / s.d, gains["kappa"] * a2 / s.d))


def _lemma_slow_rate(gains: dict, M, D, K, mode_shape) -> float:
    """``-max Re eig(B) / T`` of Lemma 1 for the ``n``-DOF loop (1/s)."""
    from cpgdesign.design.aho.lemma import entrainment_split, lemma1
    from cpgdesign.design.models.aho import entrainment_controller

    c = entrainment_controller(M.shape[0], gains["amplitude"], gains["mu"], gains["gamma"], gains["eta"],
                               gains["kappa"], gains["zeta"], transform=modal_transform(M, D, K, mode_shape))
    split = entrainment_split(c, M, D, K)
    rate = -float(np.max(np.real(np.linalg.eigvals(lemma1(split).B)))) / split.period
    return rate if rate > 0 else float("inf")


def _horizon(slow: float, s: LoadScales) -> float:
    return float(max(MIN_PERIODS * 2 * np.pi / s.omega, HORIZON_TIME_CONSTANTS / slow))


def default_horizon(choice: "AHOChoice") -> float:
    """The horizon rule's ``t_end`` for the gains in use, whatever ``[simulation]`` says (entrainment mode)."""
    return _horizon(choice.rates["slow"], choice.scales)


def default_initial_state(s: LoadScales) -> np.ndarray:
    """The generated C's ``<name>_init`` with the plant at rest: ``(0, 0, 0, alpha, omega, 0, 0...)``."""
    n = s.n
    return np.concatenate([np.zeros(2 * n), [0.0, s.amplitude, s.omega], np.zeros(n)])


def spec_plant_entrainment(spec):
    """Plant matrices of the spec, checked for the AHO (positive definite, thesis 3.19/3.24).

    Raises
    ------
    SpecError
        No ``[plant]``, or (one DOF) ``d <= 0`` or ``k <= 0`` (Theorem 5).
    """
    spec.require("plant", hint="aho entrainment needs the plant")
    M, D, K = spec.plant.M, spec.plant.D, spec.plant.K
    if spec.plant.n == 1:
        for key, val in (("d", D[0, 0]), ("k", K[0, 0])):
            if val <= 0:
                raise SpecError(f"{spec.source}: [plant].{key}: must be > 0 for AHO natural entrainment "
                                f"(Theorem 5 needs positive m, d, k; got {val:g})")
    return M, D, K


def _record(value, given: bool, why: str) -> dict:
    return {"value": None if value is None else float(value), "source": "spec" if given else "picked",
            "why": "given in [aho]" if given else why}


def _entrainment(aho, M, D, K, mode_shape, sim) -> AHOChoice:
    s = load_scales(M, D, K, aho.amplitude, mode_shape)
    w, a2, z = s.omega, s.amplitude**2, s.zeta_p
    fast = min(s.rho_p, FAST_CAP)
    lam = RATE_FRACTION * fast  # in units of omega
    g_hat = min(s.rho_p, DRIFT_FRACTION / (4 * z))
    rules = {
        "mu": (w / a2, "rule 2: mu = omega / alpha^2 (amplitude rate 2 mu alpha^2 = 2 omega, above every plant rate)"),
        "gamma": (g_hat * w, f"rule 3: gamma = omega min(rho_p, {DRIFT_FRACTION:g} / (4 zeta_p)) = {g_hat:.4g} omega "
                              "(the frequency estimate falls by at most 1/4 in (y1/omega)^2 while the force builds up)"),
        "eta": (4 * z * lam * w**2 / a2, f"rule 1: eta = 4 zeta_p lambda omega^2 / alpha^2, frequency-estimate rate "
                                          f"2 lambda, lambda = {RATE_FRACTION:g} min(rho_p, {FAST_CAP:g}) omega = "
                                          f"{lam * w:.4g} 1/s (Theorem 5's B)"),
        "kappa": (2 * z * lam * s.m_e * w**2 / a2, f"rule 1: kappa = 2 zeta_p lambda m_e omega^2 / alpha^2, damping-"
                                                    f"estimate rate lambda = {lam * w:.4g} 1/s (Theorem 5's B)"),
    }
    given = {k: getattr(aho, k) for k in _GAINS}
    gains = {"amplitude": s.amplitude}
    choices = {}
    for k, (value, why) in rules.items():
        gains[k] = given[k] if given[k] is not None else value
        choices[k] = _record(gains[k], given[k] is not None, why)
    if s.n > 1:
        gains["zeta"] = given["zeta"] if given["zeta"] is not None else 2 * gains["kappa"]
        choices["zeta"] = _record(gains["zeta"], given["zeta"] is not None,
                                  "rule 4: zeta = 2 kappa (Theorem 6's normalised zeta~ = kappa~: y3 adapts as y2)")
    else:
        gains["zeta"] = None
    slow = slow_rate(gains, s)
    if s.n > 1:  # y3 of (3.28d) has no closed-form rate: the slowest eigenvalue of Lemma 1's B (Theorem 6)
        slow = min(slow, _lemma_slow_rate(gains, M, D, K, mode_shape))
    t_pick = _horizon(slow, s)
    if sim is not None:
        choices["t_end"] = {"value": float(sim.t_end), "source": "spec", "why": "given in [simulation]"}
    else:
        choices["t_end"] = _record(t_pick, False, f"max({MIN_PERIODS} natural periods, {HORIZON_TIME_CONSTANTS:g} / "
                                                  f"lambda) with lambda = {slow:.4g} 1/s, the slowest adaptation rate of "
                                                  "the gains (Theorem 5's B; n DOF: Lemma 1's B)")
    y0 = None if sim is None else sim.y0
    init = default_initial_state(s)
    names = ["y1_0", "y2_0"] + ([f"y3_{i + 1}_0" for i in range(s.n - 1)] if s.n > 1 else [])
    for i, name in enumerate(names):
        if y0 is not None and i < np.size(y0):
            choices[name] = {"value": float(np.ravel(y0)[i]), "source": "spec", "why": "given in [simulation].y0"}
        else:
            why = ("the design plant's natural frequency omega (the state <name>_init of the generated C)" if i == 0
                   else "0: no compensation yet, the first force is 0 (the state <name>_init of the generated C)")
            choices[name] = _record(init[2 * s.n + 2 + i], False, why)
    rates = {"fast": fast * w, "slow_target": lam * w, "slow": slow}
    return AHOChoice(gains=gains, choices=choices, scales=s, rates=rates)


def _oscillator(aho, inp) -> AHOChoice:
    w, A = inp.omega, inp.amplitude
    gamma = aho.gamma if aho.gamma is not None else w
    lam = RATE_FRACTION * gamma / 2
    rules = {
        "mu": (lam / A**2, "Theorem 4: mu = lambda / A^2 (an eps term; mu = 0 is allowed)"),
        "gamma": (w, "Theorem 4: gamma = omega ([input].omega): A1 decays at gamma / 2"),
        "eta": (lam * gamma / A**2, f"Theorem 4's B: eta = lambda gamma / A^2, lambda = {RATE_FRACTION:g} gamma / 2 = "
                                    f"{lam:.4g} 1/s"),
        "kappa": (lam / (2 * A), f"Theorem 4's B: kappa = lambda / (2 A), lambda = {lam:.4g} 1/s"),
    }
    gains, choices = {"amplitude": None}, {}
    for k, (value, why) in rules.items():
        given = getattr(aho, k)
        gains[k] = given if given is not None else value
        choices[k] = _record(gains[k], given is not None, why)
    gains["zeta"] = None
    return AHOChoice(gains=gains, choices=choices, rates={"fast": gamma / 2, "slow_target": lam})


def choose_aho(spec) -> AHOChoice:
    """The gains of the spec's ``[aho]``: given values held, the others by the module's rules.

    Parameters
    ----------
    spec : Spec
        With ``[aho]`` and ``[plant]`` (entrainment) or ``[input]`` (oscillator).

    Returns
    -------
    AHOChoice

    Raises
    ------
    SpecError
        A table the mode needs is missing, or the plant has no natural oscillation.
    """
    spec.require("aho")
    aho = spec.aho
    try:
        if aho.mode == "oscillator":
            spec.require("aho", "input", hint="aho oscillator mode needs [input]")
            return _oscillator(aho, spec.input)
        M, D, K = spec_plant_entrainment(spec)
        return _entrainment(aho, M, D, K, spec.plant.mode_shape, spec.simulation)
    except SpecError as exc:
        if str(exc).startswith(str(spec.source)):
            raise
        raise SpecError(f"{spec.source}: {exc}") from None
