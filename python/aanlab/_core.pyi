"""Type stubs of the compiled module `aanlab._core` (PyO3, `crates/aanlab-py/src/*.rs`).

Grouped by binding file in the order `lib.rs` registers them (leg, control, fes, session,
reference, elbow_plant, elbow_control, elbow_session); within a group, names follow the Rust
file. Checked against the built module by `tests/test_core_stubs.py`
(`python -m mypy.stubtest aanlab._core --allowlist tests/core_stubs_allowlist.txt`): when you
add, remove or rename a binding or an argument, update the matching group here.

Conventions (from the PyO3 conversions):
- `PyReadonlyArrayN<f64>` arguments take a float64 NumPy array of exactly N dimensions
  (no conversion): `NDArray[np.float64]`; returned `PyArrayN` are new NumPy arrays.
- `[f64; 2]` / `[[f64; 2]; 2]` / `Vec<f64>` arguments take any sequence (list, tuple, 1-D/2-D
  array): `_Vec2In` / `_Mat2In` / `_FloatsIn`; returned ones are lists.
- Rust tuples are taken and returned as Python tuples (a list is rejected).
- Units are in the names (`_m`, `_s`, `_nm`, `_rad`, ...), SI unless the suffix says otherwise.
"""

from collections.abc import Sequence
from typing import Any, Literal, Self, TypedDict, final

import numpy as np
from numpy.typing import NDArray

_F64Array = NDArray[np.float64]
_BoolArray = NDArray[np.bool_]
_I64Array = NDArray[np.int64]
_FloatsIn = Sequence[float] | NDArray[np.floating[Any]]
_Vec2In = _FloatsIn  # two numbers: [hip, knee] or [x, y]
_Mat2In = Sequence[Sequence[float]] | NDArray[np.floating[Any]]  # 2 x 2, row-major
_Vec2ListIn = Sequence[_Vec2In] | NDArray[np.floating[Any]]  # N x 2
_Mat2ListIn = Sequence[_Mat2In] | NDArray[np.floating[Any]]  # N x 2 x 2
_Vec2 = list[float]
_Mat2 = list[list[float]]

__version__: str

# ---------------------------------------------------------------- leg.rs

# (mass_kg, length_m, com_from_proximal_m, com_perpendicular_m, inertia_about_com_kg_m2)
_Segment = tuple[float, float, float, float, float]

@final
class LegParams:
    """Leg parameters (`gait::leg::LegParams`); segments as `_Segment` tuples."""

    def __new__(
        cls,
        thigh: _Segment,
        shank: _Segment,
        heel_m: _Vec2In,
        toe_m: _Vec2In,
        gravity_m_per_s2: float = ...,
    ) -> Self: ...
    @staticmethod
    def from_anthropometry(
        body_mass_kg: float,
        height_m: float,
        orthosis_thigh_mass_kg: float = 0.0,
        orthosis_shank_mass_kg: float = 0.0,
        ankle_from_heel_fraction: float = 0.2,
        gravity_m_per_s2: float = ...,
    ) -> LegParams: ...
    @property
    def thigh(self) -> _Segment: ...
    @property
    def shank(self) -> _Segment: ...
    @property
    def heel_m(self) -> _Vec2: ...
    @property
    def toe_m(self) -> _Vec2: ...
    @property
    def gravity_m_per_s2(self) -> float: ...
    def __reduce__(self) -> tuple[type[LegParams], tuple[_Segment, _Segment, _Vec2, _Vec2, float]]: ...

@final
class TreadmillParams:
    """Treadmill penalty contact (`gait::contact::TreadmillParams`); `None` → core default."""

    def __new__(
        cls,
        belt_height_m: float,
        stiffness_n_per_m: float | None = None,
        damping_n_s_per_m: float | None = None,
        friction_coefficient: float | None = None,
        belt_speed_m_per_s: float | None = None,
        slip_velocity_m_per_s: float | None = None,
    ) -> Self: ...
    @property
    def belt_height_m(self) -> float: ...
    @property
    def stiffness_n_per_m(self) -> float: ...
    @property
    def damping_n_s_per_m(self) -> float: ...
    @property
    def friction_coefficient(self) -> float: ...
    @property
    def belt_speed_m_per_s(self) -> float: ...
    @property
    def slip_velocity_m_per_s(self) -> float: ...
    def __reduce__(
        self,
    ) -> tuple[type[TreadmillParams], tuple[float, float, float, float, float, float]]: ...

_LegPoint = Literal["knee", "ankle", "heel", "toe"]

