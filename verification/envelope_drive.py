"""verify drives the envelope: a glitch, a NaN and a burst injected into the built C, and the fault ramp read back.

The scenarios exercise the envelope only where the loop happens to leave the orbit. This check
makes every run exercise it on the host library, on the inputs the C saw in the scenario's closed
loop (``z_fed``, so any controller and any number of DOF), and compares every injected sample (of
the offset's slow drift: every :data:`OFFSET_CHECK_EVERY`-th and the one that latches FAULT) with the
toolkit's own step (:meth:`cpgdesign.codegen.discrete.DiscreteController.step_state` from the C's
whole state):

1. the C's whole state at a sample near the run's end (steady operation, the force on) and the
   scenario's inputs from there (``<name>_init`` and ``warm`` samples of them without the
   recorded states);
2. a glitch on ``z[0]`` of 10 x the jump test's allowance ``dz_max + dz_noise`` (toward the range
   limit, or past it): rejected in its sample, and the next sample accepted;
3. a NaN on ``z[0]``: rejected, and the next sample accepted;
4. a stuck sensor: ``z[0]`` repeated ``STUCK_LIMIT + 1`` times from a sample with the force on
   (``|u| >= STUCK_FORCE``): FAULT with SENSOR_STUCK at the last repeat, then the state restored
   (skipped when the force is below ``STUCK_FORCE`` there, or the test is off);
5. an offset: from a sample with the offset test armed (``OFFSET_ARM`` after init), ``z[0]`` drifts away
   at half of what the jump limit leaves beside the run's own motion per sample, to ``3 OFFSET_MAX_0``
   (capped below the range, beside the run's own ``|z[0]|``), and stays there: FAULT with SENSOR_OFFSET
   within ``3 offset_time`` of reaching it, no sample rejected before, then the state restored (skipped,
   with the reason, when the test is off or not armed, or the run leaves no room for it);
6. a burst of ``REJECT_LIMIT + 1`` samples outside the range (alternating signs): each rejected
   and held, FAULT latched at the last one;
7. ``FAULT_RAMP + 3`` good samples: FAULT on every one and the force ramping linearly from the
   last output, ``u_j = u_last (N - 1 - j) / N`` with ``N = FAULT_RAMP``, 0 from ``j = N - 1``;
8. ``<name>_init`` clears FAULT: the next good sample has no FAULT.

The record goes into ``verify.json`` ``envelope_drive``; each broken expectation is a failed
check of the run (exit 3).
"""

from __future__ import annotations

import math

import numpy as np

from cpgdesign.codegen.discrete import STATUS_BITS, DiscreteController

from .drivers import HostController

__all__ = ["drive_envelope", "offset_margin", "WARM_SAMPLES", "OFFSET_DRIVE", "OFFSET_CHECK_EVERY"]

#: Samples of the scenario's input before the first injection (at most: the run may be shorter).
WARM_SAMPLES = 2000

#: The offset the drive holds ``z[0]`` at, in ``OFFSET_MAX_0`` (step 5 of the module notes).
OFFSET_DRIVE = 3.0
#: The drift's samples compared with the toolkit's step: every this many, and the one that latches FAULT (the
#: other samples of a slow drift repeat the same arithmetic; the run's one-step check covers every sample).
OFFSET_CHECK_EVERY = 16

_REJECTED, _FAULT, _STUCK = STATUS_BITS["INPUT_REJECTED"], STATUS_BITS["FAULT"], STATUS_BITS["SENSOR_STUCK"]
_OFFSET = STATUS_BITS["SENSOR_OFFSET"]


def offset_margin(states, env) -> float | None:
    """The largest ``|z_mean_i| / OFFSET_MAX_i`` of a run (< 1: the offset test never fired; None: it is off).

    ``states``: the C's whole state sample by sample (:class:`~.drivers.StateTrace`).
    """
    bound = np.asarray(env.offset_max, dtype=float)
    on = bound > 0
    if states is None or not on.any() or len(states) == 0:
        return None
    mean = np.asarray(states.member("z_mean"), dtype=float).reshape(len(states), -1)
    return float(np.max(np.abs(mean[:, on]) / bound[on]))


