"""Model-aided wheel speed and acceleration: an extended Kalman filter over the edge instants,
with the measured brake pressure as a known input.

Why: the time-stamping fit (``timestamping``) knows nothing of what moves the wheel, so under
ABS cycles its polynomial overshoots at every release/re-apply kink and, below ≈ 25 rad/s, has
too few edges per window to follow them (issue 11: a z1 error of a third of the signal). The
ECU does know the largest torque on the wheel — it measures the brake pressure — and the tyre
torque changes only through the slip. Feeding both into a filter that is updated at each edge
instant, as an industrial drive feeds its measured torque into its acceleration observer,
leaves only the tyre term to be estimated between sparse edges.

Model (DESIGN §2 wheel, slides part I model (1a–1b); nominal R, I, F_z, γ_b — the ECU's rig):

    θ̇  = ω
    ω̇  = g − (γ_b/I)·P_meas                          (I ω̇ = −R F_x − γ_b P_b)
    ġ  = −(R F_z/I)·z2·λ̇                              (g = −R F_x/I, F_x = μ(λ) F_z, z2 = dμ/dλ)
    λ̇  = (R ω̇ − R ω v̇_x / v_x) / v_x                  (λ = (Rω − v_x)/v_x; v_x, v̇_x from the drum)
    ż2 = w_z,   ȧ_k = ḃ_k (= ḋ) = w_e                    (XBS, code wheel's angle error: walks)

with white process noise w_ω on ω̇ (pressure noise, torque model error), w_g on ġ (the tyre
term's model error) and w_z on ż2. (Scaling w_z with |λ̇|, as ż2 = μ''(λ)·λ̇ suggests, was
tried: it tracks the fast XBS changes of an ABS cycle worse, z1 RMSE 2.8–5.7 vs 2.0 m/s².)

Measurement at the edge of unwrapped index j (Bélanger 1992;
Helmy, Canet and Bélanger 1994–95: the instant of a pulse is a measurement of the angle):

    φ_j = θ(t_j) − f̂(φ_j) + v,   φ_j = 2π j / N_e,   v ~ N(0, σ_φ²),
    f̂(φ) = Σ_{k=1..M} (a_k sin kφ + b_k cos kφ)  [+ d·(−1)^j with both edges counted]

(the encoder's edge j lies at the true angle φ_j + f(φ_j), ``plant/encoder``: eccentricity
k = 1, tilt k = 2, and with both edges the duty-cycle error, which shifts every falling edge —
the pattern (−1)^j, as in ``wheel_speed.compensated_harmonics``; the rest — random pitch
errors, timer quantisation — is v). "No pulse yet"
(Helmy et al.): between edges the angle has not reached the next edge, θ − f̂ < φ_{j+1}; when
the prediction at a control instant passes φ_{j+1} by more than the edge's own scatter
(2 σ_φ), that bound is applied as a measurement with the variance of a uniform density over
one pitch, Δ²/12 (a one-sided, Gaussian stand-in for their uniform "no pulse yet" density;
applied as an exact measurement at φ_{j+1} it pulled ω down hard — 50 to 5 rad/s in 2 ms —
whenever an edge was a little late).

Discretisation: the state is integrated with RK4 over sub-steps no longer than
``STIFFNESS_STEP / s`` where s = (R F_z/I)·|z2|·R/v_x is the rate of the slip mode (the
linearised ∂ġ/∂g), so the filter stays stable when the wheel is slow; the covariance with
Φ = exp(F h) (4th-order series) and Q h per sub-step (F the Jacobian of the model above).
Restart on divergence: a non-finite state, a negative speed, |g| beyond 4·R F_z/I or an
innovation beyond ``MAX_INNOVATION_PITCH`` of a pitch marks the filter lost; the facade
re-initialises it from the time-stamping fit.

Output: ω̂ = ω and α̂ = ω̇ = g − (γ_b/I)·P_meas at the control instant; the ECU forms
z1 = R α̂ − v̇_x from it (slides part I).

The kernel is plain floats and small arrays compiled with numba (``cache=True``: compiled once
per machine, loaded from the cache by every later process). The filter calls one kernel per
edge (:func:`edge_kernel`) and one per control period (:func:`advance_kernel`), each ending in
the divergence check (:func:`healthy`), with its constants in one vector: per call, numba's
dispatch is the cost, and it grows with the number of arguments.

References: R. Bélanger, "Estimation of angular velocity and acceleration from shaft encoder
measurements", IEEE ICRA 1992; T. Helmy, D. Canet, P. R. Bélanger, "Optimal velocity
estimation from shaft encoder pulse instants" (1994–95); slides parts I and II; issue 11.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from hil_bench.estimators.jit import at_warm_up

#: States 0–3: angle, speed, tyre term g = −R F_x / I, XBS z2; then the code wheel's angle
#: error: (sin, cos) coefficients of harmonics 1..M, and with both edges the duty-cycle shift.
THETA, OMEGA, TYRE, XBS = range(4)
N_MOTION = 4
#: RK4 sub-step ≤ this / (slip-mode rate): well inside RK4's stability bound (≈ 2.8).
STIFFNESS_STEP = 0.5
#: at most this many sub-steps per prediction (a long gap decays to the raw bound anyway)
MAX_SUBSTEPS = 64
#: an edge further than this fraction of a pitch from its prediction: the filter is lost
MAX_INNOVATION_PITCH = 0.45
#: "no pulse yet" acts beyond the next edge's angle plus this many σ_φ (its own scatter)
NO_PULSE_MARGIN = 2.0
#: below this drum speed the slip is not defined: the tyre term is held (ġ = 0)
MIN_SPEED_MPS = 0.5
#: |z2| is kept inside this (no Burckhardt tyre exceeds c1·c2 ≈ 31; past the peak it is < 0)
XBS_BOUND = 200.0
#: |g| beyond this many R·F_z/I (a friction coefficient of 4): diverged
TYRE_BOUND_MU = 4.0
#: a restart within this long of the last stop resumes from the XBS the filter had then (the
#: tyre's operating point cannot move far in that time); later restarts from ``initial_xbs``
XBS_MEMORY_S = 0.2
#: at most this many consecutive edges found missing at one edge (a longer gap: the facade's
#: overdue logic stops the filter anyway)
MAX_SKIPPED_EDGES = 4
#: how far the wheel can fall behind the prediction since the last edge: ½ D τ² with
#: D = this × |tyre term| + ``SHORTFALL_ACCEL`` (the tyre's push on the wheel can at most
#: vanish, plus as much again for the model's error, plus the unmodelled torques)
SHORTFALL_TYRE_FACTOR = 2.0
SHORTFALL_ACCEL = 100.0


@dataclass(frozen=True)
class ModelAidedParams:
    """What the filter knows: the nominal rig, its encoder's error model and noise levels."""

    radius_m: float
    inertia_kgm2: float
    vertical_load_n: float
    brake_gain_nm_per_pa: float
    edges_per_rev: int
    both_edges: bool = False  #: the counter counts both edges: estimate the duty-cycle shift
    angle_harmonics: int = 2  #: M: harmonics of the code wheel's angle error estimated (1/rev…)
    edge_noise_rad: float = 3.0e-4  #: σ_φ: pitch errors, timer tick, unmodelled harmonics
    accel_noise: float = 30.0  #: √(spectral density) of w_ω, rad/s² per √Hz
    tyre_noise: float = 300.0  #: √(spectral density) of w_g, rad/s³ per √Hz
    xbs_noise: float = 300.0  #: √(spectral density) of w_z, 1/s per √Hz
    xbs_slope: float = 0.0  #: c of ż2 = (c z2 + d) λ̇ (slides (1b)); 0, 0: a random walk
    xbs_offset: float = 0.0  #: d of ż2 = (c z2 + d) λ̇
    angle_error_noise: float = 1.0e-5  #: √(spectral density) of the angle-error walk, rad/√s
    initial_xbs: float = 20.0  #: z2 at (re)start: a mid-range tyre near zero slip
    initial_xbs_std: float = 30.0
    initial_angle_error_std_rad: float = 3.0e-3

    @property
    def n_states(self) -> int:
        return N_MOTION + 2 * self.angle_harmonics + (1 if self.both_edges else 0)


