"""Brushed DC motor + gearbox under a current-controlled drive (virtual plant part).

This is physics, not a mock: the armature circuit ``L di/dt = V - R i - e`` is
integrated exactly (zero-order-hold exponential solution) while a discrete PI
current controller, like the one inside a CiA 402 drive in cyclic torque
mode, computes the bridge voltage.

Sign and side conventions
-------------------------
* ``omega_wheel`` is the wheel angular velocity (rad/s), i.e. on the output
  side of the gearbox.  The motor shaft turns ``gear_ratio`` times faster.
* :meth:`DCMotor.step` returns the motor torque *at the wheel* (N m),
  ``gear_ratio * kt * gear_efficiency * i``.
* :meth:`DCMotor.friction_torque` returns the wheel-side friction as a value
  that is positive in the direction of ``omega``; the plant subtracts it::

      Mbar * ddtheta + V = tau_motor - friction + tau_d

Current-loop timing
-------------------
The drive's PI runs at ``current_loop_rate_hz`` (20 kHz by default, typical
of real drives).  A call to :meth:`DCMotor.step` with a plant step ``dt``
is split into ``n = ceil(dt * rate)`` equal sub-periods ``h = dt / n``; in
each the PI voltage is held and the RL circuit is advanced exactly.  The
exact exponential makes each sub-period unconditionally stable, and the
sub-division keeps the *sampled* PI loop stable for any ``dt`` (e.g. 1 ms
with L/R = 0.83 ms), which a single PI update per plant step would not be.
The back-EMF is held over the whole ``dt`` (the plant supplies one omega).

Hot path: :meth:`DCMotor.step`, :meth:`friction_torque` and the setters use
plain Python floats only; per-``dt`` constants are cached.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["MotorParams", "DCMotor", "IdealActuator"]


@dataclass(frozen=True)
class MotorParams:
    """Electrical and mechanical parameters of one wheel drive (motor + gearbox)."""

    resistance_ohm: float = 0.6
    """Armature (terminal) resistance R, ohm."""
    inductance_h: float = 0.5e-3
    """Armature inductance L, H.  0 gives an instantaneous (resistive) circuit."""
    kt_nm_per_a: float = 0.0263
    """Torque constant at the motor shaft, N m/A.  In SI, Ke = Kt (V s/rad)."""
    gear_ratio: float = 10.0
    """Gear reduction N (motor revolutions per wheel revolution), dimensionless."""
    gear_efficiency: float = 1.0
    """Gearbox efficiency eta in (0, 1], dimensionless (applied to torque only)."""
    supply_voltage_v: float = 24.0
    """DC-bus voltage; the bridge output is clipped to +/- this, V."""
    current_limit_a: float = 10.0
    """Drive current limit; current targets are clipped to +/- this, A."""
    rotor_inertia_kgm2: float = 0.0
    """Rotor inertia on the motor side, kg m^2 (see ``reflected_inertia``)."""
    viscous_friction_nms_per_rad: float = 0.0
    """Viscous friction coefficient on the wheel side, N m s/rad."""
    coulomb_friction_nm: float = 0.0
    """Coulomb friction torque magnitude on the wheel side, N m."""
    coulomb_smoothing_rad_s: float = 1e-3
    """Wheel speed scale of the tanh smoothing of sign(omega), rad/s (0 = hard sign)."""
    current_loop_bandwidth_hz: float = 1000.0
    """Closed-loop current bandwidth used to tune the PI (Kp = w L, Ki = w R), Hz."""
    current_loop_rate_hz: float = 20000.0
    """Sampling rate of the drive's PI current loop, Hz (sub-steps of ``step``)."""

    def __post_init__(self) -> None:
        positive = (
            "resistance_ohm",
            "kt_nm_per_a",
            "gear_ratio",
            "supply_voltage_v",
            "current_limit_a",
            "current_loop_bandwidth_hz",
            "current_loop_rate_hz",
        )
        non_negative = (
            "inductance_h",
            "rotor_inertia_kgm2",
            "viscous_friction_nms_per_rad",
            "coulomb_friction_nm",
            "coulomb_smoothing_rad_s",
        )
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ValueError(f"MotorParams: field {name!r}: bad value {v!r}: must be a finite number > 0")
        for name in non_negative:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"MotorParams: field {name!r}: bad value {v!r}: must be a finite number >= 0")
        eta = self.gear_efficiency
        if not (isinstance(eta, (int, float)) and 0.0 < eta <= 1.0):
            raise ValueError(f"MotorParams: field 'gear_efficiency': bad value {eta!r}: must be in (0, 1]")

    @property
    def wheel_torque_constant(self) -> float:
        """Torque per amp at the wheel, ``gear_ratio * kt * gear_efficiency``, N m/A."""
        return self.gear_ratio * self.kt_nm_per_a * self.gear_efficiency

    @property
    def back_emf_constant_wheel(self) -> float:
        """Back-EMF per wheel rad/s, ``Ke * gear_ratio`` (Ke = Kt), V s/rad."""
        return self.kt_nm_per_a * self.gear_ratio

    @property
    def reflected_inertia(self) -> float:
        """Rotor inertia seen at the wheel, ``rotor_inertia * gear_ratio**2``, kg m^2."""
        return self.rotor_inertia_kgm2 * self.gear_ratio * self.gear_ratio

    @property
    def current_kp(self) -> float:
        """PI proportional gain ``2 pi bw L``, V/A."""
        return 2.0 * math.pi * self.current_loop_bandwidth_hz * self.inductance_h

    @property
    def current_ki(self) -> float:
        """PI integral gain ``2 pi bw R``, V/(A s)."""
        return 2.0 * math.pi * self.current_loop_bandwidth_hz * self.resistance_ohm


