"""What the dashboards show of the arm (``VIEW``, ``telemetry.view``): each joint's
reference, measured angle, estimate and truth, the errors, torques, the fuzzy f
estimates and learned norms, currents and the AFC's estimates, from ``joints``."""

from telemetry.view import Plot, Series, View


def _joint(j: int) -> Plot:
    return Plot(
        f"joint {j}: reference, measured, estimate, truth",
        "joints",
        "rad",
        tuple(
            Series(f"q{j}_{s}", label)
            for s, label in (("ref", "reference"), ("meas", "measured"), ("est", "estimate"), ("true", "truth"))
        ),
    )


def _joints(a: str, b: str) -> tuple[Series, ...]:
    return (Series(a, "joint 1"), Series(b, "joint 2"))


VIEW = View(
    "joints",
    (
        _joint(1),
        _joint(2),
        Plot("tracking errors", "joints", "rad", _joints("e1", "e2")),
        Plot("joint torques applied", "joints", "N m", _joints("u1", "u2")),
        Plot(
            "fuzzy estimates of f (q'' = f + g u)",
            "joints",
            "rad/s^2",
            (Series("f1_est", "f1"), Series("f2_est", "f2")),
        ),
        Plot(
            "learned parameters' norms |theta|",
            "joints",
            "",
            (
                Series("theta_f1_norm", "theta_f joint 1"),
                Series("theta_g1_norm", "theta_g joint 1"),
                Series("theta_f2_norm", "theta_f joint 2"),
                Series("theta_g2_norm", "theta_g joint 2"),
            ),
        ),
        Plot("motor currents", "joints", "A", _joints("i1", "i2")),
        Plot(
            "AFC: LS inertias and estimated disturbance (AFC only)",
            "joints",
            "kg m^2, N m",
            (
                Series("in1_est", "IN1"),
                Series("in2_est", "IN2"),
                Series("td1_est", "disturbance 1"),
                Series("td2_est", "disturbance 2"),
            ),
        ),
    ),
)