# -- compiled kernel -----------------------------------------------------------------------


@njit(cache=True)
def _rates(
    omega: float,
    g: float,
    z2: float,
    u_b: float,
    vx: float,
    vx_dot: float,
    r: float,
    k: float,
    cz: float,
    dz: float,
) -> tuple[float, float, float, float]:
    """(θ̇, ω̇, ġ, ż2) of the model (module docstring)."""
    alpha = g - u_b
    if vx > MIN_SPEED_MPS:
        slip_rate = (r * alpha - r * omega * vx_dot / vx) / vx
        return omega, alpha, -k * z2 * slip_rate, (cz * z2 + dz) * slip_rate
    return omega, alpha, 0.0, 0.0


@njit(cache=True)
def predict(
    x: np.ndarray,
    p: np.ndarray,
    dt: float,
    u_b: float,
    du_b: float,
    vx: float,
    vx_dot: float,
    r: float,
    k: float,
    cz: float,
    dz: float,
    q: np.ndarray,
) -> None:
    """Advance state ``x`` and covariance ``p`` by ``dt`` s in place (RK4, stiffness-bounded).

    The brake term (γ_b/I)·P_meas is ``u_b + du_b·τ`` at τ s into the step (the pressure
    interpolated between its samples, see :class:`ModelAidedFilter`). Only the motion block
    (θ, ω, g, z2) has dynamics, so Φ differs from I there only and P is updated blockwise:
    P_mm ← Φ P_mm Φᵀ, P_me ← Φ P_me, P_ee unchanged, plus Q h; Φ = exp(F h) to 4th order.
    """
    if dt <= 0.0:
        return
    n_x = x.shape[0]
    v = vx if vx > MIN_SPEED_MPS else MIN_SPEED_MPS
    rate = k * abs(x[XBS]) * r / v
    n = 1
    if rate * dt > STIFFNESS_STEP:
        n = min(MAX_SUBSTEPS, math.ceil(rate * dt / STIFFNESS_STEP))
    h = dt / n
    m = N_MOTION
    f = np.zeros((m, m))
    phi = np.empty((m, m))
    fphi = np.empty((m, m))
    tmp = np.empty((m, n_x))
    coupled = vx > MIN_SPEED_MPS
    f[0, 1] = 1.0
    f[1, 2] = 1.0
    for i_step in range(n):
        th, om, g, z2 = x[0], x[1], x[2], x[3]
        ua = u_b + du_b * (i_step * h)
        um = ua + du_b * (0.5 * h)
        ue = ua + du_b * h
        # RK4 on (θ, ω, g, z2); the angle error is constant over the step
        d1 = _rates(om, g, z2, ua, vx, vx_dot, r, k, cz, dz)
        om_m, g_m, z2_m = om + 0.5 * h * d1[1], g + 0.5 * h * d1[2], z2 + 0.5 * h * d1[3]
        d2 = _rates(om_m, g_m, z2_m, um, vx, vx_dot, r, k, cz, dz)
        d3 = _rates(
            om + 0.5 * h * d2[1], g + 0.5 * h * d2[2], z2 + 0.5 * h * d2[3], um, vx, vx_dot,
            r, k, cz, dz,
        )  # fmt: skip
        d4 = _rates(om + h * d3[1], g + h * d3[2], z2 + h * d3[3], ue, vx, vx_dot, r, k, cz, dz)
        # Jacobian ∂(θ̇, ω̇, ġ, ż2)/∂(ω, g, z2) at the sub-step's midpoint (the brake input
        # ramps: F at the start would be first-order only)
        if coupled:
            slip_rate = (r * (g_m - um) - r * om_m * vx_dot / vx) / vx
            dslip_domega = -r * vx_dot / (vx * vx)
            f[2, 1] = -k * z2_m * dslip_domega
            f[2, 2] = -k * z2_m * r / vx
            f[2, 3] = -k * slip_rate
            f[3, 1] = (cz * z2_m + dz) * dslip_domega
            f[3, 2] = (cz * z2_m + dz) * r / vx
            f[3, 3] = cz * slip_rate
        x[0] = th + h / 6.0 * (d1[0] + 2.0 * d2[0] + 2.0 * d3[0] + d4[0])
        x[1] = om + h / 6.0 * (d1[1] + 2.0 * d2[1] + 2.0 * d3[1] + d4[1])
        x[2] = g + h / 6.0 * (d1[2] + 2.0 * d2[2] + 2.0 * d3[2] + d4[2])
        x[3] = z2 + h / 6.0 * (d1[3] + 2.0 * d2[3] + 2.0 * d3[3] + d4[3])
        # Φ = exp(F h) to 4th order, as accurate as the RK4 step: Horner form
        # Φ = I + Fh (I + Fh/2 (I + Fh/3 (I + Fh/4)))
        for i in range(m):
            for j in range(m):
                phi[i, j] = (1.0 if i == j else 0.0) + f[i, j] * h / 4.0
        for order in (3.0, 2.0, 1.0):
            for i in range(m):
                for j in range(m):
                    s = 0.0
                    for l in range(m):
                        s += f[i, l] * phi[l, j]
                    fphi[i, j] = s
            for i in range(m):
                for j in range(m):
                    phi[i, j] = (1.0 if i == j else 0.0) + fphi[i, j] * h / order
        # rows 0..m-1 of Φ P
        for i in range(m):
            for j in range(n_x):
                s = 0.0
                for l in range(m):
                    s += phi[i, l] * p[l, j]
                tmp[i, j] = s
        # P_mm = (Φ P)_mm Φᵀ, P_me = (Φ P)_me
        for i in range(m):
            for j in range(i, m):
                s = 0.0
                for l in range(m):
                    s += tmp[i, l] * phi[j, l]
                p[i, j] = s
                p[j, i] = s
            for j in range(m, n_x):
                p[i, j] = tmp[i, j]
                p[j, i] = tmp[i, j]
        for i in range(n_x):
            p[i, i] += q[i] * h