def leg_point_position(p: LegParams, q: _F64Array, point: _LegPoint = "ankle") -> _F64Array:
    """Position (N, 2) of `point` (m) for poses q (N, 2) (rad)."""

def leg_point_jacobian(p: LegParams, q: _F64Array, point: _LegPoint = "ankle") -> _F64Array:
    """Jacobian (N, 2, 2) of `point` w.r.t. q."""

def leg_point_velocity(
    p: LegParams, q: _F64Array, qd: _F64Array, point: _LegPoint = "ankle"
) -> _F64Array:
    """Velocity (N, 2) of `point` (m/s)."""

def leg_inverse_kinematics(p: LegParams, x: _F64Array) -> _F64Array:
    """Ankle IK (N, 2) (rad), knee-flexed branch; unreachable rows are NaN."""

def leg_com_position(p: LegParams, q: _F64Array, segment: int) -> _F64Array:
    """World CoM (N, 2) (m) of segment 0 (thigh) or 1 (shank + foot)."""

def leg_mass_matrix(p: LegParams, q: _F64Array) -> _F64Array:
    """M(q), (N, 2, 2) (kg m²)."""

def leg_coriolis_torque(p: LegParams, q: _F64Array, qd: _F64Array) -> _F64Array:
    """C(q, qd) qd, (N, 2) (N m)."""

def leg_gravity_torque(p: LegParams, q: _F64Array) -> _F64Array:
    """G(q), (N, 2) (N m)."""

def leg_inverse_dynamics(p: LegParams, q: _F64Array, qd: _F64Array, qdd: _F64Array) -> _F64Array:
    """τ = M q̈ + C q̇ + G, (N, 2) (N m)."""

def leg_forward_dynamics(p: LegParams, q: _F64Array, qd: _F64Array, tau: _F64Array) -> _F64Array:
    """q̈ = M⁻¹ (τ − C q̇ − G), (N, 2) (rad/s²)."""

def leg_energy(p: LegParams, q: _F64Array, qd: _F64Array) -> _F64Array:
    """(N, 3): kinetic, potential (hip at y = 0), total (J)."""

def leg_body_weight_support_torque(p: LegParams, fraction: float, q: _F64Array) -> _F64Array:
    """fraction · G(q), (N, 2) (N m)."""

class _TreadmillContact(TypedDict):
    joint_torque_nm: _F64Array  # (N, 2)
    heel_force_n: _F64Array  # (N, 2)
    toe_force_n: _F64Array  # (N, 2)
    heel_in_contact: _BoolArray  # (N,)
    toe_in_contact: _BoolArray  # (N,)
    heel_height_m: _F64Array  # (N,)
    toe_height_m: _F64Array  # (N,)

def leg_treadmill_contact(
    p: LegParams, t: TreadmillParams, q: _F64Array, qd: _F64Array
) -> _TreadmillContact:
    """Treadmill penalty contact over a batch of states."""

# ---------------------------------------------------------------- control.rs

class _HybridAanRecords(TypedDict):
    f: _F64Array  # (N,)
    e: _F64Array  # (N, 2) m
    alpha_rad: _F64Array  # (N,)
    k_bar: _F64Array  # (N, 2, 2)
    samples: _I64Array  # (N,)
    admitted: _F64Array  # (N,)
    guard_clipped: _BoolArray  # (N,)

class _HybridAanSnapshot(TypedDict):
    n_windows: int
    step: int
    k_bar: list[_Mat2]
    k_x: list[_Mat2]
    b_x: list[_Mat2]

