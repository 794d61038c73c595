"""Control laws, written once for numba scalars and numpy rows (like the model kernels).

Each law is ``law(y, ref, state, gains, ch, ts) -> u_cmd`` with

- ``y``: measured ``(theta1 [rad], omega1 [rad/s], p_a [Pa], p_b [Pa], theta2 [rad])``,
- ``ref``: the reference jet ``(theta_d, theta_d', theta_d'', theta_d''')`` (rad, s),
- ``state``: the controller's memory, updated in place,
- ``gains``: the controller's parameters (see each law),
- ``ch``: the controller's *own* constants (for the arm an :meth:`ArmModel.pack` column),
  which may differ from the plant's (robustness runs), followed by three numbers the loop
  appends: the ends of the command range and the holding command (:func:`command_limits`),
- ``ts``: the sample time (s).

The result is the command before clipping to the plant's command range (the loop clips and
counts saturation): for the arm the valve command in [-1, 1]. The arm's sliding-mode laws
follow docs/controllers.md section 1: the valve drives pressure rates, so the input appears in the
jerk, ``theta1''' = f(x) + p(x) u``. :func:`joint_smc` is the pressure-regulated joint's
(:mod:`pamid.models.elbow`), whose command is a differential pressure (bar).

**Lane form.** A law may also take a last argument ``w``: then ``y``, ``state`` and ``gains``
are blocks with one column per candidate, read with :func:`~pamid.models.ops.col` and
written with :func:`~pamid.models.ops.put`, and the law is an :func:`~pamid.models.ops.inlined`
function. The closed loop then runs it for a whole block of candidates in one loop that
LLVM vectorises (:mod:`pamid.control.loop`); called without ``w`` it is the scalar law.
:func:`hosmc`, :func:`smc2` and :func:`pid` are written so; a law with a libm call
(``**``, ``tanh``, ``exp``, ``sin``: :func:`tsmc`, :func:`joint_smc`) stays scalar, as does
any ``register_jitable`` law of the user's. Both run with IEEE arithmetic (no fast-math), so
a lane-form law gives its scalar form's numbers bit for bit.
"""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

from pamid.models.arm import (
    BSQ,
    GAIN,
    GAMMA,
    KN,
    L0,
    PATM,
    PS,
    RT,
    B,
    R,
    arm_inertia,
    muscle_force,
    muscle_volume,
    valve_psi,
)
from pamid.models.elbow import (
    BV as EL_BV,
    FC as EL_FC,
    FP as EL_FP,
    FS as EL_FS,
    MGL as EL_MGL,
    N_CONSTS as EL_N,
    OFF as EL_OFF,
    WC as EL_WC,
    WS as EL_WS,
    ZH as EL_ZH,
    J as EL_J,
    differential_for_torque,
)
from pamid.models.ops import col, inlined, put, where

#: rows of the joint controller's constants after the packed model's: the mean pressure p0 (Pa
#: gauge) and 1 for Dahl's friction (``constants.friction: dahl``), 0 for the smooth Coulomb friction
EL_P0, EL_DAHL = EL_N, EL_N + 1

__all__ = ["jerk_model", "hosmc", "smc2", "tsmc", "pid", "sat", "command_limits", "joint_smc", "joint_friction"]


@inlined
def sat(s, phi):
    """Boundary-layer switch: sign(s) if |s| > phi, else s / phi (phi = 0: pure sign)."""
    inside = np.abs(s) <= phi
    return where(inside & (phi > 0.0), s / where(phi > 0.0, phi, 1.0), np.sign(s))