@njit(cache=True)
def update(
    x: np.ndarray, p: np.ndarray, hvec: np.ndarray, innovation: float, noise_var: float
) -> float:
    """Scalar measurement update (symmetric form); returns the innovation's variance."""
    n_x = x.shape[0]
    ph = np.empty(n_x)
    for i in range(n_x):
        s = 0.0
        for j in range(n_x):
            s += p[i, j] * hvec[j]
        ph[i] = s
    var = noise_var
    for i in range(n_x):
        var += hvec[i] * ph[i]
    for i in range(n_x):
        gain = ph[i] / var
        x[i] += gain * innovation
        for j in range(i, n_x):
            p[i, j] -= gain * ph[j]
            p[j, i] = p[i, j]
    return var


@njit(cache=True)
def _angle_row(hvec: np.ndarray, phi_j: float, harmonics: int, parity: float) -> None:
    """Fill the angle-error part of the measurement row at edge angle φ_j.

    f(φ) = Σ_k a_k sin kφ + b_k cos kφ (+ d·(−1)^j with both edges): the row holds −∂f/∂(a, b, d).
    """
    for kk in range(harmonics):
        order = kk + 1
        hvec[N_MOTION + 2 * kk] = -math.sin(order * phi_j)
        hvec[N_MOTION + 2 * kk + 1] = -math.cos(order * phi_j)
    n_x = hvec.shape[0]
    if n_x > N_MOTION + 2 * harmonics:
        hvec[n_x - 1] = -parity


