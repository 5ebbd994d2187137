"""The telemetry messages, each defined once: publisher, recorder, replay and readers
all use these definitions.

Encoding: JSON, described by a JSON Schema (draft 2020-12) per message type, the pair
Foxglove decodes natively (MCAP ``message_encoding = "json"``, ``schema_encoding =
"jsonschema"``); docs/decisions.md says why. Encoding uses orjson (about 1.6 us for a
state message here, against 37 us for the standard library).

A stream name means one message type whatever the robot (``<ns>/<robot>/<run>/<stream>``): the
WMR publishes ``state``, the pendulum ``balance`` and ``imu``; every robot ``loop``,
``events`` and ``config``.

Every message carries ``seq`` (a per-stream counter from 0, so a reader can count what
it missed) and ``t`` (the sample's own time on the run's clock, s).
"""

from __future__ import annotations

from dataclasses import dataclass

import orjson

_JSON = {
    "number": "number",
    "integer": "integer",
    "string": "string",
    "boolean": "boolean",
    "object": "object",
    "array": "array",
}
_PY = {
    "number": (int, float),
    "integer": (int,),
    "string": (str,),
    "boolean": (bool,),
    "object": (dict,),
    "array": (list,),
}


class MalformedPayload(ValueError):
    """A payload that is not a valid message of the expected type."""


@dataclass(frozen=True)
class Field:
    name: str
    kind: str  #: number, integer, string, boolean, object, array
    description: str
    nullable: bool = False  #: may be null (e.g. the truth, absent on a real robot)
    optional: bool = False  #: may be missing (a field added later: older recordings lack it)


@dataclass(frozen=True)
class MessageType:
    name: str  #: schema name, e.g. "afc_rig.State"
    stream: str  #: the key's last part: <ns>/<robot>/<run>/<stream>
    description: str
    fields: tuple[Field, ...]
    #: one message a control period, ``seq`` the period's index (dashboards decimate it by
    #: ``seq``); "pulse": also the run's pulse (it carries ``enable`` and ``lateness_us``)
    periodic: str = ""

    @property
    def field_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.fields)

    def json_schema(self) -> dict:
        props = {}
        for f in self.fields:
            kind = _JSON[f.kind]
            props[f.name] = {"type": [kind, "null"] if f.nullable else kind, "description": f.description}
        return {
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": self.name,
            "description": self.description,
            "type": "object",
            "properties": props,
            "required": [f.name for f in self.fields if not f.optional],
        }

    def blank(self, **values) -> dict:
        """A valid message: every field zero, false or empty but those given (tests and
        benchmarks)."""
        zero = {"number": 0.0, "integer": 0, "string": "", "boolean": False, "object": {}, "array": []}
        unknown = set(values) - set(self.field_names)
        if unknown:
            raise ValueError(f"{self.name}: no field {sorted(unknown)}")
        return {f.name: values.get(f.name, zero[f.kind]) for f in self.fields}

    def schema_bytes(self) -> bytes:
        return orjson.dumps(self.json_schema())

    def encode(self, values) -> bytes:
        """A dict, or a sequence in ``fields`` order, as JSON bytes (orjson writes NaN and
        Inf as null: JSON has neither)."""
        if not isinstance(values, dict):
            values = dict(zip(self.field_names, values))
        return orjson.dumps(values)

    def decode(self, payload: bytes) -> dict:
        """The message in ``payload``; ``MalformedPayload`` if it is not one (not JSON, not
        an object, a field missing or of the wrong type)."""
        try:
            msg = orjson.loads(payload)
        except (orjson.JSONDecodeError, TypeError) as exc:
            raise MalformedPayload(f"{self.name}: not JSON ({exc})") from None
        if not isinstance(msg, dict):
            raise MalformedPayload(f"{self.name}: expected a JSON object, got {type(msg).__name__}")
        for f in self.fields:
            if f.name not in msg:
                if f.optional:
                    continue
                raise MalformedPayload(f"{self.name}: field {f.name!r} missing")
            v = msg[f.name]
            if v is None:
                if not f.nullable and f.kind != "number":  # NaN/Inf numbers are encoded as null
                    raise MalformedPayload(f"{self.name}: field {f.name!r} is null")
                continue
            ok = isinstance(v, _PY[f.kind]) and not (f.kind in ("number", "integer") and isinstance(v, bool))
            if not ok:
                raise MalformedPayload(f"{self.name}: field {f.name!r}: expected {f.kind}, got {v!r:.40}")
        return msg


def _numbers(*pairs: tuple[str, str]) -> tuple[Field, ...]:
    return tuple(Field(n, "number", d) for n, d in pairs)