@inlined
def jerk_model(theta, omega, pa, pb, theta2, ch):
    """The controller's model of docs/controllers.md section 1 at a measured state.

    Returns ``(acc, f, p_plus, p_minus)``: theta1'' (rad/s^2) from the measured pressures,
    the drift f(x) (rad/s^3) and the input gains p(x) (rad/s^3 per unit opening) for
    u > 0 (b charges from the supply, a vents) and u < 0 (the reverse).
    """
    r = ch[R]
    b2 = ch[BSQ]
    kn = ch[KN]
    la = ch[L0] + r * theta
    lb = ch[L0] - r * theta
    ka = (3.0 * la * la - b2) * kn
    kb = (3.0 * lb * lb - b2) * kn
    inertia = arm_inertia(theta2, ch)
    fa = muscle_force(pa, la, b2, kn, ch[PATM])
    fb = muscle_force(pb, lb, b2, kn, ch[PATM])
    acc = (r * (fb - fa) - ch[B] * omega) / inertia
    va = muscle_volume(la, b2, kn)
    vb = muscle_volume(lb, b2, kn)
    dva = (b2 - 3.0 * la * la) * kn * (r * omega)
    dvb = -(b2 - 3.0 * lb * lb) * kn * (r * omega)
    dka = 6.0 * la * r * kn
    dkb = -6.0 * lb * r * kn
    g = ch[GAMMA]
    f = (r / inertia) * (
        dkb * omega * (pb - ch[PATM]) - dka * omega * (pa - ch[PATM]) - kb * g * pb * dvb / vb + ka * g * pa * dva / va
    ) - (ch[B] / inertia) * acc
    scale = r * g * ch[RT] / inertia
    p_plus = scale * (kb * valve_psi(ch[PS], pb, ch) / vb + ka * valve_psi(pa, ch[PATM], ch) / va)
    p_minus = scale * (kb * valve_psi(pb, ch[PATM], ch) / vb + ka * valve_psi(ch[PS], pa, ch) / va)
    return acc, f, p_plus, p_minus


@inlined
def _invert(v, p_plus, p_minus, ch):
    """u = v / p+ if v >= 0 else v / p-; then u_cmd = u / Gain."""
    u = where(v >= 0.0, v / p_plus, v / p_minus)
    return u / ch[GAIN]


@inlined
def hosmc(y, ref, state, gains, ch, ts, w=None):
    """High-order sliding mode (docs/controllers.md section 1). gains = (lambda [1/s], G [rad/s^3], phi).

    e = theta1 - theta_d; S = e'' + 3 l e' + 3 l^2 e + l^3 int(e) (rectangular integral,
    state[0]); v = theta_d''' - f - 3 l e'' - 3 l^2 e' - l^3 e - G sw(S). Lane form with ``w``.
    """
    lam = col(gains, 0, w)
    y0 = col(y, 0, w)
    acc, f, pp, pm = jerk_model(y0, col(y, 1, w), col(y, 2, w), col(y, 3, w), col(y, 4, w), ch)
    e = y0 - ref[0]
    e1 = col(y, 1, w) - ref[1]
    e2 = acc - ref[2]
    integral = col(state, 0, w) + e * ts
    put(state, 0, w, integral)
    s = e2 + 3.0 * lam * e1 + 3.0 * lam * lam * e + lam * lam * lam * integral
    sw = sat(s, col(gains, 2, w))
    v = ref[3] - f - 3.0 * lam * e2 - 3.0 * lam * lam * e1 - lam * lam * lam * e - col(gains, 1, w) * sw
    return _invert(v, pp, pm, ch)


@inlined
def smc2(y, ref, state, gains, ch, ts, w=None):
    """Second-order surface S = e'' + C1 e' + C2 e, reaching law -G sat(S/phi).
    gains = (C1 [1/s], C2 [1/s^2], G [rad/s^3], phi); v = theta_d''' - f - C1 e'' - C2 e' - G sw(S).
    Lane form with ``w``."""
    y0 = col(y, 0, w)
    acc, f, pp, pm = jerk_model(y0, col(y, 1, w), col(y, 2, w), col(y, 3, w), col(y, 4, w), ch)
    e = y0 - ref[0]
    e1 = col(y, 1, w) - ref[1]
    e2 = acc - ref[2]
    c1 = col(gains, 0, w)
    c2 = col(gains, 1, w)
    s = e2 + c1 * e1 + c2 * e
    v = ref[3] - f - c1 * e2 - c2 * e1 - col(gains, 2, w) * sat(s, col(gains, 3, w))
    return _invert(v, pp, pm, ch)