@njit(cache=True)
def _measured_angle(x: np.ndarray, hvec: np.ndarray) -> float:
    s = 0.0
    for i in range(x.shape[0]):
        s += hvec[i] * x[i]
    return s


@njit(cache=True)
def edge_step(
    x: np.ndarray,
    p: np.ndarray,
    dt: float,
    phi_j: float,
    parity: float,
    harmonics: int,
    u_b: float,
    du_b: float,
    vx: float,
    vx_dot: float,
    r: float,
    k: float,
    cz: float,
    dz: float,
    q: np.ndarray,
    noise_var: float,
    pitch: float,
    shortfall: float,
) -> tuple[float, float, int]:
    """Predict ``dt`` s to an edge at nominal angle ``phi_j`` and update; returns the
    innovation (rad), its predicted standard deviation and the edges found skipped.

    ``dt`` < 0 (an edge older than the filter's time, e.g. delivered late): the angle at the
    edge is θ(t) + ω·dt to first order, so the measurement row gets dt in the ω column.

    Skipped edges: if the predicted angle lies beyond φ_j by more than ``shortfall`` (the
    most a wheel can fall behind the prediction since the last edge, :meth:`ModelAidedFilter.
    _shortfall`) and more than half a pitch, edge j cannot be merely late: the edges between
    were never produced (a missing edge keeps the counter consecutive). The edge is given the
    nearest tooth index consistent with its predicted angle, φ_j + s·pitch (s ≤
    ``MAX_SKIPPED_EDGES``).
    """
    if dt > 0.0:
        predict(x, p, dt, u_b, du_b, vx, vx_dot, r, k, cz, dz, q)
        lag = 0.0
    else:
        lag = dt
    n_x = x.shape[0]
    hvec = np.zeros(n_x)
    hvec[0] = 1.0
    hvec[1] = lag
    _angle_row(hvec, phi_j, harmonics, parity)
    innovation = phi_j - _measured_angle(x, hvec)
    skipped = 0
    if pitch > 0.0 and -innovation > max(shortfall, 0.5 * pitch):
        skipped = min(MAX_SKIPPED_EDGES, math.floor(-innovation / pitch + 0.5))
        if skipped > 0:
            phi_j += skipped * pitch
            if skipped % 2 == 1:
                parity = -parity
            _angle_row(hvec, phi_j, harmonics, parity)
            innovation = phi_j - _measured_angle(x, hvec)
    var = update(x, p, hvec, innovation, noise_var)
    if x[XBS] > XBS_BOUND:
        x[XBS] = XBS_BOUND
    elif x[XBS] < -XBS_BOUND:
        x[XBS] = -XBS_BOUND
    return innovation, math.sqrt(var), skipped