@final
class HybridAan:
    """Hybrid end-point AAN (L-Eq 13–23), params + state."""

    def __new__(
        cls,
        n_windows: int = 12,
        gamma: float = 0.9,
        g_k: _Vec2In = ...,
        m_k: _Mat2In = ...,
        m_b: _Mat2In = ...,
        rho_fraction: float = 0.1,
        max_delta_k_fraction: float = 0.2,
        max_delta_b_fraction: float = 0.35,
        guard: bool = True,
        guard_alpha_per_s: float = 1.0,
        guard_apparent_mass_kg: _Mat2In = ...,
        update_interval_s: float = 1.2,
        deadband_half_widths_m: _F64Array | None = None,
        deadband_beta: float = 8.0,
    ) -> Self: ...
    def update_window(self, w: int, e: _Vec2In, f: float) -> None: ...
    def accumulate(self, w: int, e: _Vec2In) -> None: ...
    def end_cycle(self) -> None: ...
    def weight(self, w: int, e: _F64Array) -> _F64Array:
        """AGGF weighting f(e) of window `w` for errors (M, 2) (m) → (M,)."""
    def device_gains(self, k_bar: _Mat2In) -> tuple[_Mat2, _Mat2]:
        """(Kx (N/m), Bx (N s/m)) of L-Eq 17–23 for a K̄."""
    @property
    def n_windows(self) -> int: ...
    @property
    def step(self) -> int: ...
    @property
    def guard_clips(self) -> int: ...
    @property
    def k_bar(self) -> _F64Array:
        """K̄ per window, (N, 2, 2)."""
    @property
    def k_x(self) -> _F64Array:
        """Applied Kx per window (N/m), (N, 2, 2)."""
    @property
    def b_x(self) -> _F64Array:
        """Applied Bx per window (N s/m), (N, 2, 2)."""
    def mean_normalised_stiffness(self) -> float: ...
    def last_records(self) -> _HybridAanRecords: ...
    def snapshot(self) -> _HybridAanSnapshot: ...
    def restore(
        self,
        n_windows: int,
        step: int,
        k_bar: _Mat2ListIn,
        k_x: _Mat2ListIn,
        b_x: _Mat2ListIn,
    ) -> None: ...

class _JointAanSnapshot(TypedDict):
    step: int
    k: list[_Vec2]
    b: list[_Vec2]

@final
class JointAan:
    """Joint AAN (L-Eq 4–6, 30 windows), params + state."""

    def __new__(
        cls,
        gamma_k: float = 0.9,
        g_k: float = 0.3,
        gamma_b: float = 0.9,
        g_b: float = 0.3,
        p_min: float = 0.0,
        p_init: float = 1.0,
        error_scale_rad: _Vec2In | None = None,
        velocity_error_scale_rad_s: _Vec2In | None = None,
        deadband_rad: _F64Array | None = None,
        deadband_rad_s: _F64Array | None = None,
        k_max_nm_per_rad: _Vec2In = ...,
        b_max_nms_per_rad: _Vec2In = ...,
    ) -> Self: ...
    def accumulate(self, w: int, e: _Vec2In, ed: _Vec2In) -> None: ...
    def end_cycle(self) -> None: ...
    def update_window(self, w: int, f_k: _Vec2In, f_b: _Vec2In) -> None: ...
    @property
    def step(self) -> int: ...
    @property
    def k(self) -> _F64Array:
        """Normalised stiffness (30, 2)."""
    @property
    def b(self) -> _F64Array:
        """Normalised damping (30, 2)."""
    @property
    def last_f_k(self) -> _F64Array: ...
    @property
    def last_f_b(self) -> _F64Array: ...
    @property
    def k_q(self) -> _F64Array:
        """Stiffness per window (N m/rad), (30, 2)."""
    @property
    def b_q(self) -> _F64Array:
        """Damping per window (N m s/rad), (30, 2)."""
    def snapshot(self) -> _JointAanSnapshot: ...
    def restore(self, step: int, k: _Vec2ListIn, b: _Vec2ListIn) -> None: ...

class _GaitCommand(TypedDict):
    tau_nm: _Vec2
    tau_impedance_nm: _Vec2
    tau_comp_nm: _Vec2
    swing_weight: float
    joint_window: int
    swing_window: int  # -1 in stance
    k_q: _Vec2
    b_q: _Vec2
    k_x: _Mat2
    b_x: _Mat2
    x: _Vec2
    x_ref: _Vec2
    cycle_ended: bool

@final
class GaitController:
    """Gait controller (`gait::impedance::GaitController`).

    `mode` ∈ {"joint", "joint_only", "endpoint", "endpoint_only", "hybrid"};
    `compensation` ∈ {"none", "gravity", "gravity_coriolis"}.
    """

    def __new__(
        cls,
        mode: str,
        leg: LegParams,
        robot: LegParams | None = None,
        compensation: str = "none",
        stance_fraction: float = 0.6,
        transfer_time_s: float = 0.03,
        adapt: bool = True,
        joint_aan: JointAan | None = None,
        hybrid_aan: HybridAan | None = None,
    ) -> Self: ...
    def step(
        self,
        t_s: float,
        phase: float,
        in_swing: bool,
        q: _Vec2In,
        qd: _Vec2In,
        q_ref: _Vec2In,
        qd_ref: _Vec2In,
        x_ref: _Vec2In | None = None,
        xd_ref: _Vec2In | None = None,
        tau_interaction_nm: _Vec2In | None = None,
        f_interaction_n: _Vec2In | None = None,
    ) -> _GaitCommand: ...
    def end_cycle(self) -> None: ...
    @property
    def joint_aan(self) -> JointAan: ...
    @joint_aan.setter
    def joint_aan(self, value: JointAan, /) -> None: ...
    @property
    def hybrid_aan(self) -> HybridAan: ...
    @hybrid_aan.setter
    def hybrid_aan(self, value: HybridAan, /) -> None: ...
    @property
    def cycles(self) -> int: ...
    @property
    def mode(self) -> Literal["joint", "endpoint", "hybrid"]: ...

