"""The six controllers of paper 000, each a composition of the pieces in ``laws``.

The papers do not define the baselines exactly; each is the full scheme minus named
elements (papers.md, docs/controllers.md):

=============  ===========  ==========  ====  ====
scheme         outer loop   inertia     AFC   QC
=============  ===========  ==========  ====  ====
PD             PD           constant    no    no
AFC-FL         P only       type-1 FL   yes   no
AFC-LS         P only       LS          yes   no
PD-AFC-FL      PD           type-1 FL   yes   no
PD-AFC-LS      PD           LS          yes   no
PD-AFC-LS-QC   PD           LS          yes   yes
=============  ===========  ==========  ====  ====

One period (``Controller.step``): reference -> consistent heading (``reference``),
encoder counts -> wheel angle, speed, acceleration
(Eq. 51-52) -> odometry pose of C -> outer loop accelerations (Eq. 43-45) -> wheel
accelerations (Eq. 31 pseudo-inverse) [+ QC, Eq. 47] -> torque IN a [+ AFC's tau_d*,
Eq. 46]. Pure: a measurement and a reference in, a command out.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

from controller.contract import Command, Guard, Guards, Interfaces, Measurement
from controller.estimators.inertia import InertiaConfig, make_inertia_estimator
from controller.estimators.wheel import FilterSpec, WheelStateEstimator
from controller.models.wmr import WMRModel, WMRParams
from controller.wmr.laws import AFCLoop, OuterLoop, QCLoop
from controller.wmr.odometry import Odometry
from controller.wmr.reference import ConsistentHeading

INTERFACES = Interfaces(("wheel_right", "wheel_left"))  #: the WMR's drives, torque-commanded


@dataclass(frozen=True)
class SchemeSpec:
    outer: str  #: "pd" or "p"
    estimator: str  #: "constant", "ls" or "fuzzy"
    afc: bool
    qc: bool


SCHEMES: dict[str, SchemeSpec] = {
    "PD": SchemeSpec("pd", "constant", False, False),
    "AFC-FL": SchemeSpec("p", "fuzzy", True, False),
    "AFC-LS": SchemeSpec("p", "ls", True, False),
    "PD-AFC-FL": SchemeSpec("pd", "fuzzy", True, False),
    "PD-AFC-LS": SchemeSpec("pd", "ls", True, False),
    "PD-AFC-LS-QC": SchemeSpec("pd", "ls", True, True),
}
SCHEME_NAMES = tuple(SCHEMES)


@dataclass(frozen=True)
class ControllerConfig:
    """Every tunable number of the controller, with paper 000's values as defaults."""

    rate_hz: float = 1000.0
    robot: WMRParams = field(default_factory=WMRParams)  #: nominal model
    kp: tuple[float, float, float] = (1.0, 2.0, 1.0)  #: Kpx, Kpy, Kphi (section 7)
    kd: tuple[float, float, float] = (1.0, 2.0, 1.0)  #: Kdx, Kdy, Kdphi (section 7)
    torque_constant: float = 0.263  #: Kt, N m/A at the wheel (section 7)
    rad_per_count: float = 2.0 * 3.141592653589793 / 20000.0  #: encoder resolution at the wheel
    inertia: InertiaConfig = field(default_factory=InertiaConfig)
    constant_inertia: tuple[float, float] | None = None  #: PD's IN; None: consequent middle
    qc_gain: float = 0.5  #: Eq. 47's kp (not given in the paper)
    speed_filter: FilterSpec = field(default_factory=FilterSpec)
    accel_filter: FilterSpec = field(default_factory=FilterSpec)
    afc_mode: str = "sampled"  #: "sampled" or "algebraic" (idealised, paper profile only)

    def __post_init__(self) -> None:
        if self.afc_mode not in ("sampled", "algebraic"):
            raise ValueError(f"afc_mode {self.afc_mode!r}: expected 'sampled' or 'algebraic'")
        if not self.rate_hz > 0:
            raise ValueError(f"rate_hz {self.rate_hz!r}: must be > 0")


def nominal_constant_inertia(inertia: InertiaConfig) -> tuple[float, float]:
    """PD's constant IN when none is configured: the middle of each consequent universe."""

    def middle(lvs):
        return 0.5 * (min(v.start for v in lvs) + max(v.end for v in lvs))

    return middle(inertia.inr_variables), middle(inertia.inl_variables)