@register_jitable
def _sig(x, a):
    """sig(x)^a = |x|^a sign(x)."""
    return np.abs(x) ** a * np.sign(x)


@register_jitable
def tsmc(y, ref, state, gains, ch, ts):
    """Terminal surface S = e'' + beta2 sig(e')^alpha2 + beta1 sig(e)^(1/alpha1).

    gains = (alpha1, alpha2, beta1, beta2, phi, G). Equivalent control from dS/dt = -G sw(S):
    v = theta_d''' - f - beta2 alpha2 |e'|^(alpha2-1) e'' - (beta1/alpha1) |e|^(1/alpha1-1) e' - G sw(S),
    with |e|, |e'| floored at 1e-9 so the terminal terms stay finite at e = 0.
    """
    a1 = gains[0]
    a2 = gains[1]
    acc, f, pp, pm = jerk_model(y[0], y[1], y[2], y[3], y[4], ch)
    e = y[0] - ref[0]
    e1 = y[1] - ref[1]
    e2 = acc - ref[2]
    s = e2 + gains[3] * _sig(e1, a2) + gains[2] * _sig(e, 1.0 / a1)
    ae = np.maximum(np.abs(e), 1e-9)
    ae1 = np.maximum(np.abs(e1), 1e-9)
    v = (
        ref[3]
        - f
        - gains[3] * a2 * ae1 ** (a2 - 1.0) * e2
        - (gains[2] / a1) * ae ** (1.0 / a1 - 1.0) * e1
        - gains[5] * sat(s, gains[4])
    )
    return _invert(v, pp, pm, ch)


@inlined
def pid_update(error, state, kp, ki, kd, tf, lo, hi, ts, w=None):
    """Parallel PID with a filtered derivative and clamping anti-windup.

    ``u = kp e + ki I + kd D``; D is de/dt through a first-order filter of time constant
    ``tf`` (s, backward Euler; ``tf = 0`` is the raw backward difference); I integrates e
    (rectangular) only while the output stays within ``[lo, hi]``. state = (I, D, e_prev,
    started). Units: those of the gains (output per error unit). With ``w``: lane ``w`` of a
    state block.
    """
    de = where(col(state, 3, w) > 0.0, (error - col(state, 2, w)) / ts, 0.0)
    d = col(state, 1, w) + (ts / (tf + ts)) * (de - col(state, 1, w))
    put(state, 1, w, d)
    put(state, 2, w, error)
    put(state, 3, w, 1.0)
    trial = col(state, 0, w) + error * ts
    u_try = kp * error + ki * trial + kd * d
    ok = (u_try <= hi) & (u_try >= lo)
    integral = where(ok, trial, col(state, 0, w))
    put(state, 0, w, integral)
    return kp * error + ki * integral + kd * d


@inlined
def command_limits(ch):
    """``(lo, hi, hold)``: the command range and the holding command, the last three rows of
    the controller's constants ``ch`` (appended by the loop; the arm: -1, 1, 0)."""
    n = ch.shape[0]
    return ch[n - 3], ch[n - 2], ch[n - 1]


@inlined
def pid(y, ref, state, gains, ch, ts, w=None):
    """PID on the angle error r - y[0] (the measured tracked angle), output in the plant's
    command units (the arm: valve units; the joint: bar of differential pressure).

    gains = (kp, ki, kd, tf [s], error_scale): the error is multiplied by error_scale first
    (1 for rad, 180/pi for deg), so kp is in command units per error unit. The anti-windup
    holds the integral at the plant's command range, and the integral starts from the
    holding command (hold / ki, when ki > 0: a bumpless start; the arm's hold is 0).
    """
    lo, hi, hold = command_limits(ch)
    ki = col(gains, 1, w)
    error = (ref[0] - col(y, 0, w)) * col(gains, 4, w)
    start = (col(state, 3, w) <= 0.0) & (ki > 0.0)
    put(state, 0, w, where(start, hold / where(ki > 0.0, ki, 1.0), col(state, 0, w)))
    return pid_update(error, state, col(gains, 0, w), ki, col(gains, 2, w), col(gains, 3, w), lo, hi, ts, w)