class _SupervisedCommand(TypedDict):
    tau_nm: _Vec2
    safe_state: bool
    saturated: bool
    fault: str  # "none", "non_finite_input", "stale_input", ... (`fault_name` in control.rs)

@final
class Supervisor:
    """Gait safety supervisor (`safety::Supervisor`)."""

    def __new__(
        cls,
        tau_max_nm: _Vec2In = ...,
        max_joint_deviation_rad: _Vec2In = ...,
        max_ankle_deviation_m: float = 0.15,
        max_interaction_torque_nm: _Vec2In = ...,
        max_interaction_force_n: float = 300.0,
        stale_timeout_s: float = 0.01,
    ) -> Self: ...
    def filter(
        self,
        t_s: float,
        obs_t_s: float,
        phase: float,
        q: _Vec2In,
        qd: _Vec2In,
        q_ref: _Vec2In,
        qd_ref: _Vec2In,
        tau_nm: _Vec2In,
        x: _Vec2In,
        x_ref: _Vec2In,
        tau_interaction_nm: _Vec2In | None = None,
        f_interaction_n: _Vec2In | None = None,
    ) -> _SupervisedCommand: ...
    def reset(self) -> None: ...
    @property
    def latched(self) -> bool: ...
    @property
    def fault(self) -> str: ...
    @property
    def fault_count(self) -> int: ...
    @property
    def saturation_count(self) -> int: ...

def ellipse_metrics(k: _F64Array) -> _F64Array:
    """(N, 2, 2) → (N, 4): size, shape, orientation_rad, minor."""

def force_field(k: _Mat2In, x_ref: _Vec2In, points: _F64Array) -> _F64Array:
    """F = K (x_ref − p) at points (N, 2) → (N, 2) (N)."""

def equivalent_endpoint_stiffness(
    thigh_length_m: float,
    shank_length_m: float,
    k_q: _F64Array,
    q: _F64Array,
    det_tol: float = ...,
) -> tuple[_F64Array, _BoolArray]:
    """J⁻ᵀ Kq J⁻¹: ((N, 2, 2) with NaN at singular poses, (N,) valid)."""

def alignment_angle(axis_angle_rad: _F64Array, e: _F64Array) -> _F64Array:
    """Angle (rad, in [0, π/2]) between axes (N,) and errors (N, 2)."""

def aggf_weight(half_widths_m: _FloatsIn, beta: float, e: _F64Array) -> _F64Array:
    """AGGF f(e) for errors (N, 2), half-widths (−x, +x, −y, +y) (m)."""

def aggf_shape_factor(beta: float) -> float:
    """A(β) = [Γ(3/β)/Γ(1/β)]^(β/2)."""

def joint_impedance_torque(
    k_q: _Vec2In, b_q: _Vec2In, q_ref: _Vec2In, qd_ref: _Vec2In, q: _Vec2In, qd: _Vec2In
) -> _Vec2:
    """L-Eq 1 (N m)."""

def endpoint_impedance_torque(
    thigh_length_m: float,
    shank_length_m: float,
    k_x: _Mat2In,
    b_x: _Mat2In,
    x_ref: _Vec2In,
    xd_ref: _Vec2In,
    q: _Vec2In,
    qd: _Vec2In,
) -> _Vec2:
    """L-Eq 2–3 (N m)."""

def hybrid_swing_torque(
    thigh_length_m: float,
    shank_length_m: float,
    k_x: _Mat2In,
    b_x: _Mat2In,
    b_q: _Vec2In,
    x_ref: _Vec2In,
    xd_ref: _Vec2In,
    qd_ref: _Vec2In,
    q: _Vec2In,
    qd: _Vec2In,
    tau_comp: _Vec2In = ...,
) -> _Vec2:
    """L-Eq 7–9 (N m)."""

