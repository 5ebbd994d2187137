"""What the dashboards show of the pendulum (``VIEW``, ``telemetry.view``): speed and yaw
rate (reference, estimate, truth), the body's tilt (accelerometer only, Kalman, truth),
the gyro's rate and bias (the web in degrees), voltages, currents, the path and the AFC's
disturbance estimate, from ``balance`` and ``imu``."""

from telemetry.view import Plot, Series, View


def _ret(prefix: str) -> tuple[Series, ...]:
    return tuple(
        Series(f"{prefix}_{s}", label) for s, label in (("ref", "reference"), ("est", "estimate"), ("true", "truth"))
    )


def _lr(prefix: str) -> tuple[Series, ...]:
    return (Series(f"{prefix}_r", "right"), Series(f"{prefix}_l", "left"))


VIEW = View(
    "balance",
    (
        Plot("forward speed", "balance", "m/s", _ret("v")),
        Plot("yaw rate", "balance", "rad/s", _ret("sigma")),
        Plot(
            "body tilt theta3: accelerometer only, Kalman (Eq. 13), truth",
            "imu",
            "rad",
            (Series("accel_tilt", "accelerometer"), Series("tilt_est", "Kalman"), Series("tilt_true", "truth")),
            degrees=True,
        ),
        Plot(
            "gyro pitch rate and bias",
            "imu",
            "rad/s",
            (
                Series("gyro_rate", "gyro (raw)"),
                Series("tilt_rate_true", "true rate"),
                Series("bias_est", "bias estimate"),
                Series("bias_true", "true bias"),
            ),
            degrees=True,
        ),
        Plot("motor voltages applied", "balance", "V", _lr("u_cmd")),
        Plot("motor currents", "balance", "A", _lr("i")),
        Plot(
            "path on the floor: reference, estimate, truth",
            "balance",
            "y (m)",
            (
                Series("y_ref", "reference", "x_ref"),
                Series("y_est", "estimate", "x_est"),
                Series("y_true", "truth", "x_true"),
            ),
            x_label="x (m)",
            equal_axes=True,
        ),
        Plot("AFC's estimated disturbance torque (AFC scheme only)", "balance", "N m", _lr("td")),
    ),
)