class _WheelActuator:
    """Shared friction model and constants (wheel side)."""

    __slots__ = ("params", "_kt_w", "_visc", "_coul", "_inv_smooth")

    def __init__(self, params: MotorParams | None) -> None:
        p = MotorParams() if params is None else params
        self.params = p
        self._kt_w = p.wheel_torque_constant
        self._visc = float(p.viscous_friction_nms_per_rad)
        self._coul = float(p.coulomb_friction_nm)
        s = float(p.coulomb_smoothing_rad_s)
        self._inv_smooth = 1.0 / s if s > 0.0 else 0.0

    def friction_torque(self, omega_wheel: float) -> float:
        """Wheel-side friction ``b omega + Tc tanh(omega / smoothing)``, N m.

        Positive in the direction of ``omega`` (so it opposes motion once the
        plant subtracts it).  With ``coulomb_smoothing_rad_s == 0`` the
        Coulomb part is ``Tc * sign(omega)`` (0 at rest).
        """
        inv = self._inv_smooth
        if inv:
            return self._visc * omega_wheel + self._coul * math.tanh(omega_wheel * inv)
        if omega_wheel > 0.0:
            return self._visc * omega_wheel + self._coul
        if omega_wheel < 0.0:
            return self._visc * omega_wheel - self._coul
        return 0.0