def equivalent_joint_gains(
    thigh_length_m: float,
    shank_length_m: float,
    k_x: _Mat2In,
    b_x: _Mat2In,
    b_q: _Vec2In,
    q: _Vec2In,
) -> tuple[_Mat2, _Mat2]:
    """L-Eq 11–12: (K_tot, B_tot) at pose q."""

def stability_check(
    alpha_per_s: float,
    apparent_mass_kg: _Mat2In,
    k0: _Mat2In,
    d0: _Mat2In,
    k1: _Mat2In,
    d1: _Mat2In,
    dt_s: float,
) -> tuple[float, float]:
    """Kronander–Billard: (min eig of D − αM, max eig of K̇ + αḊ − 2αK)."""

def stability_guard(
    alpha_per_s: float,
    apparent_mass_kg: _Mat2In,
    k0: _Mat2In,
    d0: _Mat2In,
    k1: _Mat2In,
    d1: _Mat2In,
    dt_s: float,
) -> tuple[_Mat2, _Mat2, float, bool]:
    """Kronander–Billard guard of a proposed update: (k, d, scale, clipped)."""

# ---------------------------------------------------------------- fes.rs

class _Ding2007State(TypedDict):
    t_s: float
    cn: float
    force_n: float
    a_n_per_s: float
    tau1_s: float
    km: float
    fitness: float
    pulse_sum: float
    drive: float
    since_pulse_s: float

@final
class Ding2007Params:
    """Validated Ding 2007 muscle; `preset` "quadriceps" | "biceps", SI overrides by name."""

    def __new__(cls, preset: str = "quadriceps", **overrides: float) -> Self: ...
    def to_dict(self) -> dict[str, float]:
        """All fields (SI); `fitness_layers` is an int, `r0_uses_km_state`/`fitness_enabled` bools."""
    def pw_factor(self, width_s: float) -> float: ...
    def current_factor(self, current_amp: float) -> float: ...
    def simulate(
        self,
        pulse_times_s: _F64Array,
        pulse_widths_s: _F64Array,
        pulse_currents_amp: _F64Array,
        t_eval_s: _F64Array,
        max_dt_s: float,
    ) -> tuple[_F64Array, _F64Array, _F64Array, _F64Array, _F64Array, _F64Array]:
        """From rest: (cn, force_n, a_n_per_s, tau1_s, km, fitness) at `t_eval_s`."""

@final
class Ding2007Stepper:
    """A muscle with its state, stepped pulse by pulse."""

    def __new__(cls, params: Ding2007Params) -> Self: ...
    def pulse(self, width_s: float, current_amp: float) -> None: ...
    def advance(self, duration_s: float, max_dt_s: float) -> None: ...
    def state(self) -> _Ding2007State: ...

# ---------------------------------------------------------------- session.rs

def gait_subject_preset(name: str, human: LegParams, body_mass_kg: float) -> dict[str, float | _Vec2]:
    """Parameters of a gait subject preset (`GAIT_SUBJECT_PRESETS`)."""

class _GaitAanSnapshot(TypedDict):
    joint_step: int
    joint_k: _F64Array  # (30, 2)
    joint_b: _F64Array  # (30, 2)
    hybrid_n_windows: int
    hybrid_step: int
    k_bar: _F64Array  # (N, 2, 2)
    k_x: _F64Array  # (N, 2, 2)
    b_x: _F64Array  # (N, 2, 2)

class _GaitSessionResult(TypedDict):
    ticks: dict[str, _F64Array]  # keys GAIT_TICK_COLUMNS
    cycles: dict[str, _F64Array]  # keys GAIT_CYCLE_COLUMNS
    windows: dict[str, _F64Array]  # keys GAIT_WINDOW_COLUMNS
    joint_windows: dict[str, _F64Array]  # keys GAIT_JOINT_WINDOW_COLUMNS
    end: Literal["completed", "safe_state", "diverged"]
    fault: str  # the core FaultCode's Debug name: "None", "JointDeviation", ...
    cycles_run: int
    ticks_run: int
    ticks_per_cycle: int
    aan_initial: _GaitAanSnapshot
    aan_final: _GaitAanSnapshot
    subject: dict[str, float | _Vec2]
    treadmill: dict[str, float]  # empty without a treadmill
    controller: str
    dt_s: float
    substeps: int
    seed: int

def gait_run_sessions(jobs: list[dict[str, Any]], threads: int = 0) -> list[_GaitSessionResult]:
    """Run gait session jobs (dict keys: `aanlab.gait.session`) in parallel, GIL released."""