STATE = MessageType(
    "afc_rig.State",
    "state",
    "One control period: reference, estimate, truth, wheels, torques, estimators.",
    (
        Field("seq", "integer", "per-stream counter from 0"),
        Field("t", "number", "the period's time on the run's clock, s"),
        *_numbers(
            ("x_ref", "reference x of C, m"),
            ("y_ref", "reference y of C, m"),
            ("phi_ref", "reference heading, rad"),
            ("x_est", "controller's estimate of x (odometry), m"),
            ("y_est", "estimated y, m"),
            ("phi_est", "estimated heading, rad"),
        ),
        Field("x_true", "number", "the emulator's true x of C, m (null on a real robot)", nullable=True),
        Field("y_true", "number", "true y, m", nullable=True),
        Field("phi_true", "number", "true heading, rad", nullable=True),
        *_numbers(
            ("e_x", "x_ref - x (truth where known, else estimate), m"),
            ("e_y", "y_ref - y, m"),
            ("w_r", "right wheel speed (Eq. 51, filtered), rad/s"),
            ("w_l", "left wheel speed, rad/s"),
            ("a_r", "right wheel acceleration (Eq. 52, filtered), rad/s^2"),
            ("a_l", "left wheel acceleration, rad/s^2"),
            ("i_r", "measured right motor current, A"),
            ("i_l", "measured left motor current, A"),
            ("tau_cmd_r", "commanded right wheel torque (after limits), N m"),
            ("tau_cmd_l", "commanded left wheel torque, N m"),
            ("tau_meas_r", "measured right torque Kt I, N m"),
            ("tau_meas_l", "measured left torque, N m"),
            ("in_r", "right inertia estimate IN (Eq. 50), kg m^2"),
            ("in_l", "left inertia estimate, kg m^2"),
            ("td_r", "AFC's estimated disturbance torque (Eq. 46), right, N m"),
            ("td_l", "estimated disturbance torque, left, N m"),
        ),
        Field("enable", "boolean", "the motors were enabled by this period's command"),
        *_numbers(
            ("lateness_us", "how late this period woke after its deadline, us (0 in lockstep)"),
            ("compute_us", "this period's compute time: read to write, us"),
        ),
    ),
    periodic="pulse",
)

BALANCE = MessageType(
    "afc_rig.Balance",
    "balance",
    "One control period of the two-wheeled pendulum: the speed and yaw-rate "
    "references, estimates and truth, the tilt, the wheels and the drives' voltages.",
    (
        Field("seq", "integer", "per-stream counter from 0 (the period's index)"),
        Field("t", "number", "the period's time on the run's clock, s"),
        *_numbers(
            ("v_ref", "reference forward speed v_d, m/s"),
            ("sigma_ref", "reference yaw rate sigma_d, rad/s"),
            ("x_ref", "floor path of the references from (0, 0): x, m"),
            ("y_ref", "y, m"),
            ("psi_ref", "heading, rad"),
            ("v_est", "estimated speed (wheel encoders with the Kalman tilt added back), m/s"),
            ("sigma_est", "estimated yaw rate, rad/s"),
            ("x_est", "dead-reckoned x of the axle midpoint, m"),
            ("y_est", "dead-reckoned y, m"),
            ("psi_est", "dead-reckoned heading, rad"),
        ),
        Field("v_true", "number", "the emulator's true speed, m/s (null on a real robot)", nullable=True),
        Field("sigma_true", "number", "true yaw rate, rad/s", nullable=True),
        Field("x_true", "number", "true x of the axle midpoint, m", nullable=True),
        Field("y_true", "number", "true y, m", nullable=True),
        Field("psi_true", "number", "true heading, rad", nullable=True),
        *_numbers(
            ("e_v", "v_ref - v (truth where known, else estimate), m/s"),
            ("e_sigma", "sigma_ref - sigma, rad/s"),
            ("theta3_est", "Kalman tilt of the body theta3 (Eq. 13), rad"),
            ("theta3_rate_est", "tilt rate: gyro minus estimated bias, rad/s"),
        ),
        Field("theta3_true", "number", "the emulator's true tilt, rad", nullable=True),
        *_numbers(
            ("w_r", "wheel rate theta1' (right), absolute, rad/s"),
            ("w_l", "wheel rate theta2' (left), rad/s"),
            ("i_r", "measured right motor current, A"),
            ("i_l", "measured left motor current, A"),
            ("u_cmd_r", "right motor voltage applied (after limits), V"),
            ("u_cmd_l", "left motor voltage, V"),
            ("td_r", "AFC's estimated disturbance torque, right wheel, N m (null for LQG and FUZZY)"),
            ("td_l", "AFC's estimated disturbance torque, left, N m"),
            ("in_est", "AFC's LS estimate of the wheel inertia M11 over the tilt, kg m^2 (null for LQG and FUZZY)"),
        ),
        Field("enable", "boolean", "the motors were enabled by this period's command"),
        *_numbers(
            ("lateness_us", "how late this period woke after its deadline, us (0 in lockstep)"),
            ("compute_us", "this period's compute time: read to write, us"),
        ),
    ),
    periodic="pulse",
)