class _Drive:
    """The C and the toolkit's step side by side, sample by sample."""

    def __init__(self, host: HostController, dc: DiscreteController, u_tol: float):
        self.host, self.dc, self.u_tol = host, dc, u_tol
        self.mismatches: list[str] = []

    def step(self, z, what: str, check: bool = True) -> tuple[np.ndarray, int]:
        """One sample of the C, compared with the toolkit's step when ``check`` or when it latches FAULT."""
        before = self.host.full_state()
        zz = self.host.as_real(np.asarray(z, dtype=float).reshape(-1))
        u, st = self.host.step(zz)
        if not check and not st & _FAULT:
            return u, st
        _, u_py, st_py = self.dc.step_state(before, zz)
        scale = max(float(np.max(np.abs(u_py))), self.dc.u_max * 1e-6)
        if st != st_py or not np.all(np.abs(u - u_py) <= self.u_tol * scale):
            self.mismatches.append(f"{what}: C status {st}, u {u.tolist()}; toolkit status {st_py}, u {u_py.tolist()}")
        return u, st


def _glitch(z0: float, env) -> float:
    """``z[0]`` plus 10 x the jump allowance, toward the nearer range limit (past it if it is nearer)."""
    g = 10.0 * (float(env.dz_max[0]) + float(env.dz_noise[0]))
    return z0 - g if z0 > 0 else z0 + g


def _rejected_once(d: _Drive, nxt, env, label: str, value) -> tuple[dict, list[str]]:
    """Steps 2 and 3 of the module notes: one bad ``z[0]`` (a glitch when ``value`` is None) rejected, the next accepted."""
    z = nxt()
    bad = z.copy()
    bad[0] = _glitch(float(z[0]), env) if value is None else value
    _, st = d.step(bad, label)
    _, st_next = d.step(nxt(), f"{label} + 1")
    rec = {"rejected": bool(st & _REJECTED), "next_accepted": not bool(st_next & _REJECTED)}
    fails = []
    if not rec["rejected"]:
        fails.append(f"envelope drive: a {label} on z[0] was not rejected (status {st})")
    if not rec["next_accepted"]:
        fails.append(f"envelope drive: the good sample after a {label} was rejected (status {st_next})")
    return rec, fails


def _stuck(d: _Drive, nxt, env, budget: int) -> tuple[dict, list[str]]:
    """Step 4 of the module notes: a repeated ``z[0]`` latches FAULT with SENSOR_STUCK one past ``STUCK_LIMIT``.

    The good samples are stepped (at most ``budget``) until the force is 1.5 x ``STUCK_FORCE``.
    """
    S = int(env.stuck_limit)
    host = d.host
    if S == 0:
        return {"skipped": "no stuck test (STUCK_LIMIT 0)"}, []
    for _ in range(budget):
        if np.any(np.abs(host.full_state().u_last) >= 1.5 * env.stuck_force):
            break
        d.step(nxt(), "to the force")
    before = host.full_state()
    if not np.any(np.abs(before.u_last) >= 1.5 * env.stuck_force):
        return {"skipped": f"the force stayed below 1.5 x STUCK_FORCE for {budget} samples"}, []
    z = nxt()
    sts = [d.step(z, "stuck 0")[1]]
    for j in range(S + 1):
        sts.append(d.step(z, f"stuck {j + 1}")[1])
    fault_at = next((j for j, s in enumerate(sts) if s & _FAULT), None)
    rec = {"limit": S, "fault_at": fault_at, "sensor_stuck": bool(sts[-1] & _STUCK)}
    host.set_full_state(before)  # the run goes on from the state before the stuck stretch
    if fault_at != S + 1 or not rec["sensor_stuck"]:
        return rec, [f"envelope drive: a sensor repeating its sample latched FAULT at repeat {fault_at}, not "
                     f"{S + 1} with SENSOR_STUCK (STUCK_LIMIT {S})"]
    return rec, []


def _longest_repeat(z: np.ndarray) -> int:
    """The longest run of equal consecutive values in ``z`` (1 when every sample differs from the last)."""
    if z.size == 0:
        return 0
    change = np.flatnonzero(np.diff(z) != 0)
    edges = np.concatenate([[-1], change, [z.size - 1]])
    return int(np.max(np.diff(edges)))