class _GaitProbe(TypedDict):
    tau_subject: _F64Array
    tau_voluntary: _F64Array
    tau_spastic: _F64Array
    tau_passive: _F64Array
    q_int: _F64Array
    qdd: _F64Array
    tau_contact: _F64Array

def gait_session_probe(
    job: dict[str, Any], t_s: _F64Array, q: _F64Array, qd: _F64Array, tau: _F64Array
) -> _GaitProbe:
    """Subject torque and plant acceleration of a job at given states (all (N, 2))."""

GAIT_TICK_COLUMNS: list[str]
GAIT_CYCLE_COLUMNS: list[str]
GAIT_WINDOW_COLUMNS: list[str]
GAIT_JOINT_WINDOW_COLUMNS: list[str]
GAIT_SUBJECT_PRESETS: list[str]

# ---------------------------------------------------------------- reference.rs

# (a0, cos_coefficients, sin_coefficients) of a Fourier series (rad)
_Coeffs = tuple[float, list[float], list[float]]
_CoeffsIn = tuple[float, _FloatsIn, _FloatsIn]

@final
class ReferenceGait:
    """Periodic reference gait; times in s, outputs in rad, rad/s, rad/s²."""

    def __new__(
        cls,
        hip: _CoeffsIn,
        knee: _CoeffsIn,
        hip_sd: _CoeffsIn,
        knee_sd: _CoeffsIn,
        period_s: float,
        data_stance_fraction: float,
        stance_fraction: float,
    ) -> Self: ...
    @staticmethod
    def schwartz2008_free(period_s: float, stance_fraction: float = ...) -> ReferenceGait: ...
    @property
    def period_s(self) -> float: ...
    @property
    def stance_fraction(self) -> float: ...
    @property
    def data_stance_fraction(self) -> float: ...
    def coefficients(self) -> dict[str, _Coeffs]:
        """Keys "hip", "knee", "hip_sd", "knee_sd"."""
    def phase(self, t_s: float) -> float: ...
    def in_swing(self, t_s: float) -> bool: ...
    def q(self, t_s: float) -> _Vec2: ...
    def qd(self, t_s: float) -> _Vec2: ...
    def qdd(self, t_s: float) -> _Vec2: ...
    def sd(self, t_s: float) -> _Vec2: ...
    def sample_many(
        self, t_s: _F64Array
    ) -> tuple[_F64Array, _BoolArray, _F64Array, _F64Array, _F64Array, _F64Array]:
        """(phase (N,), in_swing (N,), q, qd, qdd, sd (N, 2))."""

MAX_HARMONICS: int
DEFAULT_HARMONICS: int
SCHWARTZ2008_FREE_TOE_OFF: float

# ---------------------------------------------------------------- elbow_plant.rs

@final
class ArmParams:
    """Forearm + hand (Winter 2009); overrides by field name, `integrator` "semi_implicit_euler" | "rk4"."""

    def __new__(cls, body_mass_kg: float, height_m: float, **overrides: float | str) -> Self: ...
    def to_dict(self) -> dict[str, float | str]: ...
    def gravity_torque(self, theta_rad: _F64Array) -> _F64Array:
        """m g lc sin θ (N m)."""
    def inverse_dynamics(self, theta_rad: _F64Array, theta_ddot_rad_per_s2: _F64Array) -> _F64Array:
        """E-Eq 2.2: I θ̈ + m g lc sin θ (N m)."""
    def passive_torque(self, theta_rad: _F64Array, theta_dot_rad_per_s: _F64Array) -> _F64Array:
        """Damping + end-stops (N m)."""
    def small_angle_period_s(self) -> float: ...
    def simulate(
        self, torque_nm: _F64Array, dt_s: float, theta0_rad: float, theta_dot0_rad_per_s: float
    ) -> tuple[_F64Array, _F64Array, _F64Array]:
        """Length n + 1: (theta_rad, theta_dot_rad_per_s, energy_j)."""

class _ExosuitRun(TypedDict):
    tension_n: _F64Array
    tension_motor_side_n: _F64Array
    load_cell_n: _F64Array
    moment_arm_m: _F64Array
    elbow_torque_nm: _F64Array
    motor_torque_nm: _F64Array
    motor_speed_rad_per_s: _F64Array
    motor_power_w: _F64Array
    motor_angle_rad: _F64Array
    stretch_m: _F64Array
    slack: _BoolArray