IMU = MessageType(
    "afc_rig.Imu",
    "imu",
    "One control period's IMU sample as the controller saw it, and the tilt estimated from "
    "it: the accelerometer-only angle, the gyro rate, the Kalman tilt and bias (Eq. 13), the truth.",
    (
        Field("seq", "integer", "per-stream counter from 0 (the period's index)"),
        Field("t", "number", "the period's time on the run's clock, s"),
        *_numbers(("imu_t", "the sample's own time stamp, s (equal on consecutive messages: no new sample)")),
        Field("valid", "boolean", "every value finite and within the sensor's range, as the driver reports it"),
        *_numbers(
            ("accel_x", "specific force, IMU x axis, m/s^2"),
            ("accel_y", "IMU y axis, m/s^2"),
            ("accel_z", "IMU z axis, m/s^2"),
            ("gyro_x", "angular rate, IMU x axis, rad/s"),
            ("gyro_y", "IMU y axis, rad/s"),
            ("gyro_z", "IMU z axis, rad/s"),
            ("accel_tilt", "tilt from the accelerometer alone, rad"),
            ("gyro_rate", "the gyro's raw pitch rate (-gyro_z), rad/s"),
            ("tilt_est", "the Kalman tilt, rad"),
            ("tilt_sd", "its standard deviation sqrt(P[0,0]), rad"),
            ("bias_est", "the Kalman filter's gyro bias estimate, rad/s"),
        ),
        Field("tilt_true", "number", "the emulator's true tilt, rad (null on a real robot)", nullable=True),
        Field("tilt_rate_true", "number", "true tilt rate, rad/s", nullable=True),
        Field("bias_true", "number", "the emulated gyro's true pitch-rate bias, rad/s", nullable=True),
    ),
    periodic="sample",
)

JOINTS = MessageType(
    "afc_rig.Joints",
    "joints",
    "One control period of the 2-DOF arm (paper 002): the joints' references, "
    "measured angles, the controller's estimates and truth, the torques, the drives' currents and what the "
    "controller learned (the fuzzy controllers' f and g estimates and parameter norms; AFC's LS inertias and "
    "disturbance estimates).",
    (
        Field("seq", "integer", "per-stream counter from 0 (the period's index)"),
        Field("t", "number", "the period's time on the run's clock, s"),
        *_numbers(
            ("q1_ref", "joint 1's reference y_r, rad"),
            ("q2_ref", "joint 2's reference, rad"),
            ("dq_ref", "the references' rate y_r' (both joints), rad/s"),
            ("q1_meas", "joint 1's measured angle (encoder, noise included), rad"),
            ("q2_meas", "joint 2's measured angle, rad"),
            (
                "q1_est",
                "joint 1's angle as the controller estimates it (the fuzzy controllers' observer; "
                "AFC: the encoder), rad",
            ),
            ("q2_est", "joint 2's estimated angle, rad"),
            ("dq1_est", "joint 1's estimated rate, rad/s"),
            ("dq2_est", "joint 2's estimated rate, rad/s"),
        ),
        Field("q1_true", "number", "the emulator's true joint 1 angle, rad (null on a real arm)", nullable=True),
        Field("q2_true", "number", "true joint 2 angle, rad", nullable=True),
        Field("dq1_true", "number", "true joint 1 rate, rad/s", nullable=True),
        Field("dq2_true", "number", "true joint 2 rate, rad/s", nullable=True),
        *_numbers(
            ("e1", "q1_ref - q1 (truth where known, else the measurement), rad"),
            ("e2", "q2_ref - q2, rad"),
            ("u1", "joint 1 torque applied (after limits), N m"),
            ("u2", "joint 2 torque applied, N m"),
            ("i1", "joint 1 motor current measured, A"),
            ("i2", "joint 2 motor current measured, A"),
            ("f1_est", "fuzzy estimate of f_1 (q1'' = f_1 + g_1 u_1), rad/s^2 (null for AFC)"),
            ("f2_est", "fuzzy estimate of f_2, rad/s^2"),
            ("g1_est", "fuzzy estimate of g_1, 1/(kg m^2) (null for AFC)"),
            ("g2_est", "fuzzy estimate of g_2"),
            ("s1", "joint 1's learning signal s = et^T Po B (null for AFC)"),
            ("s2", "joint 2's learning signal"),
            ("theta_f1_norm", "|theta_f| of joint 1's f estimator (null for AFC)"),
            ("theta_g1_norm", "|theta_g| of joint 1's g estimator"),
            ("theta_f2_norm", "|theta_f| of joint 2"),
            ("theta_g2_norm", "|theta_g| of joint 2"),
            ("ef1", "bound estimate Ef, joint 1 (null for AFC)"),
            ("ef2", "Ef, joint 2"),
            ("eg1", "bound estimate Eg, joint 1"),
            ("eg2", "Eg, joint 2"),
            ("d1", "bound estimate of the disturbance, joint 1"),
            ("d2", "joint 2"),
            ("in1_est", "AFC's LS inertia of joint 1, 1/(H^-1)_11, kg m^2 (null for the fuzzy controllers)"),
            ("in2_est", "AFC's LS inertia of joint 2, kg m^2"),
            ("td1_est", "AFC's estimated disturbance torque, joint 1, N m (null for the fuzzy controllers)"),
            ("td2_est", "joint 2, N m"),
        ),
        Field("enable", "boolean", "the motors were enabled by this period's command"),
        *_numbers(
            ("lateness_us", "how late this period woke after its deadline, us (0 in lockstep)"),
            ("compute_us", "this period's compute time: read to write, us"),
        ),
    ),
    periodic="pulse",
)


