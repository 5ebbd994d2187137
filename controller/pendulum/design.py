"""The LQ design of paper 004, section V.A, on the rig's own model.

1. Linearise the design model (Eq. 4 with L neglected, ``PendulumModel.h6``) at the
   stable equilibrium x = 0, u = 0 (Eq. 8), by central differences;
2. change coordinates to x~ = (s, theta3, s', theta3', psi, psi') (Eq. 9): the blocks of
   Eq. D;
3. keep the part the speed and yaw-rate control needs: s and psi feed nothing back
   (their columns are zero), so z_C = (theta3, s', theta3', psi') is a subsystem of its
   own (Eq. 10). The paper calls s and psi uncontrollable (rank M_c = 4); on the rig's
   model the controllability matrix has full rank 6 by MATLAB's own rank rule (s and psi
   are integrators of s' and psi', which are controllable), so they are left out as
   unregulated, not as uncontrollable, and the design is the paper's;
4. discretise it at the control rate (zero-order hold, scipy) and solve the discrete
   Riccati equation (scipy) with Bryson's weights: K = (R + B'PB)^-1 B'PA;
5. the reference matrices of Eq. 6 for the outputs y = (s', psi'):
   (N_x; N_u) = [[A - I, B], [C, 0]]^-1 (0; I).

The control law is then u = N_u r - K (z - N_x r), r = (v_d, sigma_d).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.signal import cont2discrete

from controller.models.pendulum import PendulumModel, PendulumParams

CONTROLLABLE = (1, 2, 3, 5)  #: z_C = (theta3, s', theta3', psi') within x~
#: Eq. 11-12 and Eq. D of the paper, for the comparison
PAPER_K = np.array([[-1.75, -1.26, -0.2, -0.61], [-1.75, -1.26, -0.2, 0.61]])
PAPER_NX = np.array([[-0.41, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
PAPER_NU = np.array([[4.28, -0.37], [4.28, 0.37]])
PAPER_EQ_D = {
    "A21": [[0.0, -0.08], [0.0, -136.5]],
    "A22": [[-25.9, 0.8], [2338.0, -73.6]],
    "A33": [[0.0, 1.0], [0.0, -56.0]],
    "B2": [[3.0, 3.0], [-279.6, -279.6]],
    "B3": [[0.0, 0.0], [-73.9, 73.9]],
}


@dataclass(frozen=True)
class LqWeights:
    """Bryson's rule, section V.A: Q_ii = 1 / (largest acceptable value)^2."""

    tilt_rad: float = math.radians(15.0)
    speed_m_s: float = 0.08
    tilt_rate_rad_s: float = math.radians(50.0)
    yaw_rate_rad_s: float = math.radians(50.0)
    voltage_v: float = 3.0

    def q(self) -> np.ndarray:
        return np.diag([self.tilt_rad**-2, self.speed_m_s**-2, self.tilt_rate_rad_s**-2, self.yaw_rate_rad_s**-2])

    def r(self) -> np.ndarray:
        return np.diag([self.voltage_v**-2] * 2)


def linearise(model: PendulumModel, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the design model at x = 0, u = 0, in x = (q, q')."""
    x0, u0 = np.zeros(6), np.zeros(2)
    cols_a = [(model.h6(x0 + eps * e, u0) - model.h6(x0 - eps * e, u0)) / (2 * eps) for e in np.eye(6)]
    cols_b = [(model.h6(x0, u0 + eps * e) - model.h6(x0, u0 - eps * e)) / (2 * eps) for e in np.eye(2)]
    return np.column_stack(cols_a), np.column_stack(cols_b)


def blocks(a_t: np.ndarray, b_t: np.ndarray) -> dict[str, np.ndarray]:
    """Eq. 9's blocks of (A~, B~), named as Eq. D names them."""
    return {"A21": a_t[2:4, 0:2], "A22": a_t[2:4, 2:4], "A33": a_t[4:6, 4:6], "B2": b_t[2:4], "B3": b_t[4:6]}


@dataclass
class LqDesign:
    """Everything the LQG controller and the report need."""

    a_t: np.ndarray  #: A~ (6 x 6)
    b_t: np.ndarray  #: B~ (6 x 2)
    rank: int  #: of the controllability matrix of (A~, B~)
    a_c: np.ndarray  #: the controllable part, continuous
    b_c: np.ndarray
    a_d: np.ndarray  #: ... discretised at the control period
    b_d: np.ndarray
    k: np.ndarray  #: 2 x 4
    n_x: np.ndarray  #: 4 x 2
    n_u: np.ndarray  #: 2 x 2
    period: float
    weights: LqWeights = field(default_factory=LqWeights)

    def control(self, z, ref) -> np.ndarray:
        """u = N_u r - K (z - N_x r)."""
        r = np.asarray(ref)
        return self.n_u @ r - self.k @ (np.asarray(z) - self.n_x @ r)


def controllability_rank(a: np.ndarray, b: np.ndarray) -> int:
    """rank [B AB ... A^(n-1) B] with MATLAB's tolerance, max(size) * eps(sigma_max)."""
    n = a.shape[0]
    mc = np.hstack([np.linalg.matrix_power(a, i) @ b for i in range(n)])
    sv = np.linalg.svd(mc, compute_uv=False)
    return int((sv > max(mc.shape) * np.spacing(sv[0])).sum())


#: the outputs the references name: s' and psi' of z_C = (theta3, s', theta3', psi')
OUTPUTS = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def discrete_lq(a_c: np.ndarray, b_c: np.ndarray, period: float, q: np.ndarray, r: np.ndarray):
    """Steps 4-5 for any continuous (A, B) on z_C: zero-order-hold discretisation, the
    discrete Riccati solution, K = (R + B'PB)^-1 B'PA, and (N_x, N_u) of Eq. 6 for the
    outputs s', psi'. Returns (A_d, B_d, K, N_x, N_u)."""
    c = OUTPUTS
    a_d, b_d, *_ = cont2discrete((a_c, b_c, c, np.zeros((2, 2))), period, method="zoh")
    p = solve_discrete_are(a_d, b_d, q, r)
    k = np.linalg.solve(r + b_d.T @ p @ b_d, b_d.T @ p @ a_d)
    n = a_d.shape[0]
    big = np.block([[a_d - np.eye(n), b_d], [c, np.zeros((2, 2))]])
    nxu = np.linalg.solve(big, np.vstack([np.zeros((n, 2)), np.eye(2)]))
    return a_d, b_d, k, nxu[:n], nxu[n:]


def design(
    params: PendulumParams = PendulumParams(), rate_hz: float = 100.0, weights: LqWeights = LqWeights()
) -> LqDesign:
    model = PendulumModel(params)
    a, b = linearise(model)
    t = model.transform()
    a_t, b_t = t @ a @ np.linalg.inv(t), t @ b
    idx = list(CONTROLLABLE)
    a_c, b_c = a_t[np.ix_(idx, idx)], b_t[idx]
    period = 1.0 / rate_hz
    a_d, b_d, k, n_x, n_u = discrete_lq(a_c, b_c, period, weights.q(), weights.r())
    return LqDesign(a_t, b_t, controllability_rank(a_t, b_t), a_c, b_c, a_d, b_d, k, n_x, n_u, period, weights)