@final
class ExosuitParams:
    """Cable exosuit (AK60-6 class defaults); SI overrides by field name, `substeps` int."""

    def __new__(cls, **overrides: float) -> Self: ...
    def to_dict(self) -> dict[str, float]: ...
    def moment_arm_m(self, theta_rad: _F64Array) -> _F64Array:
        """P(θ) (m), E-Eq 2.4."""
    def cable_length_m(self, theta_rad: _F64Array) -> _F64Array:
        """L(θ) (m)."""
    def anchors(self, theta_rad: float) -> tuple[_Vec2, _Vec2]:
        """((xp, yp), (xd, yd)) (m)."""
    def simulate(
        self,
        speed_ref_rad_per_s: _F64Array,
        enabled: _BoolArray,
        theta_rad: _F64Array,
        theta_dot_rad_per_s: _F64Array,
        dt_s: float,
        pretension_n: float,
        seed: int,
        load_cell_stuck_n: float | None,
        cable_detached: bool,
    ) -> _ExosuitRun: ...

@final
class EmgParams:
    """EMG model; overrides (µV, s) by field name."""

    def __new__(cls, **overrides: float) -> Self: ...
    def to_dict(self) -> dict[str, float]: ...
    def expected_rms_uv(self, activation: float) -> float: ...
    def simulate(
        self, activation: _F64Array, stim_on: _BoolArray, dt_s: float, seed: int
    ) -> tuple[_F64Array, _F64Array, _BoolArray, _BoolArray]:
        """(raw_uv, emg_uv, new_sample, available)."""

def elbow_subject_table() -> list[dict[str, int | str | float]]:
    """E-Table 3.1 rows: id, sex, age_years, body_mass_kg, height_m, current_ma."""

@final
class ElbowSubjectParams:
    """Subject `index` 0–5 of E-Table 3.1; `seed` draws the scale factors (`*_log_sd` keywords)."""

    def __new__(cls, index: int, seed: int | None = None, **overrides: float) -> Self: ...
    def to_dict(self) -> dict[str, int | str | float]: ...
    def arm(self) -> ArmParams: ...
    def emg(self) -> EmgParams: ...
    def simulate(
        self,
        n_steps: int,
        dt_s: float,
        attempt_steps: Sequence[int] | NDArray[np.integer[Any]],
        attempt_levels: Sequence[int] | NDArray[np.integer[Any]],  # 60 or 90
        seed: int,
    ) -> tuple[_F64Array, _F64Array, _BoolArray, _F64Array]:
        """(activation, voluntary_torque_nm, attempting, ratio per attempt)."""

# ---------------------------------------------------------------- elbow_control.rs

# {"t_s", "kind", ...}; the other keys depend on "kind" (`event_dict` in elbow_control.rs)
_ElbowEvent = dict[str, float | str]

class _ElbowCommand(TypedDict):
    pw_us: float
    stim_frequency_hz: float
    motor_velocity_rad_s: float
    motor_torque_limit_nm: float
    motor_enabled: bool

@final
class ElbowController:
    """Hybrid elbow controller; `condition` "exo" | "fes" | "hybrid", overrides by name (SI, PW in µs)."""

    def __new__(
        cls, condition: str = "hybrid", curve: FesCurve | None = None, **overrides: float
    ) -> Self: ...
    def step(self, obs: dict[str, float]) -> tuple[_ElbowCommand, list[_ElbowEvent]]:
        """One tick; `obs` keys of ElbowObs (theta_rad, ..., emg_valid, stim_ack)."""
    def run(
        self,
        theta_rad: _F64Array,
        theta_dot_rad_s: _F64Array,
        load_cell_n: _F64Array,
        motor_velocity_rad_s: _F64Array,
        motor_torque_nm: _F64Array,
        emg: _F64Array,
        emg_valid: _F64Array,
        stim_ack: _F64Array,
    ) -> tuple[dict[str, _F64Array], list[_ElbowEvent]]:
        """Step over arrays (bools as 0/1 floats): (per-tick columns, events)."""
    def state(self) -> dict[str, float | str | None]: ...
    def params(self) -> dict[str, float]: ...
    @property
    def condition(self) -> Literal["exo", "fes", "hybrid"]: ...
    @property
    def curve(self) -> FesCurve: ...
    def thresholds(self) -> tuple[float, float]:
        """(Thr_60, Thr_90) of the current Break (NaN until the baseline is complete)."""
    def set_fes_curve(self, curve: FesCurve) -> None: ...
    def set_target_override(self, theta_rad: float | None = None) -> None: ...
    def reset_fault(self) -> list[_ElbowEvent]: ...
    def moment_arm_m(self, theta_rad: float) -> float: ...
    def arm_torque_nm(self, theta_rad: float, theta_ddot_rad_s2: float) -> float: ...

