"""The in-process emulator: plant, DC motors, encoders and current sensors.

Two fidelity profiles (``FIDELITY_PROFILES``):

* ``paper``: ideal actuators (torque = command), ideal sensors (exact angles as
  fractional counts, exact currents), the plant stepped once per control period with
  ODE3, as paper 000's Simulink model. Optionally ``afc_algebraic``: measurements carry
  the same-instant acceleration response so the AFC loop can be solved as an algebraic
  loop (labelled idealisation; sampled AFC is the default).
* ``realistic``: current-controlled brushed DC motors with voltage and current limits
  and friction, quantised encoders, noisy offset current sensors with an ADC, the plant
  integrated at ``substeps`` (>= 10) times the control rate (explicit midpoint rule;
  the motor's current loop runs faster still inside each substep).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from controller.models.wmr import WMRParams
from drivers.interface import Command, Measurement, Truth
from drivers.sim.components.current_sensor import CurrentSensor, CurrentSensorParams
from drivers.sim.components.encoder import EncoderParams, QuadratureEncoder
from drivers.sim.components.motor import DCMotor, IdealActuator, MotorParams
from drivers.sim.wmr.plant import WMRPlant

FIDELITY_PROFILES = ("paper", "realistic")


@dataclass(frozen=True)
class EmulatorConfig:
    """Everything the emulator needs; the robot here holds the *true* parameters."""

    robot: WMRParams = field(default_factory=WMRParams)
    motor: MotorParams = field(default_factory=MotorParams)
    encoder: EncoderParams = field(default_factory=EncoderParams)
    current_sensor: CurrentSensorParams = field(default_factory=CurrentSensorParams)
    profile: str = "paper"
    substeps: int = 10  #: plant steps per control period in the realistic profile
    afc_algebraic: bool = False  #: paper profile only: same-instant acceleration response
    seed: int = 0

    def __post_init__(self) -> None:
        if self.profile not in FIDELITY_PROFILES:
            raise ValueError(f"profile {self.profile!r}: expected one of {FIDELITY_PROFILES}")
        if self.profile == "realistic" and self.substeps < 10:
            raise ValueError(f"substeps {self.substeps}: the realistic profile integrates at >= 10x the control rate")
        if self.afc_algebraic and self.profile != "paper":
            raise ValueError("afc_algebraic is an idealisation of the 'paper' profile only")


class DriveTrain:
    """Two drives, a motor, an encoder and a current sensor each, as a fidelity profile
    builds them (the WMR's wheels, the arm's joints): ideal actuators and sensors with
    the plant stepped once a period with ODE3 (``paper``), or DC motors, quantised
    encoders and noisy ADC sensors with the plant at ``substeps`` a period with the
    explicit midpoint rule (``realistic``). ``extra_inertia`` is the rotors' inertia
    the plant's axes carry (0 in the paper profile)."""

    def _build_drives(
        self,
        profile: str,
        motor: MotorParams,
        encoder: EncoderParams,
        current_sensor: CurrentSensorParams,
        substeps: int,
        seed: int,
    ) -> None:
        ideal = profile == "paper"
        if ideal:
            self.actuators = (IdealActuator(motor), IdealActuator(motor))
            self.substeps, self.order, self.extra_inertia = 1, 3, 0.0  # ODE3, as Simulink's
            encoder = EncoderParams(**{**encoder.__dict__, "ideal": True})
            current_sensor = CurrentSensorParams(**{**current_sensor.__dict__, "ideal": True})
        else:
            self.actuators = (DCMotor(motor), DCMotor(motor))
            self.substeps, self.order, self.extra_inertia = substeps, 2, motor.reflected_inertia
        self.encoders = (QuadratureEncoder(encoder), QuadratureEncoder(encoder))
        # two independent streams per run seed (seeds 2s and 2s+1: no stream shared across runs)
        self.sensors = (CurrentSensor(current_sensor, seed=2 * seed), CurrentSensor(current_sensor, seed=2 * seed + 1))
        self.current_offset = (0.0, 0.0)
        self.torque_constant = motor.wheel_torque_constant  #: N m/A at the axis

    def drive_targets(self) -> tuple[float, float]:
        """The torques the drives hold (their current targets through the gear), N m."""
        a, kt = self.actuators, self.torque_constant
        return a[0].current_target * kt, a[1].current_target * kt

    def _currents(self) -> tuple[float, float]:
        """The current sensors' readings, their calibrated offset removed, A."""
        off = self.current_offset
        return (
            self.sensors[0].read(self.actuators[0].current) - off[0],
            self.sensors[1].read(self.actuators[1].current) - off[1],
        )

    def calibrate_current_offset(self, samples: int) -> tuple[float, float]:
        """Zero-current calibration, as a drive does before it enables its bridge.

        With the outputs off (no current flows) the mean of ``samples`` readings is the
        sensors' offset, subtracted from every later reading. Returns the offset, A.
        """
        if samples <= 0:
            return self.current_offset
        if any(abs(a.current) > 0.0 for a in self.actuators):
            raise RuntimeError("current offset calibration needs the motors off (zero current)")
        s_r = s_l = 0.0
        for _ in range(samples):
            s_r += self.sensors[0].read(0.0)
            s_l += self.sensors[1].read(0.0)
        self.current_offset = (s_r / samples, s_l / samples)
        return self.current_offset