LOOP = MessageType(
    "afc_rig.Loop",
    "loop",
    "Loop timing statistics since the start of the run, at about 10 Hz.",
    (
        Field("seq", "integer", "per-stream counter from 0"),
        Field("t", "number", "run time of the snapshot, s"),
        Field("periods", "integer", "periods run"),
        Field("overruns", "integer", "periods that ended after their next deadline"),
        Field("missed", "integer", "deadlines missed"),
        *_numbers(
            ("lateness_p50_us", "wake-up lateness p50, us"),
            ("lateness_p99_us", "p99, us"),
            ("lateness_p999_us", "p99.9, us"),
            ("lateness_max_us", "max, us"),
            ("compute_p50_us", "compute per period p50, us"),
            ("compute_p99_us", "p99, us"),
        ),
        Field("queued", "integer", "telemetry samples waiting to be published"),
        Field("dropped", "integer", "telemetry samples dropped (oldest first) because the queue was full"),
        Field("published", "integer", "telemetry messages published"),
        Field(
            "t0_unix_ns",
            "integer",
            "the wall-clock time (Unix ns) of the run's t = 0, to map sample times to "
            "receive times (null in lockstep: simulated time)",
            nullable=True,
        ),
    ),
)

EVENT = MessageType(
    "afc_rig.Event",
    "events",
    "A fault, a mode change, an arm/disarm, an overrun.",
    (
        Field("seq", "integer", "per-stream counter from 0"),
        Field("t", "number", "run time, s"),
        Field("kind", "string", "fault, rearmed, rearm refused, overrun, started, stopped"),
        Field("reason", "string", "the fault reason or the event's subject"),
        Field("detail", "string", "a readable explanation"),
        Field("period", "integer", "the period it happened in"),
    ),
)

CONFIG = MessageType(
    "afc_rig.Config",
    "config",
    "The run: scenario, controller, profile, rate and the scenario document.",
    (
        Field("seq", "integer", "always 0"),
        Field("t", "number", "run time it was taken, s"),
        Field("scenario", "string", "scenario name"),
        Field("source", "string", "scenario file"),
        Field("controller", "string", "scheme"),
        Field("profile", "string", "fidelity profile"),
        Field("clock", "string", "realtime or lockstep"),
        Field("rate_hz", "number", "control rate, Hz"),
        Field("document", "object", "the scenario document as loaded (extends merged)"),
        Field("namespace", "string", "the key space's namespace the run publishes in", optional=True),
        Field("robot", "string", "the robot's name in the key space", optional=True),
        Field("run", "string", "the run id (UTC start time and random digits), the key's run chunk", optional=True),
        Field(
            "view",
            "object",
            "what the dashboards plot of the run (telemetry.view.View: pulse stream, plots of stream fields, "
            "titles, axis labels); missing in older recordings",
            optional=True,
        ),
    ),
)

MESSAGE_TYPES = {m.stream: m for m in (STATE, BALANCE, IMU, JOINTS, LOOP, EVENT, CONFIG)}