@final
class FesCurve:
    """PW–torque curve of E-Eq 2.6–2.8: a (N m), b (1/µs), c, PW max (µs)."""

    def __new__(cls, a_nm: float, b_per_us: float, c: float, pw_max_us: float = 500.0) -> Self: ...
    @staticmethod
    def default_curve() -> FesCurve: ...
    @property
    def a_nm(self) -> float: ...
    @property
    def b_per_us(self) -> float: ...
    @property
    def c(self) -> float: ...
    @property
    def pw_max_us(self) -> float: ...
    @property
    def tau_max_nm(self) -> float: ...
    def torque_nm(self, pw_us: _F64Array) -> _F64Array: ...
    def inverse_pw_us(self, tau_nm: _F64Array) -> _F64Array: ...
    def pw_for_torque_us(self, tau_nm: _F64Array, pw_offset_us: float) -> _F64Array: ...
    def pw_offset_from_delta_us(self, delta_pw_us: float, tau_ref_fes_nm: float) -> float: ...

class _CalibrationLevels(TypedDict):
    pw_us: _F64Array
    torque_steady_nm: _F64Array
    torque_max_nm: _F64Array
    theta_steady_rad: _F64Array
    n_samples: _F64Array

@final
class CalibrationSweep:
    """Automatic calibration sweep (E-Sec 2.2.5); overrides as `calibration_defaults()`."""

    def __new__(cls, **overrides: float) -> Self: ...
    def step(self, theta_rad: float, theta_dot_rad_s: float) -> float:
        """Measured θ (rad), θ̇ (rad/s) → PW (µs) for the next tick."""
    @property
    def done(self) -> bool: ...
    @property
    def duration_s(self) -> float: ...
    @property
    def level(self) -> int: ...
    def params(self) -> dict[str, float]: ...
    def levels(self) -> _CalibrationLevels: ...

def elbow_controller_defaults() -> dict[str, float]: ...
def calibration_defaults() -> dict[str, float]: ...
def min_jerk(
    theta_i: float, theta_f: float, duration_s: float, t_s: _F64Array
) -> tuple[_F64Array, _F64Array, _F64Array]:
    """E-Eq 2.13: (θ, θ̇, θ̈) at times `t_s`."""

def gain_update(gain_prev: float, k: float, gain_min: float) -> float:
    """E-Eq 2.12."""

def fatigue_index(tau_m_fes_nm: float, tau_ref_fes_nm: float) -> float:
    """E-Eq 2.11."""

# ---------------------------------------------------------------- elbow_session.rs

class _ElbowSummary(TypedDict):
    end: Literal["completed", "fault", "timeout"]
    reps_completed: int
    ticks: int
    t_end_s: float
    t_trial_start_s: float
    fault_code: int
    fault_t_s: float
    n_faults: int
    current_amp: float
    curve_abc: list[float]
    fit_ok: bool
    fit_rmse_nm: float
    tau_pre_nm: float
    tau_post_nm: float
    capacity_rested_nm: float
    capacity_pre_nm: float
    capacity_post_nm: float
    max_pw_us: float
    max_motor_torque_nm: float
    motor_torque_limit_nm: float
    body_mass_kg: float
    trial_duration_s: float

class _ElbowSessionResult(TypedDict):
    ticks: dict[str, NDArray[Any]]  # float64 columns; segment/phase/fault_code uint8, rep uint32, flags bool
    reps: dict[str, NDArray[Any]]  # float64 columns; rep/attempts uint32, traj_n uint64, flags bool
    events: dict[str, NDArray[Any]]  # t_s, a, b, c float64; segment, code uint8; rep uint32
    calibration: dict[str, NDArray[Any]]  # float64 columns; n_samples uint32
    summary: _ElbowSummary

def elbow_run_sessions(
    specs: list[dict[str, Any]], record_ticks: bool = True, threads: int = 0
) -> list[_ElbowSessionResult]:
    """Run elbow session specs (keys: `aanlab.elbow.session`) in parallel, GIL released."""

def elbow_time_sessions(specs: list[dict[str, Any]], threads: int = 1) -> tuple[int, float]:
    """Run without recording: (ticks simulated, wall seconds)."""

def elbow_fit_fes_curve(pw_us: _FloatsIn, tau_nm: _FloatsIn) -> tuple[float, float, float, float] | None:
    """Levenberg–Marquardt fit of E-Eq 2.6: (a, b, c, rmse) or None."""