class WmrDiagnostics(NamedTuple):
    pose: tuple  #: controller's estimate of C: (x, y, phi, dx, dy, dphi)
    wheel_speed: tuple
    wheel_accel: tuple
    wheel_accel_cmd: tuple
    inertia: tuple
    disturbance: tuple  #: AFC's tau_d*, N m (zero without AFC)
    torque: tuple


class Controller(Guards):
    """A scheme, assembled from its pieces; ``step(measurement, reference) -> Command``."""

    def __init__(self, scheme: str, config: ControllerConfig, pose0=(0.0, 0.0, 0.0)) -> None:
        if scheme not in SCHEMES:
            raise ValueError(f"controller {scheme!r}: expected one of {', '.join(SCHEMES)}")
        self.name, self.spec, self.config = scheme, SCHEMES[scheme], config
        self.guard = Guard()
        self._start(pose0)

    def _start(self, pose0) -> None:
        """The estimators, loops and last command afresh from ``pose0`` (the counters apart)."""
        spec, config = self.spec, self.config
        period = 1.0 / config.rate_hz
        self.model = WMRModel(config.robot)
        self.wheels = WheelStateEstimator(config.rad_per_count, period, config.speed_filter, config.accel_filter)
        self.odometry = Odometry(self.model, pose0)
        self.heading_ref = ConsistentHeading(config.robot.d, period)
        kd = config.kd if spec.outer == "pd" else (0.0, 0.0, 0.0)
        self.outer = OuterLoop(config.kp, kd)
        constant = config.constant_inertia or nominal_constant_inertia(config.inertia)
        self.inertia = make_inertia_estimator(spec.estimator, config.inertia, constant=constant)
        self.afc = AFCLoop(config.torque_constant, config.accel_filter, config.rate_hz) if spec.afc else None
        self.algebraic = spec.afc and config.afc_mode == "algebraic"
        self.qc = QCLoop(config.qc_gain) if spec.qc else None
        zero = (0.0, 0.0)
        self.diag = WmrDiagnostics((*pose0, 0.0, 0.0, 0.0), zero, zero, zero, zero, zero, zero)
        self.guard.restart()

    def reset(self) -> None:
        """Start afresh from the current pose estimate (the runtime calls it when the
        safe state is re-armed): a new encoder baseline, the filters and loops cleared,
        the counters kept."""
        self._start(self.diag.pose[:3])

    def step(self, meas: Measurement, ref) -> Command:
        """One period, behind the ``Guard`` (an invalid or non-finite reading never
        reaches the motors; a repeated one holds the command)."""
        held = self.guard.admit(meas)
        if held is not None:
            return held
        ref = self.heading_ref.apply(ref, meas.t)
        angles, speeds, accel = self.wheels.update(meas.encoder_counts, meas.t)
        est = self.odometry.update(angles, speeds)
        phi = est[2]
        model = self.model
        bx, by, _ = model.point_acceleration_bias(phi, speeds[0], speeds[1])
        ax, ay, ap = self.outer.accel(ref, est)
        a_r, a_l = model.wheel_from_task(phi, ax - bx, ay - by, ap)
        if self.qc is not None:
            rr, rl = model.wheel_from_task(phi, ref.ddx - bx, ref.ddy - by, ref.ddphi)
            c_r, c_l = self.qc.correction((rr, rl), accel)
            a_r += c_r
            a_l += c_l
        inertia = self.inertia.estimate(phi)
        tau_r, tau_l = inertia[0] * a_r, inertia[1] * a_l
        dist = (0.0, 0.0)
        if self.afc is not None:
            if self.algebraic and meas.accel_response is not None:
                t_r, t_l = AFCLoop.solve_algebraic(meas.accel_response, (a_r, a_l))
                dist = (t_r - tau_r, t_l - tau_l)
            else:
                dist = self.afc.disturbance_estimate(meas.current, accel, inertia)
            tau_r += dist[0]
            tau_l += dist[1]
        self.diag = WmrDiagnostics(est, speeds, accel, (a_r, a_l), inertia, dist, (tau_r, tau_l))
        return self.guard.command(Command((tau_r, tau_l)))