@njit(cache=True)
def bound_step(
    x: np.ndarray,
    p: np.ndarray,
    dt: float,
    phi_next: float,
    parity: float,
    harmonics: int,
    u_b: float,
    du_b: float,
    vx: float,
    vx_dot: float,
    r: float,
    k: float,
    cz: float,
    dz: float,
    q: np.ndarray,
    noise_var: float,
    bound_var: float,
    pitch: float,
    shortfall: float,
) -> bool:
    """Predict ``dt`` s to a control instant; apply "no pulse yet" if the angle passed φ_{j+1}
    (as a measurement of variance ``bound_var``).

    An edge overdue by more than ``shortfall`` (the most the wheel can have fallen behind the
    prediction) and half a pitch was not produced (a missing edge): the bound moves on to the
    next edge's angle (at most ``MAX_SKIPPED_EDGES`` on) instead of dragging θ, ω and the tyre
    term back to an edge that will not come (issue 14: the α̂ dive before every edge gap).
    """
    predict(x, p, dt, u_b, du_b, vx, vx_dot, r, k, cz, dz, q)
    n_x = x.shape[0]
    hvec = np.zeros(n_x)
    hvec[0] = 1.0
    _angle_row(hvec, phi_next, harmonics, parity)
    seen = _measured_angle(x, hvec)
    margin = NO_PULSE_MARGIN * math.sqrt(noise_var)
    if pitch > 0.0:
        skip = 0
        while seen - phi_next > max(shortfall, 0.5 * pitch) + margin and skip < MAX_SKIPPED_EDGES:
            skip += 1
            phi_next += pitch
            parity = -parity
            _angle_row(hvec, phi_next, harmonics, parity)
            seen = _measured_angle(x, hvec)
    bound = phi_next + margin
    if seen <= bound:
        return False
    update(x, p, hvec, bound - seen, bound_var)
    return True


@njit(cache=True)
def healthy(x: np.ndarray, p: np.ndarray, tyre_bound: float) -> bool:
    """Not diverged (module docstring, "Restart on divergence"): a finite state, ω ≥ 0,
    |g| < 4·R F_z/I, and a speed variance that has not blown up."""
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return False
    return x[OMEGA] >= 0.0 and abs(x[TYRE]) < tyre_bound and p[OMEGA, OMEGA] < 1e6


# Constants of one filter, packed in one vector so that a kernel call passes few arguments
# (numba's dispatch costs per argument): R, R F_z/I, c and d of ż2, σ_φ², Δ²/12, the |g|
# bound, the harmonics M, the pitch Δ.
(K_RADIUS, K_LOAD, K_XBS_SLOPE, K_XBS_OFFSET, K_EDGE_VAR, K_BOUND_VAR, K_TYRE_BOUND, K_HARM,
 K_PITCH) = range(9)  # fmt: skip