class DCMotor(_WheelActuator):
    """Brushed DC motor + gearbox driven by a PI current controller.

    State: armature ``current`` (A) and the PI integrator (V).
    """

    __slots__ = (
        "_i",
        "_x",
        "_i_ref",
        "_v",
        "_v_cmd",
        "_voltage_mode",
        "_kp",
        "_ki",
        "_vmax",
        "_ilim",
        "_ke_w",
        "_r",
        "_l",
        "_rate",
        "_dt",
        "_n",
        "_a",
        "_b",
        "_kih",
        "_a_dt",
        "_b_dt",
    )

    def __init__(self, params: MotorParams | None = None) -> None:
        super().__init__(params)
        p = self.params
        self._kp = p.current_kp
        self._ki = p.current_ki
        self._vmax = float(p.supply_voltage_v)
        self._ilim = float(p.current_limit_a)
        self._ke_w = p.back_emf_constant_wheel
        self._r = float(p.resistance_ohm)
        self._l = float(p.inductance_h)
        self._rate = float(p.current_loop_rate_hz)
        self._dt = -1.0
        self._n = 0
        self._a = self._b = self._kih = self._a_dt = self._b_dt = 0.0
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, current: float = 0.0) -> None:
        """Set the armature current (A), clear the integrator and targets; current mode."""
        self._i = float(current)
        self._x = 0.0
        self._i_ref = 0.0
        self._v = 0.0
        self._v_cmd = 0.0
        self._voltage_mode = False

    @property
    def current(self) -> float:
        """True armature current, A."""
        return self._i

    @property
    def current_target(self) -> float:
        """Current target after clipping to the current limit, A."""
        return self._i_ref

    @property
    def voltage(self) -> float:
        """Bridge voltage applied during the last current-loop period, V."""
        return self._v

    @property
    def torque(self) -> float:
        """Present motor torque at the wheel, ``wheel_torque_constant * current``, N m."""
        return self._kt_w * self._i

    def back_emf(self, omega_wheel: float) -> float:
        """Back-EMF ``Ke * gear_ratio * omega_wheel``, V."""
        return self._ke_w * omega_wheel

    # --------------------------------------------------------------- commands
    def set_current_target(self, i_ref: float) -> None:
        """Current-mode command (A), clipped to +/- ``current_limit_a``."""
        lim = self._ilim
        if i_ref > lim:
            i_ref = lim
        elif i_ref < -lim:
            i_ref = -lim
        self._i_ref = float(i_ref)
        self._voltage_mode = False

    def set_torque_target(self, tau_wheel: float) -> None:
        """Wheel-torque command (N m), converted via ``wheel_torque_constant``."""
        self.set_current_target(tau_wheel / self._kt_w)

    def set_voltage_command(self, v: float) -> None:
        """Open-loop voltage mode (PI disabled): hold ``v`` (V, clipped to supply).

        The next :meth:`set_current_target` / :meth:`set_torque_target`
        returns to current mode with a cleared integrator.
        """
        vmax = self._vmax
        if v > vmax:
            v = vmax
        elif v < -vmax:
            v = -vmax
        self._v_cmd = float(v)
        self._voltage_mode = True
        self._x = 0.0

    # ------------------------------------------------------------ integration
    def _set_dt(self, dt: float) -> None:
        if not dt >= 0.0 or not math.isfinite(dt):
            raise ValueError(f"DCMotor.step: bad dt {dt!r}: must be finite and >= 0")
        self._dt = dt
        if dt == 0.0:
            self._n = 0
            return
        n = max(1, math.ceil(dt * self._rate - 1e-9))
        h = dt / n
        r, l = self._r, self._l
        self._n = n
        self._a = math.exp(-r * h / l) if l > 0.0 else 0.0
        self._b = (1.0 - self._a) / r
        self._kih = self._ki * h
        self._a_dt = math.exp(-r * dt / l) if l > 0.0 else 0.0
        self._b_dt = (1.0 - self._a_dt) / r

    def step(self, omega_wheel: float, dt: float) -> float:
        """Advance the electrical state by ``dt`` (s) at wheel speed ``omega_wheel`` (rad/s).

        Returns the motor torque at the wheel after the step, N m.
        """
        if dt != self._dt:
            self._set_dt(dt)
        n = self._n
        if n == 0:
            return self._kt_w * self._i
        e = self._ke_w * omega_wheel
        if self._voltage_mode:
            v = self._v_cmd
            i = self._a_dt * self._i + self._b_dt * (v - e)
        else:
            a = self._a
            b = self._b
            kp = self._kp
            kih = self._kih
            vmax = self._vmax
            ref = self._i_ref
            x = self._x
            i = self._i
            v = 0.0
            for _ in range(n):
                err = ref - i
                v = kp * err + x
                if v > vmax:
                    v = vmax
                    if err < 0.0:  # conditional integration (anti-windup)
                        x += kih * err
                elif v < -vmax:
                    v = -vmax
                    if err > 0.0:
                        x += kih * err
                else:
                    x += kih * err
                if x > vmax:
                    x = vmax
                elif x < -vmax:
                    x = -vmax
                i = a * i + b * (v - e)
            self._x = x
        self._v = v
        self._i = i
        return self._kt_w * i


class IdealActuator(_WheelActuator):
    """Ideal torque source ('paper' fidelity): the wheel torque equals the command.

    Same interface as :class:`DCMotor`; no current limit, no electrical lag.
    ``current`` is reported as ``torque / wheel_torque_constant``.
    """

    __slots__ = ("_tau",)

    def __init__(self, params: MotorParams | None = None) -> None:
        super().__init__(params)
        self._tau = 0.0

    def reset(self, current: float = 0.0) -> None:
        """Set the (notional) current, A."""
        self._tau = self._kt_w * float(current)

    @property
    def current(self) -> float:
        """Notional current ``torque / wheel_torque_constant``, A."""
        return self._tau / self._kt_w

    @property
    def current_target(self) -> float:
        """Same as ``current`` (no lag), A."""
        return self._tau / self._kt_w

    @property
    def voltage(self) -> float:
        """Not modelled; always 0.0, V."""
        return 0.0

    @property
    def torque(self) -> float:
        """Commanded (= actual) wheel torque, N m."""
        return self._tau

    def back_emf(self, omega_wheel: float) -> float:
        """Back-EMF ``Ke * gear_ratio * omega_wheel`` (informational), V."""
        return self.params.back_emf_constant_wheel * omega_wheel

    def set_torque_target(self, tau_wheel: float) -> None:
        """Wheel-torque command, applied exactly, N m."""
        self._tau = float(tau_wheel)

    def set_current_target(self, i_ref: float) -> None:
        """Current command (A), applied exactly as ``wheel_torque_constant * i_ref`` (no limit)."""
        self._tau = self._kt_w * float(i_ref)

    def step(self, omega_wheel: float, dt: float) -> float:
        """Return the commanded wheel torque (N m); ``omega_wheel`` and ``dt`` are ignored."""
        return self._tau
