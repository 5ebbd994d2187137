"""What the dashboards show of the WMR (``VIEW``, ``telemetry.view``): its path on the
floor, tracking errors, wheel torques, motor currents and the AFC's estimators, all from
``state``."""

from telemetry.view import Plot, Series, View


def _lr(prefix: str) -> tuple[Series, ...]:
    return (Series(f"{prefix}_r", "right"), Series(f"{prefix}_l", "left"))


VIEW = View(
    "state",
    (
        Plot(
            "path on the floor: reference, estimate, truth",
            "state",
            "y (m)",
            (
                Series("y_ref", "reference", "x_ref"),
                Series("y_est", "estimate", "x_est"),
                Series("y_true", "truth", "x_true"),
            ),
            x_label="x (m)",
            equal_axes=True,
        ),
        Plot("tracking errors", "state", "m", (Series("e_x", "e_x"), Series("e_y", "e_y"))),
        Plot(
            "wheel torques: commanded and measured (Kt i)",
            "state",
            "N m",
            (
                Series("tau_cmd_r", "cmd right"),
                Series("tau_cmd_l", "cmd left"),
                Series("tau_meas_r", "meas right"),
                Series("tau_meas_l", "meas left"),
            ),
        ),
        Plot("motor currents", "state", "A", _lr("i")),
        Plot("inertia estimates IN (Eq. 50)", "state", "kg m^2", _lr("in")),
        Plot("estimated disturbance torque (Eq. 46)", "state", "N m", _lr("td")),
    ),
)