@njit(cache=True)
def edge_kernel(
    x: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    c: np.ndarray,
    dt: float,
    phi_j: float,
    parity: float,
    u_b: float,
    du_b: float,
    vx: float,
    vx_dot: float,
    shortfall: float,
) -> tuple[float, float, int, bool]:
    """:func:`edge_step` with the constants ``c`` (layout ``K_*``), then :func:`healthy`:
    (innovation, its σ, edges found skipped, healthy)."""
    innovation, sigma, skipped = edge_step(
        x, p, dt, phi_j, parity, int(c[K_HARM]), u_b, du_b, vx, vx_dot, c[K_RADIUS],
        c[K_LOAD], c[K_XBS_SLOPE], c[K_XBS_OFFSET], q, c[K_EDGE_VAR], c[K_PITCH], shortfall,
    )  # fmt: skip
    return innovation, sigma, skipped, healthy(x, p, c[K_TYRE_BOUND])


@njit(cache=True)
def advance_kernel(
    x: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    c: np.ndarray,
    dt: float,
    phi_next: float,
    parity: float,
    u_b: float,
    du_b: float,
    vx: float,
    vx_dot: float,
    shortfall: float,
) -> tuple[float, float, bool]:
    """:func:`bound_step` over ``dt`` > 0 (none for ``dt`` ≤ 0), then :func:`healthy`:
    (ω, g, healthy) at the control instant."""
    if dt > 0.0:
        bound_step(
            x, p, dt, phi_next, parity, int(c[K_HARM]), u_b, du_b, vx, vx_dot, c[K_RADIUS],
            c[K_LOAD], c[K_XBS_SLOPE], c[K_XBS_OFFSET], q, c[K_EDGE_VAR], c[K_BOUND_VAR],
            c[K_PITCH], shortfall,
        )  # fmt: skip
    return x[OMEGA], x[TYRE], healthy(x, p, c[K_TYRE_BOUND])


# -- step object ---------------------------------------------------------------------------