@register_jitable
def _dahl_step(z, v, ts, zh):
    """Dahl's friction state z (rad) after ``ts`` at the rate ``v`` held: z' = v - |v| z / zh,
    solved exactly (z tends to zh sign(v) with the time constant zh / |v|)."""
    target = zh * np.sign(v)
    return target + (z - target) * np.exp(-np.abs(v) * ts / zh)


@register_jitable
def joint_friction(v, z, ch):
    """The controller's model of the joint's friction (N m) at the rate ``v`` (rad/s), besides the
    viscous B omega: (Fc + 2 Fp p0) z / zh with Dahl's friction (``ch``'s Dahl row 1), else
    (Fc + 2 Fp p0) tanh(v / omega_c), plus Fs exp(-(v / ws)^2) tanh(v / omega_c) (Stribeck)."""
    smooth = np.tanh(v / ch[EL_WC])
    level = ch[EL_FC] + 2.0 * ch[EL_FP] * ch[EL_P0]
    vs = v / ch[EL_WS]
    return level * where(ch[EL_DAHL] > 0.0, z / ch[EL_ZH], smooth) + ch[EL_FS] * np.exp(-vs * vs) * smooth


@register_jitable
def joint_smc(y, ref, state, gains, ch, ts):
    """Sliding mode for the pressure-regulated joint (:mod:`pamid.models.elbow`), command in bar
    of differential pressure p1 - p2 around the mean pressure p0 (docs/controllers.md section 8).

    gains = (lambda [1/s], G [rad/s^2], phi [rad/s], lead [s]); ``ch``: the controller's own
    joint constants (an :meth:`ElbowModel.pack` column), then p0 (Pa gauge) and the Dahl flag,
    then the loop's command limits. With e = theta - theta_d and the measured omega:

    - surface s = e' + lambda e (rad/s);
    - desired acceleration a = theta_d'' - lambda e' - G sw(s), sw the boundary-layer switch
      of width phi (:func:`sat`), so that ds/dt = -G sw(s) on the model;
    - the model's torque T = J a + B omega + F + mgl sin(theta + offset), the friction F of the
      reference's motion (:func:`joint_friction`; Dahl's state z runs on theta_d', state[2]);
    - d (bar): the differential pressure that gives T at theta (:func:`differential_for_torque`);
    - a lead on the reference's own differential pressure d_r (the same with a = theta_d'',
      omega = theta_d', theta = theta_d), against the regulators' lag: u = d + lead
      (d_r - d_r,prev) / Ts (no rate on the first sample). It leads the feedforward only: on the
      feedback it would differentiate the sensors' noise. state = (d_r,prev, started, z).
    """
    first = state[1] <= 0.0
    state[2] = where(ch[EL_DAHL] > 0.0, _dahl_step(state[2], ref[1], ts, ch[EL_ZH]), 0.0)
    friction = joint_friction(ref[1], state[2], ch)
    lam = gains[0]
    e = y[0] - ref[0]
    e1 = y[1] - ref[1]
    s = e1 + lam * e
    acc = ref[2] - lam * e1 - gains[1] * sat(s, gains[2])
    torque = ch[EL_J] * acc + ch[EL_BV] * y[1] + friction + ch[EL_MGL] * np.sin(y[0] + ch[EL_OFF])
    d = differential_for_torque(y[0], torque, ch[EL_P0], ch) / 1e5
    t_ref = ch[EL_J] * ref[2] + ch[EL_BV] * ref[1] + friction + ch[EL_MGL] * np.sin(ref[0] + ch[EL_OFF])
    d_ref = differential_for_torque(ref[0], t_ref, ch[EL_P0], ch) / 1e5
    rate = where(first, 0.0, (d_ref - state[0]) / ts)
    state[0] = d_ref
    state[1] = 1.0
    return d + gains[3] * rate