def _offset_plan(dc: DiscreteController, z_fed: np.ndarray, finite: np.ndarray, need: int) -> dict:
    """The offset drive fitted to the run's input at its end: ``ramp`` and ``hold`` samples and the ``target``
    offset, or ``skipped`` (why) when the run cannot carry it: no test, too short or not finite there, no room
    in the range for ``1.5 OFFSET_MAX_0`` beside its own ``|z[0]|``, no room under the jump limit for a drift
    beside its own motion per sample, or its ``z[0]`` repeating for more than ``STUCK_LIMIT`` samples (a loop at
    rest: the stuck test would answer first)."""
    env = dc.envelope
    B, dz = float(env.offset_max[0]), float(env.dz_max[0])
    if B <= 0:
        return {"skipped": "no offset test of z[0] (OFFSET_MAX_0 0)"}
    hold = int(math.ceil(3.0 * env.offset_time / dc.dt))
    extra = 2 * int(math.ceil(OFFSET_DRIVE * B / (0.5 * dz))) + hold  # the longest window the drift below takes
    if len(z_fed) < need + extra + 1 or not finite[-need - extra:].all():
        return {"skipped": f"the run has no {need + extra} finite input samples at its end for the offset drive"}
    window = z_fed[-need - extra:, 0]
    target = min(OFFSET_DRIVE * B, 0.9 * float(env.z_max[0]) - float(np.max(np.abs(window))))
    if target < 1.5 * B:
        return {"skipped": f"the range leaves no room for 1.5 OFFSET_MAX_0 beside the run's |z[0]| (at most "
                           f"{target:.3g})"}
    room = dz - float(np.max(np.abs(np.diff(window))))  # what the jump test leaves beside the run's own motion
    if room < 0.5 * dz:
        return {"skipped": "the run moves z[0] by more than half the jump limit per sample: no room for a drift"}
    S = int(env.stuck_limit)
    if S > 0 and max(_longest_repeat(window + v) for v in (-target, 0.0, target)) > S:
        return {"skipped": "the run's z[0] is at rest (repeated for more than STUCK_LIMIT samples): the stuck test "
                           "would answer first"}
    return {"ramp": int(math.ceil(target / (0.5 * room))), "hold": hold, "target": target}


def _offset(d: _Drive, nxt, dc: DiscreteController, plan: dict) -> tuple[dict, list[str]]:
    """Step 5 of the module notes: a drift of ``z[0]`` to ``plan["target"]`` latches FAULT with SENSOR_OFFSET."""
    env, host = dc.envelope, d.host
    B = float(env.offset_max[0])
    if "skipped" in plan:
        return {"skipped": plan["skipped"]}, []
    ramp, hold, target = plan["ramp"], plan["hold"], plan["target"]
    before = host.full_state()
    if before.soft < env.offset_arm:
        return {"skipped": f"the offset test is not armed yet (OFFSET_ARM {env.offset_arm} samples)"}, []
    sign = 1.0 if before.z_mean[0] >= 0 else -1.0
    step = target / ramp
    sts = []
    for j in range(ramp + hold):
        z = nxt()
        z[0] += sign * min(target, step * (j + 1))
        sts.append(d.step(z, f"offset {j}", check=j % OFFSET_CHECK_EVERY == 0)[1])
        if sts[-1] & _FAULT:
            break
    fault_at = next((j for j, s in enumerate(sts) if s & _FAULT), None)
    rec = {"offset": sign * target, "ramp_samples": ramp, "fault_at": fault_at,
           "sensor_offset": bool(sts[-1] & _OFFSET), "rejected": int(sum(1 for s in sts if s & _REJECTED))}
    host.set_full_state(before)  # the run goes on from the state before the offset
    if fault_at is None or not rec["sensor_offset"] or rec["rejected"]:
        return rec, [f"envelope drive: an offset of {target:.3g} on z[0] (OFFSET_MAX_0 {B:.3g}) did not latch FAULT "
                     f"with SENSOR_OFFSET within {ramp + hold} samples without a rejected sample (fault at "
                     f"{fault_at}, {rec['rejected']} rejected)"]
    return rec, []


def _burst_and_ramp(d: _Drive, nxt, injected, env) -> tuple[dict, dict, list[str]]:
    """Steps 5 and 6 of the module notes: a burst out of range latches FAULT, then the linear ramp to 0."""
    R, N = int(env.reject_limit), int(env.fault_ramp)
    fails = []
    span = 2.0 * float(env.z_max[0])
    sts = []
    for j in range(R + 1):
        u, st = d.step(injected(span if j % 2 == 0 else -span), f"burst {j}")
        sts.append(st)
    u_last = d.host.full_state().u_last.copy()  # the force the ramp starts from (latched with FAULT)
    fault_at = next((j for j, s in enumerate(sts) if s & _FAULT), None)
    burst = {"samples": R + 1, "fault_at": fault_at}
    if fault_at != R or not all(s & _REJECTED for s in sts):
        fails.append(f"envelope drive: a burst of {R + 1} rejected samples latched FAULT at sample {fault_at}, "
                     f"not {R} (REJECT_LIMIT {R})")
    ramp = [u]  # the latching sample returns the ramp's first value
    ramp_st = []
    for j in range(N + 3):
        u, st = d.step(nxt(), f"ramp {j}")
        ramp.append(u)
        ramp_st.append(st)
    ramp = np.array(ramp)
    jj = np.arange(len(ramp))[:, None]
    expected = u_last[None, :] * np.clip(N - 1 - jj, 0, None) / N
    # relative to the last force; the real type's smallest subnormal added: a force that has decayed to a subnormal
    # (a free response) is rounded to that spacing, not to 1e-5 of itself
    floor = float(np.finfo(np.float32 if d.host.manifest.real == "float" else np.float64).smallest_subnormal)
    err = float(np.max(np.maximum(np.abs(ramp - expected) - floor, 0.0))) / max(float(np.max(np.abs(u_last))), 1e-300)
    ramp_rec = {"samples": N, "u_last": u_last.tolist(), "max_rel_error": err,
                "fault_held": all(s & _FAULT for s in ramp_st), "zero_after": bool(np.all(ramp[N - 1:] == 0.0))}
    if err > 1e-5 or not ramp_rec["zero_after"]:
        fails.append(f"envelope drive: the fault ramp is not linear from the last force to 0 over {N} samples "
                     f"(max error {err:.3g} of the last force)")
    if not ramp_rec["fault_held"]:
        fails.append("envelope drive: FAULT cleared without <name>_init")
    return burst, ramp_rec, fails