@at_warm_up(compiled=True)
def _warm_up() -> None:
    """Both kernels for every state size (:func:`~hil_bench.estimators.jit.warm_up`): with a
    warm cache ≈ 1 s once per process, a 1 s stall inside a real-time control loop."""
    for n_x in (6, 7, 8, 9):  # the state sizes: 1 or 2 harmonics, with or without duty cycle
        x, p, q = np.zeros(n_x), np.eye(n_x), np.zeros(n_x)
        x[OMEGA] = 10.0
        c = np.array([0.3, 750.0, 0.0, 0.0, 1e-8, 1e-4, 3000.0, (n_x - N_MOTION) // 2, 0.1])
        edge_kernel(x, p, q, c, 1e-3, 0.1, 1.0, 0.0, 0.0, 10.0, 0.0, 0.0)
        advance_kernel(x, p, q, c, 1e-3, 0.2, 1.0, 0.0, 0.0, 10.0, 0.0, 0.0)


class ModelAidedFilter:
    """The filter of the module docstring: ``start`` from a fit, then ``edge`` and ``advance``.

    Time ``t_s`` is any monotonic clock in seconds (the facade uses unwrapped capture ticks ×
    tick). Inputs come once per control period (:meth:`set_inputs`) *before* that period's
    edges: the pressure sample is taken at the period's end, so between the previous control
    instant and this one the brake term is interpolated linearly between the two samples
    (holding the older one would lag the brake torque by half a period: at the actuator's rate
    limit of 3000 bar/s that is ≈ 25 rad/s² of α error).
    """

    def __init__(self, params: ModelAidedParams) -> None:
        p = params
        self.params = p
        self._r = p.radius_m
        self._k = p.radius_m * p.vertical_load_n / p.inertia_kgm2  # R F_z / I
        self._cz, self._dz = p.xbs_slope, p.xbs_offset  # ż2 = (c z2 + d) λ̇
        self._b = p.brake_gain_nm_per_pa / p.inertia_kgm2  # γ_b / I
        self._tyre_bound = TYRE_BOUND_MU * self._k
        self._pitch = 2.0 * math.pi / p.edges_per_rev
        self._lost = MAX_INNOVATION_PITCH * self._pitch
        self._noise_var = p.edge_noise_rad**2
        self._bound_var = self._pitch**2 / 12.0  # "no pulse yet": anywhere in a pitch
        n_x = p.n_states
        self._q = np.zeros(n_x)
        self._q[OMEGA] = p.accel_noise**2
        self._q[TYRE] = p.tyre_noise**2
        self._q[XBS] = p.xbs_noise**2
        self._q[N_MOTION:] = p.angle_error_noise**2
        self._c = np.zeros(K_PITCH + 1)  # the kernels' constants (layout K_*)
        self._c[K_RADIUS], self._c[K_LOAD] = self._r, self._k
        self._c[K_XBS_SLOPE], self._c[K_XBS_OFFSET] = self._cz, self._dz
        self._c[K_EDGE_VAR], self._c[K_BOUND_VAR] = self._noise_var, self._bound_var
        self._c[K_TYRE_BOUND], self._c[K_HARM] = self._tyre_bound, p.angle_harmonics
        self._c[K_PITCH] = self._pitch
        self._x = np.zeros(n_x)
        self._p = np.zeros((n_x, n_x))
        self._err = np.zeros(n_x - N_MOTION)  # angle-error estimate kept across restarts
        self._err_var = np.zeros(n_x - N_MOTION)
        self._t_s: float | None = None
        self._xbs_kept: tuple[float, float, float] | None = None  # (t_s, z2, var) at the stop
        self.last_innovation = 0.0  #: the latest edge's innovation over its predicted σ
        self.reset()

    def reset(self) -> None:
        """Forget everything, the learned angle error too (the tooth index may have moved)."""
        self._t_s = None
        self._err[:] = 0.0
        self._err_var[:] = self.params.initial_angle_error_std_rad**2
        self.stop()
        self._xbs_kept = None
        #: edges found missing so far: added to the sequencer's index (the filter's own angle
        #: lock; kept across stops, so a restart lands on the same tooth)
        self.skipped = 0
        self._u_prev = self._u_next = 0.0  # (γ_b/I)·P at the previous and the coming instant
        self._t_ctrl: float | None = None  # the previous control instant
        self._period_s = 1.0e-3  # control period, measured between advance() calls
        self._vx = 0.0
        self._vx_dot = 0.0

    def stop(self) -> None:
        """Not tracking (standstill, gap, divergence): keep the angle error for the next start."""
        if self._t_s is not None and np.isfinite(self._x).all():
            self._err[:] = self._x[N_MOTION:]
            self._err_var[:] = np.diag(self._p)[N_MOTION:]
            self._xbs_kept = (self._t_s, float(self._x[XBS]), float(self._p[XBS, XBS]))
        self._t_s = None
        self._index = 0
        self._t_edge = 0.0

    @property
    def running(self) -> bool:
        return self._t_s is not None

    def set_inputs(self, pressure_pa: float, vx_mps: float, vx_dot_mps2: float) -> None:
        """The coming control instant's measured brake pressure and the drum filter's v_x, v̇_x."""
        self._u_next = self._b * pressure_pa
        self._vx = vx_mps
        self._vx_dot = vx_dot_mps2

    def _brake_term(self, t_s: float) -> tuple[float, float]:
        """(γ_b/I)·P at ``t_s`` and its slope: linear between the samples, then held."""
        if self._t_ctrl is None:
            return self._u_next, 0.0
        tau = t_s - self._t_ctrl
        if tau >= self._period_s:
            return self._u_next, 0.0
        slope = (self._u_next - self._u_prev) / self._period_s
        return self._u_prev + slope * (0.0 if tau < 0.0 else tau), slope  # max(τ, 0)

    def start(self, t_s: float, index: int, omega_radps: float, alpha_radps2: float) -> None:
        """(Re)start at the edge of unwrapped ``index`` at ``t_s`` with a fit's ω, α there."""
        p = self.params
        x = self._x
        index += self.skipped
        x[THETA] = index * self._pitch
        x[OMEGA] = omega_radps
        x[TYRE] = alpha_radps2 + self._brake_term(t_s)[0]
        xbs, xbs_var = p.initial_xbs, p.initial_xbs_std**2
        kept = self._xbs_kept
        if kept is not None and 0.0 <= t_s - kept[0] <= XBS_MEMORY_S:
            # a short interruption (an edge gap, a missed edge): the tyre is where it was.
            # Restarting at a pre-peak z2 > 0 past the peak pins the slip mode at λ̇ = 0
            # (ġ = −(R F_z/I) z2 λ̇ is then strongly stable): α̂ sticks at R ω v̇_x/v_x / R
            # while the wheel locks (issue 14: faults_encoder_missing_edges)
            xbs = kept[1]
            xbs_var = kept[2] + p.xbs_noise**2 * (t_s - kept[0])
        x[XBS] = xbs
        x[N_MOTION:] = self._err
        self._p[:] = 0.0
        for i, var in enumerate((self._noise_var, 1.0, 100.0**2, xbs_var)):
            self._p[i, i] = var
        for i, var in enumerate(self._err_var):
            self._p[N_MOTION + i, N_MOTION + i] = var
        self._t_s = t_s
        self._t_edge = t_s
        self._index = index

    def _parity(self, index: int) -> float:
        return -1.0 if index % 2 else 1.0

    def _shortfall(self, t_s: float) -> float:
        """The most the wheel's angle can fall behind the prediction between the last edge and
        ``t_s``: ½ D τ², D = SHORTFALL_TYRE_FACTOR·|g| + SHORTFALL_ACCEL (the brake term is
        measured; only the tyre's push, g ≥ 0 in braking, can drop unforeseen)."""
        tau = t_s - self._t_edge
        decel = SHORTFALL_TYRE_FACTOR * abs(float(self._x[TYRE])) + SHORTFALL_ACCEL
        return 0.5 * decel * tau * tau

    def edge(self, t_s: float, index: int) -> bool:
        """The edge of unwrapped ``index`` captured at ``t_s``; False if the filter diverged."""
        if self._t_s is None:
            return False
        index += self.skipped
        dt = t_s - self._t_s
        u_b, du_b = self._brake_term(self._t_s)
        innovation, sigma, skipped, healthy = edge_kernel(
            self._x, self._p, self._q, self._c, dt, index * self._pitch, self._parity(index),
            u_b, du_b, self._vx, self._vx_dot, self._shortfall(t_s),
        )  # fmt: skip
        if dt > 0.0:
            self._t_s = t_s
            self._t_edge = t_s
        self.skipped += skipped
        self._index = index + skipped
        self.last_innovation = innovation / sigma  # normalised: ~N(0, 1) if Q and σ_φ fit
        if not healthy or abs(innovation) > self._lost:
            self.stop()
            return False
        return True

    def advance(self, t_s: float) -> tuple[float, float] | None:
        """(ω̂, α̂) at the control instant ``t_s``, or None if not running or diverged.

        Runs every control period (issue 10.3): :meth:`_brake_term`, :meth:`_parity` and
        :meth:`_shortfall` are written out here, the same operations in the same order."""
        t_ctrl = self._t_ctrl
        period_s = t_s - t_ctrl if t_ctrl is not None and t_s > t_ctrl else self._period_s
        result = None
        t_run = self._t_s
        u_next = self._u_next
        if t_run is not None:
            dt = t_s - t_run
            # _brake_term(t_run): (γ_b/I)·P linear between the samples, then held
            if t_ctrl is None:
                u_b, du_b = u_next, 0.0
            else:
                tau = t_run - t_ctrl
                prev_period_s = self._period_s
                if tau >= prev_period_s:
                    u_b, du_b = u_next, 0.0
                else:
                    du_b = (u_next - self._u_prev) / prev_period_s
                    u_b = self._u_prev + du_b * (0.0 if tau < 0.0 else tau)  # max(τ, 0)
            nxt = self._index + 1
            x = self._x
            # _shortfall(t_s): ½ D τ², D = SHORTFALL_TYRE_FACTOR·|g| + SHORTFALL_ACCEL
            tau_edge = t_s - self._t_edge
            decel = SHORTFALL_TYRE_FACTOR * abs(float(x[TYRE])) + SHORTFALL_ACCEL
            omega, tyre, healthy = advance_kernel(
                x, self._p, self._q, self._c, dt, nxt * self._pitch, -1.0 if nxt % 2 else 1.0,
                u_b, du_b, self._vx, self._vx_dot, 0.5 * decel * tau_edge * tau_edge,
            )  # fmt: skip
            if dt > 0.0:
                self._t_s = t_s
            if healthy:
                result = omega, tyre - u_next
            else:
                self.stop()
        self._t_ctrl, self._period_s, self._u_prev = t_s, period_s, u_next
        return result

    @property
    def state(self) -> np.ndarray:
        """A copy of (θ, ω, g, z2, a_1, b_1, …, a_M, b_M[, d])."""
        return self._x.copy()
