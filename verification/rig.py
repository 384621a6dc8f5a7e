"""The rig: what model (1) leaves out (paper Fig. 10 and Appendix C), for the ``rig`` scenario.

The paper's experiment (Sec. III-C3) drives the arm through an actuator ``E`` cancelled by
its inverse ``E_m^-1``, reads the arm angle with an encoder, computes on a real-time target,
and has a gear-motor ``G`` and a fluid load ``D`` that model (23) reduces to
``m z'' + d z' = v + u``.  :class:`RigSettings` holds what that reduction leaves out, each
with its default and where the default comes from (:data:`RIG_KEYS`); :class:`RigModel`
closes the loop of a scenario with them:

* **computation delay**: ``delay_samples`` samples between the controller's output and the
  amplifier (the output computed from ``z(t_k)`` is applied from ``t_(k+d)`` on), on top of
  the controller's own sample (:mod:`cpgdesign.codegen.discrete`: ``u_k`` comes from the
  state before ``z_k`` enters).  The amplifier is enabled at switch-on: an output computed
  while it was disabled is never applied;
* **actuator**: ``E E_m^-1`` as a first-order lag ``tau' = 2 pi f_a (u_cmd - tau)`` of
  bandwidth ``f_a = actuator_bandwidth`` Hz between the command and the torque ``tau`` on
  the plant (``inf``: no lag, ``tau = u_cmd``);
* **plant**: the scenario's model (1) ``(m, d, k)``, or a higher-order transfer function
  from force to ``z`` (``plant_num`` / ``plant_den``, or the ``full`` model of an
  ``identified.json`` written by ``cpgdesign identify plant``, ``identified``), realized
  in controllable canonical form; relative degree at least 2, so that ``z'`` is a state
  output (the human (6) and the friction feed back ``z'``);
* **Coulomb friction** ``F_c tanh(z' / w)`` opposing the motion, ``F_c = friction``,
  ``w = friction_width``: the discontinuity ``F_c sign(z')`` smoothed over a band of
  ``w`` around ``z' = 0`` so that RK4 integrates it (the RK4 substeps are raised until the
  stiffest rate, here ``F_c / (w m)``, times the substep is at most :data:`RATE_STEP`);
* **encoder**: ``z`` (an angle, rad) quantized to ``q = 2 pi / (encoder_counts gear_ratio)``
  (counts per revolution of the motor shaft, the gear between motor and arm; 0: no
  quantization), ``z_q = q round(z / q)``;
* **sensor noise**: white Gaussian, standard deviation ``noise_std`` (rad), added to the
  quantized reading, from ``numpy.random.default_rng(noise_seed)`` (the same sequence in
  every run of a scenario: reproducible);
* **sensor faults** (off by default): from ``t = sensor_fault_start`` on, the reading is off
  by ``sensor_offset + sensor_drift (t - sensor_fault_start)`` (rad), an offset and a drift
  to exercise the controller's offset test.

The human of the rig scenario is the idealised human (6) of ``physical_load`` for the rig:
the feedforward ``v_o`` moves *the rig* along ``z_d`` (friction and a higher-order plant
included: ``v_o = P(s)^-1 z_d + F_c tanh(z_d' / w)``, ``P`` the plant from force to ``z``), and
``u_d`` is the force the rig actually applies on the design orbit: the RIO's steady output
through the delay and the lag (harmonic by harmonic).  So ``z = z_d`` would solve the rig's
loop if the controller stayed on its orbit, and what the human feels is what the rig adds.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections import deque
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.batch import mapped
from cpgdesign.design.analysis.integrate import rk4_step

from .cosim import PLANT_SUBSTEPS, LoopResult, Scenario, batched, sample_grid
from .rig_settings import RIG_KEYS, SIGNED_KEYS, IdentifiedPlantDocument, RigSettings, load_rig, rig_settings

__all__ = ["RigSettings", "RigPlant", "RigModel", "IdentifiedPlantDocument", "RIG_KEYS", "RATE_STEP", "SIGNED_KEYS", "load_rig",
           "rig_settings"]

#: The human's ``gamma`` at the RK4 stage times of the last few runs (:meth:`RigModel._stage_values`).
_STAGE_CACHE: dict = {}
_STAGE_CACHE_SIZE = 4

#: Largest ``rate * h`` of an RK4 substep ``h`` (``rate`` the rig's stiffest: a plant pole, the
#: actuator's ``2 pi f_a`` or the friction's ``F_c / (w m)``); RK4 is accurate to about 1e-4
#: per step there and stable up to 2.78.
RATE_STEP = 0.25


# ----------------------------------------------------------------------------- the plant
@dataclass(frozen=True)
class RigPlant:
    """A linear plant from force to ``z``: ``x' = A x + B f``, ``z = c_z x``, ``z' = c_v x``."""

    A: np.ndarray
    B: np.ndarray
    c_z: np.ndarray
    c_v: np.ndarray
    source: str

    @classmethod
    def model1(cls, m: float, d: float, k: float) -> "RigPlant":
        """Model (1) with the state ``(z, z')``."""
        return cls(A=np.array([[0.0, 1.0], [-k / m, -d / m]]), B=np.array([0.0, 1.0 / m]), c_z=np.array([1.0, 0.0]),
                   c_v=np.array([0.0, 1.0]), source=f"model (1): m = {m:g}, d = {d:g}, k = {k:g}")

    @classmethod
    def transfer_function(cls, num, den, source: str = "transfer function") -> "RigPlant":
        """Controllable canonical form of ``num / den`` (relative degree >= 2)."""
        den = np.asarray(den, dtype=float)
        num = np.asarray(num, dtype=float) / den[0]
        den = den / den[0]
        n = den.size - 1
        A = np.zeros((n, n))
        A[:-1, 1:] = np.eye(n - 1)
        A[-1] = -den[1:][::-1]
        B = np.zeros(n)
        B[-1] = 1.0
        c_z = np.zeros(n)
        c_z[:num.size] = num[::-1]
        return cls(A=A, B=B, c_z=c_z, c_v=c_z @ A, source=source)

    @property
    def n(self) -> int:
        """States."""
        return self.B.size

    def response(self, s: complex) -> complex:
        """``P(s)``, force to ``z``."""
        return complex(self.c_z @ np.linalg.solve(s * np.eye(self.n) - self.A, self.B))

    def rate(self) -> float:
        """Largest pole modulus (1/s)."""
        return float(np.abs(np.linalg.eigvals(self.A)).max())

    def inverse_gain(self) -> float:
        """``c_v B``: ``z''`` per unit force at once (``1/m`` for model (1); 0 for a relative degree above 2)."""
        return float(abs(self.c_v @ self.B))


# ----------------------------------------------------------------------------- the loop
class RigModel:
    """A scenario's rig: :class:`RigSettings` with its plant, closing the loop (module notes).

    Parameters
    ----------
    settings : RigSettings
    plant : RigPlant
    x0 : ndarray
        Initial plant state (for model (1) ``(z, z')``).
    period : float, optional
        Period of the human's feedforward (s): when it is a whole number of samples, the
        feedforward is evaluated over one period and repeated (:meth:`gammas`).
    """

    def __init__(self, settings: RigSettings, plant: RigPlant, x0, period: float | None = None):
        self.settings = settings
        self.plant = plant
        self.x0 = np.asarray(x0, dtype=float)
        self.period = period
        self.reference: Scenario | None = None
        self._steps: dict = {}
        self._gammas: dict = {}

    @property
    def lag(self) -> bool:
        """True when the actuator lag is a state."""
        return math.isfinite(self.settings.actuator_bandwidth)

    def substeps(self, dt: float) -> int:
        """RK4 substeps per sample: :data:`~.cosim.PLANT_SUBSTEPS`, more when a rate times the substep exceeds
        :data:`RATE_STEP`."""
        s = self.settings
        rates = [self.plant.rate()]
        if self.lag:
            rates.append(s.lag_rate)
        if s.friction > 0:
            rates.append(s.friction / s.friction_width * self.plant.inverse_gain())
        return max(PLANT_SUBSTEPS, int(math.ceil(max(rates) * dt / RATE_STEP - 1e-9)))

    def actuator_response(self, s: complex, dt: float) -> complex:
        """Command to torque: ``exp(-s d dt) / (1 + s / (2 pi f_a))`` (the delay and the lag)."""
        lag = 1.0 / (1.0 + s / self.settings.lag_rate) if self.lag else 1.0
        return complex(np.exp(-s * self.settings.delay_samples * dt) * lag)

    def step_function(self, dt: float) -> ca.Function:
        """``(xr, u_cmd, g, p) -> xr(t_k + dt)``: RK4 substeps of the rig, ``u_cmd`` held.

        ``xr = (x, tau)``; ``g`` the human's feedforward ``gamma`` at the RK4 stage times
        ``t_k + j h / 2``, ``j = 0 .. 2 substeps`` (:meth:`gammas`); ``p = (alpha, beta)``.
        """
        if dt in self._steps:
            return self._steps[dt]
        P, s = self.plant, self.settings
        n_sub = self.substeps(dt)
        h = dt / n_sub
        nx = P.n + (1 if self.lag else 0)
        xr, u, g, p = ca.SX.sym("xr", nx), ca.SX.sym("u"), ca.SX.sym("g", 2 * n_sub + 1), ca.SX.sym("p", 2)
        A, B, cz, cv = (ca.DM(v) for v in (P.A, P.B, P.c_z, P.c_v))

        def rhs(t_off, x):  # t_off: time from t_k, a multiple of h / 2 (the stage's gamma)
            xp = x[:P.n]
            z, zdot = ca.dot(cz, xp), ca.dot(cv, xp)
            force = p[0] * zdot + p[1] * z + g[int(round(t_off / (h / 2)))] + (x[P.n] if self.lag else u)
            if s.friction > 0:
                force = force - s.friction * ca.tanh(zdot / s.friction_width)
            dx = ca.mtimes(A, xp) + B * force
            return ca.vertcat(dx, s.lag_rate * (u - x[P.n])) if self.lag else dx

        x = xr
        for i in range(n_sub):
            x = rk4_step(rhs, i * h, x, h)  # the toolkit's one RK4 step
        f = ca.Function("cpgdesign_rig_step", [xr, u, g, p], [x], ["xr", "u", "g", "p"], ["xr_next"])
        self._steps[dt] = f
        return f

    def gammas(self, sc: Scenario, t: np.ndarray, dt: float, assist: np.ndarray) -> np.ndarray:
        """The human's ``gamma`` (6) at the RK4 stage times of the samples ``t`` (N, 2 substeps + 1).

        ``assist`` (N,) blends the feedforward with and without ``u_d`` as
        :func:`~.cosim.simulate_sampled` does; zeros without a human.  With a :attr:`period` of
        ``L`` whole samples the values of one period are computed once per scenario and
        repeated (sample ``k`` takes those of ``k mod L``).
        """
        n_sub = self.substeps(dt)
        j = np.arange(2 * n_sub + 1) * (dt / n_sub / 2)
        if sc.feedforward is None:
            return np.zeros((t.size, j.size))
        blend = sc.feedforward_without is not None and np.any(assist != 1.0)
        k = np.rint(t / dt).astype(int)
        L = None if self.period is None else self.period / dt
        if L is not None and abs(L - round(L)) < 1e-9 and t.size >= round(L):
            L = int(round(L))
            key = (id(sc), dt)
            if key not in self._gammas:
                self._gammas[key] = (sc, self._stage_values(sc, np.arange(L) * dt, j, with_without=True))
            g, g0 = self._gammas[key][1]
            g, g0 = g[k % L], g0[k % L]
        else:
            g, g0 = self._stage_values(sc, t, j, with_without=blend)
        return assist[:, None] * g + (1.0 - assist[:, None]) * g0 if blend else g

    @staticmethod
    def _stage_values(sc: Scenario, t: np.ndarray, j: np.ndarray, with_without: bool):
        """``gamma`` with (and without) ``u_d`` at the times ``t_k + j``, each (N, len(j)), read-only; kept for the
        last few (feedforward, times) by content: the margin searches build the scenario again for every rig."""
        def digest(f):
            return None if f is None else hashlib.blake2b(f.serialize().encode(), digest_size=16).digest()

        key = (digest(sc.feedforward), digest(sc.feedforward_without) if with_without else None,
               hashlib.blake2b(t.tobytes() + j.tobytes(), digest_size=16).digest())
        if key not in _STAGE_CACHE:
            if len(_STAGE_CACHE) >= _STAGE_CACHE_SIZE:
                _STAGE_CACHE.pop(next(iter(_STAGE_CACHE)))
            values = RigModel._evaluate_stages(sc, t, j, with_without)
            for v in values:
                v.flags.writeable = False
            _STAGE_CACHE[key] = values
        return _STAGE_CACHE[key]

    @staticmethod
    def _evaluate_stages(sc: Scenario, t: np.ndarray, j: np.ndarray, with_without: bool):
        ts = (t[:, None] + j[None, :]).ravel()
        ff = batched(sc.feedforward, ts.size, "cpgdesign_feedforward")
        g = mapped(ff, ts.size, ts[None, :])[2].reshape(t.size, j.size)
        if not with_without or sc.feedforward_without is None:
            return g, g
        ff0 = batched(sc.feedforward_without, ts.size, "cpgdesign_feedforward")
        g0 = mapped(ff0, ts.size, ts[None, :])[2].reshape(t.size, j.size)
        return g, g0

    def measure(self, z: float, noise: float) -> float:
        """The encoder's reading of ``z`` plus the noise sample."""
        q = self.settings.quantum
        return (q * round(z / q) if q > 0 else z) + noise

    def noise(self, N: int) -> np.ndarray:
        """The run's noise samples (the same for every run: ``default_rng(noise_seed)``)."""
        if self.settings.noise_std == 0:
            return np.zeros(N)
        return self.settings.noise_std * np.random.default_rng(self.settings.noise_seed).standard_normal(N)

    def sensor_error(self, t: np.ndarray) -> np.ndarray:
        """The sensor fault at the sample times ``t``: ``sensor_offset + sensor_drift (t - t_0)`` from
        ``t_0 = sensor_fault_start`` on, 0 before."""
        s = self.settings
        on = t >= s.sensor_fault_start
        return np.where(on, s.sensor_offset + s.sensor_drift * (t - s.sensor_fault_start), 0.0)

    def initial(self) -> tuple[np.ndarray, deque]:
        """The rig's state at ``t = 0``: ``xr = (x0, tau = 0)`` and the delay line (zeros)."""
        xr = np.concatenate([self.x0, [0.0]]) if self.lag else self.x0.copy()
        return xr, deque([0.0] * self.settings.delay_samples)

    def run(self, sc: Scenario, dt: float, k0: int, N: int, step=None, u=None, xr=None, line=None,
            noise=None, host=None, engage_at: int | None = None, in_c: bool = True) -> tuple[dict, np.ndarray, deque]:
        """``N`` samples from sample ``k0``: the controller ``step(z) -> (u, status)``, ``host``, or the outputs ``u``.

        With ``host`` or ``u`` the samples run in C (:func:`~.rig_loop.rig_loop`, the same numbers bit for bit)
        unless ``in_c`` is False or no C compiler builds the loop.

        Parameters
        ----------
        sc : Scenario
        dt : float
        k0, N : int
        step : callable, optional
        u : array_like (N,), optional
            Recorded controller outputs (instead of ``step``).
        xr : ndarray, optional
            Rig state at ``k0`` (default: :meth:`initial`).
        line : deque, optional
            The delay line at ``k0`` (the last ``delay_samples`` gated outputs; modified).
        noise : ndarray (N,), optional
            The reading's error per sample; default: :meth:`noise` (from the run's start) plus
            :meth:`sensor_error`.
        host : HostController, optional
            The generated controller (as it is: initialised by the caller), its struct recorded after each step.
        engage_at : int, optional
            With ``host``: the sample (from ``k0``) before whose step ``<name>_engage`` is called.
        in_c : bool

        Returns
        -------
        trace : dict
            ``t, xr, u_c, status, z_meas, tau`` per sample (``xr`` before the sample's step); with ``host``
            also ``snapshots`` (the struct at the start and after each step done) and ``records`` (their
            number).
        xr : ndarray
            State after the last sample.
        line : deque
        """
        f = self.step_function(dt)
        if xr is None or line is None:
            xr, line = self.initial()
        t = (k0 + np.arange(N)) * dt
        p = sc.in_force(t + dt / 2, lambda ph: (ph.alpha, ph.beta, ph.assist))
        gam = self.gammas(sc, t, dt, p[:, 2])
        noise = self.noise(N) + self.sensor_error(t) if noise is None else noise
        from .rig_loop import rig_library, rig_loop

        lib = rig_library(f) if in_c and (host is not None or u is not None) else None
        if lib is not None:
            trace, xr, rest, snaps, done = rig_loop(lib, self, N, xr, line, gam, p, noise, host=host, u=u,
                                                    engage_at=engage_at)
            line.clear()
            line.extend(rest)
            if host is not None:
                trace.update(snapshots=snaps, records=done + 1)
            return {"t": t, **trace}, xr, line
        if host is not None:
            step, snaps = self._recording(host, engage_at)
            trace, xr, line = self._python_run(f, N, xr, line, gam, p, noise, step, u)
            trace.update(snapshots=b"".join(snaps), records=len(snaps))
            return {"t": t, **trace}, xr, line
        trace, xr, line = self._python_run(f, N, xr, line, gam, p, noise, step, u)
        return {"t": t, **trace}, xr, line

    @staticmethod
    def _recording(host, engage_at):
        """``host``'s step as ``step(z) -> (u, status)``, engaging before step ``engage_at``, and the list it
        appends the struct to (at the start and after each step)."""
        snaps = [host.snapshot()]

        def step(z):
            if len(snaps) - 1 == engage_at:
                host.engage()
            out = host.step(z)
            snaps.append(host.snapshot())
            return out

        return step, snaps

    def _python_run(self, f, N, xr, line, gam, p, noise, step, u):
        """:meth:`run`'s samples one Python call each (:func:`~.rig_loop.rig_loop`'s arithmetic)."""
        X = np.full((N, xr.size), np.nan)
        U, ZM, TAU = np.full(N, np.nan), np.full(N, np.nan), np.full(N, np.nan)
        st = np.zeros(N, dtype=int)
        cz = self.plant.c_z
        # the step evaluated through a CasADi buffer (no conversions per call: about 100 x faster than f(...))
        buf, evaluate = f.buffer()
        args = [np.zeros(xr.size), np.zeros(1), np.zeros(gam.shape[1]), np.zeros(2)]
        out = np.zeros(xr.size)
        for i, a in enumerate(args):
            buf.set_arg(i, memoryview(a))
        buf.set_res(0, memoryview(out))
        for k in range(N):
            X[k] = xr
            z = 0.0
            for c, x in zip(cz, xr[:self.plant.n]):  # left to right, as the C loop sums
                z += c * x
            ZM[k] = self.measure(float(z), noise[k])
            if u is None:
                uk, st[k] = step(np.array([ZM[k]]))
                U[k] = float(np.ravel(uk)[0])
            else:
                U[k] = float(u[k])
            line.append(p[k, 2] * U[k])  # the amplifier's gate when the output is computed
            u_cmd = line.popleft()
            TAU[k] = xr[-1] if self.lag else u_cmd
            args[0][:], args[1][0], args[2][:], args[3][:] = xr, u_cmd, gam[k], p[k, :2]
            evaluate()
            xr = out.copy()
            if not np.all(np.isfinite(xr)):
                break
        return {"xr": X, "u_c": U, "status": st, "z_meas": ZM, "tau": TAU}, xr, line

    def result(self, sc: Scenario, trace: dict) -> LoopResult:
        """The :class:`~.cosim.LoopResult` of a :meth:`run` (``u``: the torque on the plant at ``t_k``)."""
        xp = trace["xr"][:, :self.plant.n]
        z, zdot = (xp @ self.plant.c_z)[:, None], (xp @ self.plant.c_v)[:, None]
        t = trace["t"]
        return LoopResult(t=t, z=z, zdot=zdot, u=trace["tau"][:, None], v=sc.human_force(t, z, zdot),
                          status=trace["status"], u_c=trace["u_c"][:, None], z_meas=trace["z_meas"][:, None])

    def simulate_sampled(self, sc: Scenario, step, dt: float) -> LoopResult:
        """The rig's closed loop with ``step(z) -> (u, status)`` (:func:`~.cosim.simulate_sampled` of a rig)."""
        N = sample_grid(sc.t_end, dt).size
        trace, _, _ = self.run(sc, dt, 0, N, step=step)
        return self.result(sc, trace)

    def simulate_forced(self, sc: Scenario, u, dt: float) -> LoopResult:
        """The rig driven by recorded controller outputs ``u`` (N, 1) (:func:`~.cosim.simulate_forced` of a rig)."""
        u = np.asarray(u, dtype=float).reshape(-1)
        trace, _, _ = self.run(sc, dt, 0, u.size, u=u)
        return self.result(sc, trace)

    def without_controller(self, sc: Scenario, dt: float) -> np.ndarray:
        """``z`` (N, 1) of the rig with no controller force (the human's feedforward without ``u_d``)."""
        N = sample_grid(sc.t_end, dt).size
        sc0 = dataclasses.replace(sc, feedforward=sc.feedforward_without)
        trace, _, _ = self.run(sc0, dt, 0, N, u=np.zeros(N))
        return self.result(sc0, trace).z
