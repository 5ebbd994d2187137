"""Rigid-body plant of the WMR, integrated with a fixed-step third-order method.

The equations are ``controller.models.wmr`` (Eq. 42), run here with the robot's true
parameters. Torques are held over a step (zero-order hold, as a PWM drive or a sampled
controller applies them); the disturbance is evaluated at every stage, so a harmonic
disturbance is integrated to third order like Simulink's ODE3 would.

State: axle midpoint (X, Y), heading phi, the ground-rolling angle psi of each wheel,
wheel speeds (w_r, w_l), and each encoder's extra rotation from wheel slip.

Wheel slip (a kinematic model, see docs/decisions.md): while a wheel's traction factor
k < 1, only k of its motor torque reaches the ground, and the wheel (hence its encoder)
turns 1/k times as fast as it rolls; the extra rotation stays in the encoder, so the
controller's odometry drifts as on a real robot.
"""

from __future__ import annotations

import math

from controller.models.wmr import WMRModel, WMRParams

#: Bogacki-Shampine (ODE3) stage times and weights.
BS3_C = (0.0, 0.5, 0.75)
BS3_W = (2.0 / 9.0, 1.0 / 3.0, 4.0 / 9.0)
MIN_TRACTION = 0.05


class WMRPlant:
    """The robot's body and wheels; ``step`` advances by ``h`` with held motor torques."""

    __slots__ = (
        "model",
        "d",
        "t",
        "X",
        "Y",
        "phi",
        "psi_r",
        "psi_l",
        "w_r",
        "w_l",
        "slip_r",
        "slip_l",
        "visc",
        "coul",
        "smooth",
    )

    #: smoothing used for Coulomb friction when the configured one is 0 ("hard sign"):
    #: small enough to be a sign at any speed a wheel moves at, finite for the integrator
    HARD_SIGN_SMOOTHING = 1e-9

    def __init__(
        self,
        params: WMRParams,
        pose=(0.0, 0.0, 0.0),
        *,
        extra_wheel_inertia: float = 0.0,
        viscous_friction: float = 0.0,
        coulomb_friction: float = 0.0,
        coulomb_smoothing: float = 1e-3,
    ) -> None:
        self.model = WMRModel(params, extra_wheel_inertia)
        self.d = params.d
        self.visc, self.coul = viscous_friction, coulomb_friction
        self.smooth = coulomb_smoothing if coulomb_smoothing > 0.0 else self.HARD_SIGN_SMOOTHING
        self.t = 0.0
        self.set_point_pose(*pose)
        self.psi_r = self.psi_l = 0.0
        self.w_r = self.w_l = 0.0
        self.slip_r = self.slip_l = 0.0

    def set_point_pose(self, x: float, y: float, phi: float) -> None:
        """Place the robot so that its tracked point C is at (x, y) with heading phi."""
        self.phi = phi
        self.X = x - self.d * math.cos(phi)
        self.Y = y - self.d * math.sin(phi)

    # ------------------------------------------------------------------ outputs
    @property
    def point_pose(self) -> tuple[float, float, float]:
        """Pose of the tracked point C: (x, y, phi) - the emulator's truth."""
        return (self.X + self.d * math.cos(self.phi), self.Y + self.d * math.sin(self.phi), self.phi)

    @property
    def wheel_angles(self) -> tuple[float, float]:
        """Angles the wheels (and encoders) have turned, slip included."""
        return self.psi_r + self.slip_r, self.psi_l + self.slip_l

    def friction(self, w: float) -> float:
        """Viscous plus smoothed Coulomb friction torque at a wheel (opposes motion).

        ``step``'s midpoint branch writes the same expression out for speed."""
        return self.visc * w + self.coul * math.tanh(w / self.smooth)

    def kinetic_energy(self) -> float:
        return self.model.kinetic_energy(self.w_r, self.w_l)

    # ---------------------------------------------------------------- dynamics
    def _accel(self, t, w_r, w_l, tm_r, tm_l, disturbance):
        """Wheel accelerations (Eq. 42) with motor torque, friction and disturbance."""
        if disturbance is not None:
            d_r, d_l = disturbance.torque(t)
            tm_r += d_r
            tm_l += d_l
        if self.visc or self.coul:
            tm_r -= self.friction(w_r)
            tm_l -= self.friction(w_l)
        return self.model.wheel_accelerations(w_r, w_l, tm_r, tm_l)

    def step(self, h: float, tm_r: float, tm_l: float, disturbance=None, order: int = 3) -> None:
        """Advance by h seconds with motor torques held: ODE3 (Bogacki-Shampine, the
        'paper' profile's Simulink solver) or, with ``order=2``, the explicit midpoint
        rule (enough at the realistic profile's >= 10 kHz, and a third cheaper)."""
        t = self.t
        if disturbance is not None:
            k_r, k_l = disturbance.traction(t)
            k_r = max(k_r, MIN_TRACTION)
            k_l = max(k_l, MIN_TRACTION)
            tm_r *= k_r
            tm_l *= k_l
        else:
            k_r = k_l = 1.0
        m = self.model
        hr, e = m.half_r, m.e
        phi0, w_r0, w_l0 = self.phi, self.w_r, self.w_l
        v1, o1 = hr * (w_r0 + w_l0), e * (w_r0 - w_l0)
        if order == 2:
            # explicit midpoint, Eq. 42 written out (this runs ten times a period)
            inv11, inv12, kd = m.inv11, m.inv12, m.k_mc_d
            visc, coul, sm = self.visc, self.coul, self.smooth
            tanh = math.tanh
            fr_r, fr_l = tm_r, tm_l
            if disturbance is not None:
                d_r, d_l = disturbance.torque(t)
                fr_r += d_r
                fr_l += d_l
            if visc or coul:
                fr_r -= visc * w_r0 + coul * tanh(w_r0 / sm)
                fr_l -= visc * w_l0 + coul * tanh(w_l0 / sm)
            common = -hr * kd * o1 * o1
            cross = e * kd * v1 * o1
            fr_r -= common + cross
            fr_l -= common - cross
            w_r2 = w_r0 + 0.5 * h * (inv11 * fr_r + inv12 * fr_l)
            w_l2 = w_l0 + 0.5 * h * (inv12 * fr_r + inv11 * fr_l)
            p2 = phi0 + 0.5 * h * o1
            v2, o2 = hr * (w_r2 + w_l2), e * (w_r2 - w_l2)
            fr_r, fr_l = tm_r, tm_l
            if disturbance is not None:
                d_r, d_l = disturbance.torque(t + 0.5 * h)
                fr_r += d_r
                fr_l += d_l
            if visc or coul:
                fr_r -= visc * w_r2 + coul * tanh(w_r2 / sm)
                fr_l -= visc * w_l2 + coul * tanh(w_l2 / sm)
            common = -hr * kd * o2 * o2
            cross = e * kd * v2 * o2
            fr_r -= common + cross
            fr_l -= common - cross
            self.X += h * v2 * math.cos(p2)
            self.Y += h * v2 * math.sin(p2)
            self.phi = phi0 + h * o2
            dpsi_r, dpsi_l = h * w_r2, h * w_l2
            self.w_r = w_r0 + h * (inv11 * fr_r + inv12 * fr_l)
            self.w_l = w_l0 + h * (inv12 * fr_r + inv11 * fr_l)
        else:
            a1r, a1l = self._accel(t, w_r0, w_l0, tm_r, tm_l, disturbance)
            p2 = phi0 + 0.5 * h * o1
            w_r2, w_l2 = w_r0 + 0.5 * h * a1r, w_l0 + 0.5 * h * a1l
            a2r, a2l = self._accel(t + 0.5 * h, w_r2, w_l2, tm_r, tm_l, disturbance)
            v2, o2 = hr * (w_r2 + w_l2), e * (w_r2 - w_l2)
            p3 = phi0 + 0.75 * h * o2
            w_r3, w_l3 = w_r0 + 0.75 * h * a2r, w_l0 + 0.75 * h * a2l
            a3r, a3l = self._accel(t + 0.75 * h, w_r3, w_l3, tm_r, tm_l, disturbance)
            v3, o3 = hr * (w_r3 + w_l3), e * (w_r3 - w_l3)
            c1, c2, c3 = BS3_W[0] * h, BS3_W[1] * h, BS3_W[2] * h
            self.X += c1 * v1 * math.cos(phi0) + c2 * v2 * math.cos(p2) + c3 * v3 * math.cos(p3)
            self.Y += c1 * v1 * math.sin(phi0) + c2 * v2 * math.sin(p2) + c3 * v3 * math.sin(p3)
            self.phi = phi0 + c1 * o1 + c2 * o2 + c3 * o3
            dpsi_r = c1 * w_r0 + c2 * w_r2 + c3 * w_r3
            dpsi_l = c1 * w_l0 + c2 * w_l2 + c3 * w_l3
            self.w_r = w_r0 + c1 * a1r + c2 * a2r + c3 * a3r
            self.w_l = w_l0 + c1 * a1l + c2 * a2l + c3 * a3l
        self.psi_r += dpsi_r
        self.psi_l += dpsi_l
        if k_r < 1.0:
            self.slip_r += dpsi_r * (1.0 / k_r - 1.0)
        if k_l < 1.0:
            self.slip_l += dpsi_l * (1.0 / k_l - 1.0)
        self.t = t + h

    def acceleration_response(self, h: float, disturbance=None):
        """Affine map tau -> wheel acceleration over the next step of length h.

        Returns (A, b) with ddtheta = A tau + b, A = Mbar^-1 diag(k), and b from the
        friction, Eq. 42's n(eta) at the current speeds and the disturbance averaged
        with the ODE3 weights over [t, t + h]. This is what an AFC loop solved as an
        algebraic loop knows (the acceleration of the same instant): an idealisation
        that explains paper 000's 1e-5 mm errors, not something a sensor provides.
        """
        t = self.t
        if disturbance is None:
            d_r = d_l = 0.0
            k_r = k_l = 1.0
        else:
            d_r = d_l = 0.0
            for c, w in zip(BS3_C, BS3_W):
                tr, tl = disturbance.torque(t + c * h)
                d_r += w * tr
                d_l += w * tl
            k_r, k_l = disturbance.traction(t)
            k_r, k_l = max(k_r, MIN_TRACTION), max(k_l, MIN_TRACTION)
        m = self.model
        b_r, b_l = m.wheel_accelerations(
            self.w_r, self.w_l, d_r - self.friction(self.w_r), d_l - self.friction(self.w_l)
        )
        a = ((m.inv11 * k_r, m.inv12 * k_l), (m.inv12 * k_r, m.inv11 * k_l))
        return a, (b_r, b_l)