class VirtualWMR(DriveTrain):
    """Emulated robot behind the driver interface: ``read()``, ``write()``, ``advance()``."""

    def __init__(
        self, config: EmulatorConfig, pose=(0.0, 0.0, 0.0), disturbance=None, control_period: float | None = None
    ) -> None:
        self.config = config
        self.disturbance = disturbance
        mp = config.motor
        self._build_drives(config.profile, mp, config.encoder, config.current_sensor, config.substeps, config.seed)
        visc, coul = (
            (0.0, 0.0) if config.profile == "paper" else (mp.viscous_friction_nms_per_rad, mp.coulomb_friction_nm)
        )
        self.plant = WMRPlant(
            config.robot,
            pose,
            extra_wheel_inertia=self.extra_inertia,
            viscous_friction=visc,
            coulomb_friction=coul,
            coulomb_smoothing=mp.coulomb_smoothing_rad_s,
        )
        self._period = control_period  # known up front so the first reading can carry it
        self.jammed = (False, False)  #: wheels held at zero speed (a motor stall fault)
        self._periods = 0

    # ------------------------------------------------------------ driver side
    @property
    def t(self) -> float:
        return self.plant.t

    @property
    def wheel_rad_per_count(self) -> float:
        return self.encoders[0].wheel_rad_per_count

    def read(self) -> Measurement:
        plant = self.plant
        th_r, th_l = plant.wheel_angles
        counts = (self.encoders[0].read(th_r), self.encoders[1].read(th_l))
        current = self._currents()
        response = None
        if self.config.afc_algebraic and self._period is not None:
            response = plant.acceleration_response(self._period, self.disturbance)
        return Measurement(plant.t, counts, current, True, response)

    def write(self, command: Command) -> None:
        tau_r, tau_l = command.torque if command.enable else (0.0, 0.0)
        self.actuators[0].set_torque_target(tau_r)
        self.actuators[1].set_torque_target(tau_l)

    def jam(self, wheels: tuple[bool, bool]) -> None:
        """Hold these wheels at rest (a motor stall), from the next step on."""
        self.jammed = wheels

    def advance(self, period: float) -> None:
        """Advance the emulated world by one control period; the plant's clock is kept
        at an exact multiple of the period (no drift from summing substeps over hours)."""
        self._period = period
        self.integrate(period / self.substeps, self.substeps)
        self._periods += 1
        self.plant.t = self._periods * period

    def integrate(self, h: float, n: int) -> None:
        """``n`` plant steps of ``h`` seconds, the drives' current loops inside each."""
        plant = self.plant
        act_r, act_l = self.actuators
        dist = self.disturbance
        order = self.order
        jam_r, jam_l = self.jammed
        for _ in range(n):
            tm_r = act_r.step(plant.w_r, h)
            tm_l = act_l.step(plant.w_l, h)
            if jam_r or jam_l:
                psi_r, psi_l = plant.psi_r, plant.psi_l
                plant.step(h, tm_r, tm_l, dist, order)
                if jam_r:  # a jammed wheel: held at rest while its motor drives into it
                    plant.w_r, plant.psi_r = 0.0, psi_r
                if jam_l:
                    plant.w_l, plant.psi_l = 0.0, psi_l
            else:
                plant.step(h, tm_r, tm_l, dist, order)

    # ------------------------------------------------------------------ truth
    def truth(self) -> Truth:
        """The tracked point C's pose and the wheel speeds (never shown to the controller)."""
        p = self.plant
        return Truth(p.t, *p.point_pose, p.w_r, p.w_l)

    def applied_torque(self) -> tuple[float, float]:
        """Motor torque at the wheels (true, before slip), N m."""
        kt = self.config.motor.wheel_torque_constant
        return self.actuators[0].current * kt, self.actuators[1].current * kt

    def disturbance_torque(self) -> tuple[float, float]:
        return (0.0, 0.0) if self.disturbance is None else self.disturbance.torque(self.plant.t)