def drive_envelope(host: HostController, dc: DiscreteController, z_fed: np.ndarray,
                   u_tol: float, states=None) -> tuple[dict, list[str]]:
    """Inject the module's sequence into the host library (see the module notes).

    Parameters
    ----------
    host : HostController
        The built C (its state is reset with ``<name>_init``).
    dc : DiscreteController
        The toolkit's step with the C's envelope.
    z_fed : ndarray (N, nz)
        The inputs the C saw in the scenario's run.
    u_tol : float
        Relative tolerance of the C's force against the toolkit's (0 for a double build).
    states : sequence of ControllerState, optional
        The C's whole state before each sample of the run (:class:`~.drivers.StateTrace`); without
        it the drive starts from ``<name>_init``.

    Returns
    -------
    record : dict
        ``verify.json`` ``envelope_drive``.
    failures : list of str
    """
    env, nz = dc.envelope, dc.nz
    z_fed = np.asarray(z_fed, dtype=float).reshape(-1, nz)
    R, N, S = int(env.reject_limit), int(env.fault_ramp), int(env.stuck_limit)
    orbit = dc.continuous.orbit
    budget = int(math.ceil(math.pi / (orbit.omega * dc.dt))) if orbit is not None else 0  # half a period
    need = R + N + S + budget + 14
    finite = np.all(np.isfinite(z_fed), axis=1)
    if len(z_fed) < need + 1 or not finite[-need:].all():
        return {"skipped": f"the run has no {need} finite input samples at its end"}, []
    offset_plan = _offset_plan(dc, z_fed, finite, need)
    need += offset_plan.get("ramp", 0) + offset_plan.get("hold", 0)
    d = _Drive(host, dc, u_tol)
    if states is not None and len(states) > len(z_fed) - need:
        k, warm = len(z_fed) - need - 1, 0
        host.set_full_state(states[k])
    else:
        k = max(0, min(WARM_SAMPLES, len(z_fed) - need - 1))
        host.init()
        for zk in z_fed[:k]:
            host.step(zk)  # what the C saw, NaN included
        warm = k
    if host.full_state().fault:  # nothing to drive: the run's own status names the FAULT and fails it
        return {"skipped": f"the C has FAULT latched at sample {k} of the run"}, []
    fails = []
    rec = {"start_sample": int(k), "warm_samples": warm}

    def nxt() -> np.ndarray:
        nonlocal k
        k += 1
        return z_fed[k - 1].copy()

    def injected(value: float) -> np.ndarray:
        z = nxt()
        z[0] = value
        return z

    for label, value in (("glitch", None), ("nan", math.nan)):
        rec[label], failed = _rejected_once(d, nxt, env, label, value)
        fails += failed
    rec["stuck"], failed = _stuck(d, nxt, env, budget)
    fails += failed
    rec["offset"], failed = _offset(d, nxt, dc, offset_plan)
    fails += failed
    burst, ramp, failed = _burst_and_ramp(d, nxt, injected, env)
    rec.update(burst=burst, ramp=ramp)
    fails += failed
    host.init()
    _, st = d.step(nxt(), "after init")
    rec["init_clears"] = not bool(st & _FAULT)
    if not rec["init_clears"]:
        fails.append(f"envelope drive: <name>_init did not clear FAULT (status {st})")
    rec["toolkit_mismatches"] = len(d.mismatches)
    if d.mismatches:
        fails.append(f"envelope drive: the C differs from the toolkit's step at {len(d.mismatches)} injected "
                     f"samples (first: {d.mismatches[0]})")
    return rec, fails
