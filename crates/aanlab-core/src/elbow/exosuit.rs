//! Cable-driven elbow exosuit: AK60-6-class geared motor with an inner velocity loop, 35 mm pulley,
//! Bowden cable that can only pull, capstan sheath friction, series load cell and the anchor
//! geometry that gives the moment arm P(θ) of E-Eq 2.4 (`τ_m^exo = P(θ) f`).
//!
//! Hardware (E-Sec 2.1.1): T-Motor AK60-6 (24 V, 6:1 planetary), pulley 35 mm, Kevlar tendon in a
//! Shimano SLR 5 mm Bowden sheath from the back-mounted actuator to two anchor points on the
//! textile harness (proximal on the upper arm, distal on the forearm), load cell ZNLBM-1 (20 kg)
//! between the cable and the distal anchor.
//!
//! Model (all quantities on the motor *output* shaft, after the 6:1 gear):
//! ```text
//! anchors (elbow at origin, upper arm along +y, forearm e_f = (sin θ, −cos θ), anterior n_f = (cos θ, sin θ)):
//!   p_prox = (h_p, d_p),   p_dist(θ) = d_d e_f + h_d n_f
//! free cable length   L(θ) = |p_prox − p_dist(θ)|
//! moment arm          P(θ) = (p_dist × u)_z,  u = (p_prox − p_dist)/L   (= −dL/dθ)      (E-Eq 2.4)
//! cable stretch       δ = L(θ) + r_p φ − ℓ0     (φ: output-shaft angle, reel-in positive)
//! arm-side tension    T = max(0, k δ + c δ̇) if δ > 0, else 0      (the cable only pulls)
//! sheath (capstan)    T_motor = T exp(μ β tanh(r_p ω / v_ε))        (Euler–Eytelwein, smoothed sign)
//! elbow torque        τ_exo = T P(θ)
//! velocity loop       τ_m = sat(K_p (ω_r − ω) + K_i ∫(ω_r − ω) dt),  K_p = J ω_bw,  K_i = b ω_bw
//! motor               J ω̇ = τ_m − b ω − r_p T_motor,  φ̇ = ω
//! saturation          |τ_m| ≤ τ_peak, and when motoring (τ_m ω > 0) |τ_m| ≤ τ_peak (1 − |ω|/ω_0)
//! ```
//! With K_i/K_p = b/J the PI zero cancels the mechanical pole and the unloaded closed loop is
//! exactly first order, ω/ω_r = ω_bw / (s + ω_bw).
//!
//! The thesis (E-Sec 2.2.2) cites Missiroli et al. 2020 (Front Robot AI 7:190) for P(θ) but gives no
//! geometry; the anchor distances below are *chosen* (typical textile-harness placement).
//!
//! Parameter sources
//! - gear ratio 6 and 24 V supply: the thesis (E-Sec 2.1.1).
//! - peak output torque 9 N·m: T-Motor AK60-6 specification as encoded in IHMC's
//!   `TMotorAK606Parameters` ("Peak torque according to store.tmotor.com product 1201", T_MAX 9 N·m).
//!   Rated (continuous) output torque 3 N·m: T-Motor data-sheet value as commonly quoted; not
//!   re-verified against the data sheet here. Only the peak limits the command.
//! - no-load output speed ω_0 = KV · V / N = 80 rpm/V × 24 V / 6 = 320 rpm = 33.5 rad/s
//!   (KV 80 rpm/V for the AK60-6 KV80 winding) — derived.
//! - rotor inertia 2.8e-5 kg·m² (reflected ×36 ≈ 1.0e-3 kg·m² at the output) and output viscous
//!   friction 0.01 N·m·s/rad — *chosen*, order of magnitude of 60-mm outrunner actuators.
//! - pulley radius 0.0175 m (35 mm pulley, E-Sec 2.1.1).
//! - lumped cable + harness stiffness 1e4 N/m and damping 50 N·s/m — *chosen* (textile exosuits are
//!   series-elastic; Xiloyannis et al. 2019, J NeuroEng Rehabil 16:80, Fig. 1d).
//! - sheath friction μ = 0.1 over a total bend β = π rad (capstan law for Bowden cables, e.g.
//!   Schiele et al. 2006, IROS, "Bowden cable actuator for force-feedback exoskeletons") — *chosen*.
//! - load cell range 20 kg × g = 196.1 N (ZNLBM-1, E-Sec 2.1.1), noise σ = 0.2 N — *chosen*.
use crate::error::{in_range, non_negative, positive, ParamError};
use crate::elbow::noise::Gauss;
use crate::rng::Rng;
use crate::elbow::arm::ElbowAngle;

/// The cable's routing: the two anchors on the harness (E-Eq 2.4) and the motor pulley. One
/// definition for the plant ([`ExosuitSpec::cable`]) and the controller, which takes the suit's.
///
/// Elbow at the origin, upper arm along +y, anterior +x: proximal anchor A = (h_p, d_p), distal
/// anchor B(θ) = d_d (sin θ, −cos θ) + h_d (cos θ, sin θ) on the forearm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CableGeometry {
    /// d_p: proximal anchor distance from the elbow along the upper arm, m (*chosen* 0.15).
    pub proximal_m: f64,
    /// h_p: proximal anchor offset, anterior of the upper-arm axis, m (*chosen* 0.04).
    pub proximal_offset_m: f64,
    /// d_d: distal anchor distance from the elbow along the forearm, m (*chosen* 0.12).
    pub distal_m: f64,
    /// h_d: distal anchor offset, anterior of the forearm axis, m (*chosen* 0.04).
    pub distal_offset_m: f64,
    /// r_p: pulley radius, m (35 mm pulley, E-Sec 2.1.1: 0.0175).
    pub pulley_radius_m: f64,
}

impl Default for CableGeometry {
    fn default() -> Self {
        Self { proximal_m: 0.15, proximal_offset_m: 0.04, distal_m: 0.12, distal_offset_m: 0.04, pulley_radius_m: 0.0175 }
    }
}

/// Length and moment arm of the cable at one angle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CablePath {
    /// L(θ): straight cable length between the anchors, m.
    pub length_m: f64,
    /// P(θ): moment arm of the cable about the elbow, m (E-Eq 2.4; positive = tension flexes).
    pub moment_arm_m: f64,
}

impl CableGeometry {
    /// Check the fields (`names`: the owner's field names, in declaration order).
    pub fn validate(&self, names: [&'static str; 5]) -> Result<(), ParamError> {
        in_range(names[0], self.proximal_m, 0.01, 0.5, "in [0.01, 0.5] m")?;
        in_range(names[1], self.proximal_offset_m, 0.0, 0.2, "in [0, 0.2] m")?;
        in_range(names[2], self.distal_m, 0.01, 0.5, "in [0.01, 0.5] m")?;
        in_range(names[3], self.distal_offset_m, 0.0, 0.2, "in [0, 0.2] m")?;
        if self.proximal_offset_m + self.distal_offset_m <= 0.0 {
            return Err(ParamError { field: names[3], value: self.distal_offset_m, allowed: "> 0 m when the proximal offset is 0" });
        }
        in_range(names[4], self.pulley_radius_m, 1e-3, 0.2, "in [0.001, 0.2] m")
    }

    /// Proximal and distal anchor positions (m) in the upper-arm frame at `angle`.
    #[inline]
    pub fn anchors(&self, angle: &ElbowAngle) -> ([f64; 2], [f64; 2]) {
        let (sn, cs) = (angle.sin, angle.cos);
        let prox = [self.proximal_offset_m, self.proximal_m];
        let dist = [self.distal_m * sn + self.distal_offset_m * cs, -self.distal_m * cs + self.distal_offset_m * sn];
        (prox, dist)
    }

    /// L(θ) and P(θ) at `angle`: L = |A − B|, P = (B × u)_z with u = (A − B)/L, the signed
    /// perpendicular distance from the elbow to the cable line (= −dL/dθ, E-Eq 2.4); 0 for a
    /// degenerate length.
    #[inline]
    pub fn path(&self, angle: &ElbowAngle) -> CablePath {
        let (p, d) = self.anchors(angle);
        let (ux, uy) = (p[0] - d[0], p[1] - d[1]);
        let l = crate::math::sqrt(ux * ux + uy * uy);
        let arm = if l < 1e-9 { 0.0 } else { (d[0] * uy - d[1] * ux) / l };
        CablePath { length_m: l, moment_arm_m: arm }
    }

    /// L(θ), m.
    pub fn length_m(&self, theta_rad: f64) -> f64 {
        self.path(&ElbowAngle::new(theta_rad)).length_m
    }

    /// P(θ), m (E-Eq 2.4). With the straight-line model P turns negative only if the anchors are
    /// placed so that the cable line passes behind the elbow at extreme flexion (not with the
    /// defaults, P(145°) = 0.019 m; a real cable would then wrap over the soft tissue).
    pub fn moment_arm_m(&self, theta_rad: f64) -> f64 {
        self.path(&ElbowAngle::new(theta_rad)).moment_arm_m
    }
}

/// Motor, cable, sheath, load cell and anchor parameters (SI, plain data). Validate with [`ExosuitParams::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExosuitSpec {
    /// N: planetary gear ratio (AK60-6: 6).
    pub gear_ratio: f64,
    /// Rotor inertia on the motor side, kg·m² (*chosen* 2.8e-5).
    pub rotor_inertia_kg_m2: f64,
    /// Extra inertia on the output (pulley, gear carrier), kg·m² (*chosen* 2e-5).
    pub output_extra_inertia_kg_m2: f64,
    /// b: viscous friction on the output shaft, N·m·s/rad (*chosen* 0.01).
    pub output_damping_nm_s_per_rad: f64,
    /// τ_peak: peak output torque, N·m (AK60-6: 9). The command saturates here.
    pub peak_torque_nm: f64,
    /// Rated (continuous) output torque, N·m (AK60-6: 3). Informational (reports, checks).
    pub rated_torque_nm: f64,
    /// ω_0: no-load output speed at the supply voltage, rad/s (80 rpm/V × 24 V / 6 = 33.5 rad/s).
    pub no_load_speed_rad_per_s: f64,
    /// ω_bw: closed-loop bandwidth of the velocity loop, rad/s (*chosen* 60).
    pub velocity_bandwidth_rad_per_s: f64,
    /// k: lumped cable + harness stiffness, N/m (*chosen* 1e4).
    pub cable_stiffness_n_per_m: f64,
    /// c: cable damping (only while taut), N·s/m (*chosen* 50).
    pub cable_damping_n_s_per_m: f64,
    /// μ: sheath friction coefficient (*chosen* 0.1).
    pub sheath_friction_coeff: f64,
    /// β: total bend angle of the Bowden sheath, rad (*chosen* π).
    pub sheath_wrap_rad: f64,
    /// v_ε: sliding-speed scale of the smoothed friction sign, m/s (*chosen* 0.005).
    pub sheath_slip_speed_m_per_s: f64,
    /// Anchors and pulley of the cable (E-Eq 2.4).
    pub cable: CableGeometry,
    /// Load-cell full scale, N (ZNLBM-1, 20 kg: 196.1 N). Readings saturate at ± this.
    pub load_cell_range_n: f64,
    /// Load-cell noise standard deviation, N (*chosen* 0.2).
    pub load_cell_noise_n: f64,
    /// Motor-loop substeps per call of [`step`] (≥ 1).
    pub substeps: u32,
}

impl Default for ExosuitSpec {
    fn default() -> Self {
        Self {
            gear_ratio: 6.0,
            rotor_inertia_kg_m2: 2.8e-5,
            output_extra_inertia_kg_m2: 2.0e-5,
            output_damping_nm_s_per_rad: 0.01,
            peak_torque_nm: 9.0,
            rated_torque_nm: 3.0,
            no_load_speed_rad_per_s: 80.0 * 24.0 / 6.0 * core::f64::consts::TAU / 60.0,
            velocity_bandwidth_rad_per_s: 60.0,
            cable_stiffness_n_per_m: 1.0e4,
            cable_damping_n_s_per_m: 50.0,
            sheath_friction_coeff: 0.1,
            sheath_wrap_rad: core::f64::consts::PI,
            sheath_slip_speed_m_per_s: 0.005,
            cable: CableGeometry::default(),
            load_cell_range_n: 20.0 * 9.80665,
            load_cell_noise_n: 0.2,
            substeps: 1,
        }
    }
}

/// Validated, immutable exosuit parameters with the derived loop gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExosuitParams {
    spec: ExosuitSpec,
    /// J: total output-side inertia, kg·m².
    inertia_kg_m2: f64,
    /// K_p of the velocity loop, N·m·s/rad.
    kp: f64,
    /// K_i of the velocity loop, N·m/rad.
    ki: f64,
}

impl Default for ExosuitParams {
    fn default() -> Self {
        Self::new(ExosuitSpec::default()).expect("defaults are valid")
    }
}

impl ExosuitParams {
    /// Validate `spec`; the error names the first offending field, its value and the allowed range.
    pub fn new(spec: ExosuitSpec) -> Result<Self, ParamError> {
        positive("exosuit.gear_ratio", spec.gear_ratio, "> 0")?;
        positive("exosuit.rotor_inertia_kg_m2", spec.rotor_inertia_kg_m2, "> 0 kg m^2")?;
        non_negative("exosuit.output_extra_inertia_kg_m2", spec.output_extra_inertia_kg_m2, ">= 0 kg m^2")?;
        non_negative("exosuit.output_damping_nm_s_per_rad", spec.output_damping_nm_s_per_rad, ">= 0 N m s/rad")?;
        positive("exosuit.peak_torque_nm", spec.peak_torque_nm, "> 0 N m")?;
        in_range("exosuit.rated_torque_nm", spec.rated_torque_nm, 0.0, spec.peak_torque_nm, "in [0, peak_torque_nm] N m")?;
        positive("exosuit.no_load_speed_rad_per_s", spec.no_load_speed_rad_per_s, "> 0 rad/s")?;
        positive("exosuit.velocity_bandwidth_rad_per_s", spec.velocity_bandwidth_rad_per_s, "> 0 rad/s")?;
        positive("exosuit.cable_stiffness_n_per_m", spec.cable_stiffness_n_per_m, "> 0 N/m")?;
        non_negative("exosuit.cable_damping_n_s_per_m", spec.cable_damping_n_s_per_m, ">= 0 N s/m")?;
        in_range("exosuit.sheath_friction_coeff", spec.sheath_friction_coeff, 0.0, 1.0, "in [0, 1]")?;
        in_range("exosuit.sheath_wrap_rad", spec.sheath_wrap_rad, 0.0, 4.0 * core::f64::consts::PI, "in [0, 4 pi] rad")?;
        positive("exosuit.sheath_slip_speed_m_per_s", spec.sheath_slip_speed_m_per_s, "> 0 m/s")?;
        spec.cable.validate(["exosuit.anchor_proximal_m", "exosuit.anchor_proximal_offset_m", "exosuit.anchor_distal_m",
                             "exosuit.anchor_distal_offset_m", "exosuit.pulley_radius_m"])?;
        positive("exosuit.load_cell_range_n", spec.load_cell_range_n, "> 0 N")?;
        non_negative("exosuit.load_cell_noise_n", spec.load_cell_noise_n, ">= 0 N")?;
        in_range("exosuit.substeps", spec.substeps as f64, 1.0, 1000.0, "an integer in [1, 1000]")?;
        let j = spec.rotor_inertia_kg_m2 * spec.gear_ratio * spec.gear_ratio + spec.output_extra_inertia_kg_m2;
        let kp = j * spec.velocity_bandwidth_rad_per_s;
        let ki = spec.output_damping_nm_s_per_rad * spec.velocity_bandwidth_rad_per_s;
        Ok(Self { spec, inertia_kg_m2: j, kp, ki })
    }

    /// The validated values.
    pub fn spec(&self) -> &ExosuitSpec {
        &self.spec
    }

    /// J: output-side inertia `J_rotor N² + J_extra`, kg·m².
    pub fn output_inertia_kg_m2(&self) -> f64 {
        self.inertia_kg_m2
    }

    /// (K_p, K_i) of the velocity loop (N·m·s/rad, N·m/rad), derived from ω_bw.
    pub fn velocity_gains(&self) -> (f64, f64) {
        (self.kp, self.ki)
    }

    /// The cable's anchors and pulley.
    pub fn cable(&self) -> &CableGeometry {
        &self.spec.cable
    }

    /// Peak motor torque available at output speed ω when motoring in direction `sign(τ)`, N·m.
    pub fn torque_limit_nm(&self, speed_rad_per_s: f64, torque_sign: f64) -> f64 {
        let s = &self.spec;
        if torque_sign * speed_rad_per_s > 0.0 {
            self.motoring_limit_nm(speed_rad_per_s)
        } else {
            s.peak_torque_nm
        }
    }

    /// Torque limit while motoring at output speed ω: `τ_peak max(0, 1 − |ω|/ω_0)`, N·m.
    #[inline]
    fn motoring_limit_nm(&self, speed_rad_per_s: f64) -> f64 {
        self.spec.peak_torque_nm * (1.0 - crate::math::fabs(speed_rad_per_s) / self.spec.no_load_speed_rad_per_s).max(0.0)
    }
}

/// Exosuit state: motor, cable reference length, velocity-loop integrator, load-cell noise and faults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExosuitState {
    /// φ: output-shaft angle, rad (reel-in positive).
    pub motor_angle_rad: f64,
    /// ω: output-shaft speed, rad/s.
    pub motor_speed_rad_per_s: f64,
    /// ℓ0: cable length offset, m; the cable is taut when `L(θ) + r_p φ > ℓ0`.
    pub cable_offset_m: f64,
    /// ∫(ω_r − ω) dt of the velocity loop, rad.
    pub integrator_rad: f64,
    /// Noise generator of the load cell.
    pub rng: Rng,
    /// Normal draws from `rng` (ziggurat, see [`crate::elbow::noise`]).
    pub gauss: Gauss,
    /// Fault injection: the load cell reads this constant value, N (`None`: healthy).
    pub load_cell_stuck_n: Option<f64>,
    /// Fault injection: the cable is detached (tension 0 whatever the motor does).
    pub cable_detached: bool,
}

impl ExosuitState {
    /// Motor at rest at φ = 0 with the cable at `pretension_n` (≥ 0; 0 = just taut) for elbow angle θ.
    pub fn new(params: &ExosuitParams, theta_rad: f64, pretension_n: f64, seed: u64) -> Self {
        let pre = if pretension_n.is_finite() { pretension_n.max(0.0) } else { 0.0 };
        Self {
            motor_angle_rad: 0.0,
            motor_speed_rad_per_s: 0.0,
            cable_offset_m: params.spec.cable.length_m(theta_rad) - pre / params.spec.cable_stiffness_n_per_m,
            integrator_rad: 0.0,
            rng: Rng::new(seed),
            gauss: Gauss::new(),
            load_cell_stuck_n: None,
            cable_detached: false,
        }
    }
}

/// Inputs for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExosuitInput {
    /// ω_r: commanded output-shaft speed (from the PID admittance, E-Eq 2.5), rad/s; clamped to ±ω_0.
    pub speed_ref_rad_per_s: f64,
    /// Motor driver enabled (false: zero torque, back-drivable; the FES condition's "motor off").
    pub enabled: bool,
    /// θ with its sine and cosine: the elbow angle, rad (the loop's kinematics of this tick).
    pub angle: ElbowAngle,
    /// θ̇: current elbow velocity, rad/s.
    pub theta_dot_rad_per_s: f64,
}

impl Default for ExosuitInput {
    fn default() -> Self {
        Self { speed_ref_rad_per_s: 0.0, enabled: false, angle: ElbowAngle::new(0.0), theta_dot_rad_per_s: 0.0 }
    }
}

/// Outputs of one step (values at the start of the step, held over it).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExosuitOutput {
    /// True cable tension at the arm side, N (≥ 0).
    pub tension_n: f64,
    /// Cable tension at the motor side (after sheath friction), N (≥ 0).
    pub tension_motor_side_n: f64,
    /// Load-cell reading, N (noisy, saturated, possibly stuck).
    pub load_cell_n: f64,
    /// P(θ), m.
    pub moment_arm_m: f64,
    /// τ_exo = T P(θ): torque on the elbow, N·m.
    pub elbow_torque_nm: f64,
    /// Motor output torque τ_m, N·m (|τ_m| ≤ peak).
    pub motor_torque_nm: f64,
    /// Motor output speed ω_m at the end of the step, rad/s.
    pub motor_speed_rad_per_s: f64,
    /// Motor mechanical power τ_m ω_m, W (E-Eq 3.3 before the division by body mass).
    pub motor_power_w: f64,
    /// Cable stretch δ, m (≤ 0: slack).
    pub stretch_m: f64,
    /// Cable slack (δ ≤ 0 or detached).
    pub slack: bool,
}

/// Arm-side tension (N) for stretch δ (m) and stretch rate δ̇ (m/s): the cable only pulls.
#[inline]
pub fn cable_tension_n(params: &ExosuitParams, stretch_m: f64, stretch_rate_m_per_s: f64) -> f64 {
    if stretch_m <= 0.0 {
        return 0.0;
    }
    let s = &params.spec;
    (s.cable_stiffness_n_per_m * stretch_m + s.cable_damping_n_s_per_m * stretch_rate_m_per_s).max(0.0)
}


/// Motor-side tension (N) from arm-side tension T for output speed ω (capstan law, smoothed sign).
#[inline]
pub fn motor_side_tension_n(params: &ExosuitParams, tension_n: f64, speed_rad_per_s: f64) -> f64 {
    if tension_n == 0.0 {
        return tension_n; // slack or detached cable: nothing to scale (skips tanh and exp)
    }
    let s = &params.spec;
    // smoothed sign of the sheath's sliding speed r_p ω
    let slip = crate::math::tanh(s.cable.pulley_radius_m * speed_rad_per_s / s.sheath_slip_speed_m_per_s);
    tension_n * crate::math::exp(s.sheath_friction_coeff * s.sheath_wrap_rad * slip)
}

/// One motor/cable sub-step of length `h` at cable path `path` and elbow velocity `theta_dot`
/// (see the model in the module docs). Returns (τ_motor, T_arm, T_motor-side, stretch) at its start.
#[inline]
fn substep(params: &ExosuitParams, state: &mut ExosuitState, enabled: bool, w_ref: f64, path: CablePath, theta_dot: f64,
           h: f64) -> (f64, f64, f64, f64) {
    let s = &params.spec;
    let r_p = s.cable.pulley_radius_m;
    let w = state.motor_speed_rad_per_s;
    let stretch = path.length_m + r_p * state.motor_angle_rad - state.cable_offset_m;
    // dL/dt = −P θ̇ (P = −dL/dθ)
    let stretch_rate = -path.moment_arm_m * theta_dot + r_p * w;
    let t_arm = if state.cable_detached { 0.0 } else { cable_tension_n(params, stretch, stretch_rate) };
    let t_mot = motor_side_tension_n(params, t_arm, w);
    // velocity loop (PI, conditional integration as anti-windup)
    let err = w_ref - w;
    let tau = if enabled {
        let raw = params.kp * err + params.ki * state.integrator_rad;
        // motoring (τ ω > 0 with τ's sign taken as sign(raw), as `torque_limit_nm`): the
        // torque–speed line limits the torque, else the peak
        let motoring = if raw >= 0.0 { w > 0.0 } else { w < 0.0 };
        let lim = if motoring { params.motoring_limit_nm(w) } else { s.peak_torque_nm };
        let sat = raw.clamp(-lim, lim);
        if sat == raw || raw * err < 0.0 {
            state.integrator_rad += h * err;
        }
        sat
    } else {
        state.integrator_rad = 0.0;
        0.0
    };
    let acc = (tau - s.output_damping_nm_s_per_rad * w - r_p * t_mot) / params.inertia_kg_m2;
    state.motor_speed_rad_per_s = w + h * acc;
    state.motor_angle_rad += h * state.motor_speed_rad_per_s;
    (tau, t_arm, t_mot, stretch)
}

/// Advance motor and cable by `dt_s`. Allocation-free. Non-finite inputs are replaced by safe
/// values (speed command 0, angle 0 for the cable path, velocity 0) so the plant stays finite.
#[inline]
pub fn step(params: &ExosuitParams, state: &mut ExosuitState, input: &ExosuitInput, dt_s: f64) -> ExosuitOutput {
    let s = &params.spec;
    let angle = if input.angle.theta_rad.is_finite() { input.angle } else { ElbowAngle::new(0.0) };
    let path = s.cable.path(&angle);
    let theta_dot = if input.theta_dot_rad_per_s.is_finite() { input.theta_dot_rad_per_s } else { 0.0 };
    // the drive accepts a finite speed command within ±ω_0, else 0
    let w0 = s.no_load_speed_rad_per_s;
    let w_ref = if input.speed_ref_rad_per_s.is_finite() { input.speed_ref_rad_per_s.clamp(-w0, w0) } else { 0.0 };
    let n = s.substeps.max(1);
    let h = dt_s / n as f64;
    // the outputs are those of the first sub-step (the tensions acting over the arm's step), the
    // motor torque the mean over the sub-steps
    let (mut tau_sum, mut t_arm, mut t_mot, mut stretch) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        let (tau, ta, tm, st) = substep(params, state, input.enabled, w_ref, path, theta_dot, h);
        if i == 0 {
            (tau_sum, t_arm, t_mot, stretch) = (tau, ta, tm, st);
        } else {
            tau_sum += tau;
        }
    }
    let motor_torque_nm = tau_sum / n as f64;
    ExosuitOutput {
        tension_n: t_arm,
        tension_motor_side_n: t_mot,
        load_cell_n: load_cell_reading(params, state, t_arm),
        moment_arm_m: path.moment_arm_m,
        elbow_torque_nm: t_arm * path.moment_arm_m,
        motor_torque_nm,
        motor_speed_rad_per_s: state.motor_speed_rad_per_s,
        motor_power_w: motor_torque_nm * state.motor_speed_rad_per_s,
        stretch_m: stretch,
        slack: stretch <= 0.0 || state.cable_detached,
    }
}

/// Load-cell reading (N) for arm-side tension `tension_n`: noisy and saturated, or stuck.
#[inline]
fn load_cell_reading(params: &ExosuitParams, state: &mut ExosuitState, tension_n: f64) -> f64 {
    let s = &params.spec;
    match state.load_cell_stuck_n {
        Some(v) => v,
        None => {
            let noise = if s.load_cell_noise_n > 0.0 { s.load_cell_noise_n * state.gauss.next(&mut state.rng) } else { 0.0 };
            (tension_n + noise).clamp(-s.load_cell_range_n, s.load_cell_range_n)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moment_arm_is_minus_dl_dtheta() {
        let p = ExosuitParams::default();
        for k in 0..=25 {
            let th = k as f64 * 0.1;
            let h = 1e-6;
            let fd = -(p.cable().length_m(th + h) - p.cable().length_m(th - h)) / (2.0 * h);
            assert!((fd - p.cable().moment_arm_m(th)).abs() < 1e-7, "theta {th}: {fd} vs {}", p.cable().moment_arm_m(th));
        }
        // straight arm: the cable runs parallel to the arm at the anchor offset
        assert!((p.cable().moment_arm_m(0.0) - 0.04).abs() < 1e-12);
    }

    #[test]
    fn velocity_step_is_first_order_and_torque_bounded() {
        let p = ExosuitParams::default();
        let mut st = ExosuitState::new(&p, 0.3, 0.0, 1);
        st.cable_detached = true; // unloaded
        let dt = 1e-3;
        let inp = ExosuitInput { speed_ref_rad_per_s: 5.0, enabled: true, angle: ElbowAngle::new(0.3), theta_dot_rad_per_s: 0.0 };
        let wbw = p.spec().velocity_bandwidth_rad_per_s;
        let j = p.output_inertia_kg_m2();
        let b = p.spec().output_damping_nm_s_per_rad;
        let (kp, ki) = p.velocity_gains();
        // discrete-time truth of this explicit loop: e_{k+1} = e_k − h/J (kp e_k + ki Σ h e − b ω_k)
        let (mut w, mut integ) = (0.0f64, 0.0f64);
        for k in 0..200 {
            let out = step(&p, &mut st, &inp, dt);
            let e = 5.0 - w;
            let tau = kp * e + ki * integ;
            integ += dt * e;
            w += dt * (tau - b * w) / j;
            assert!((out.motor_speed_rad_per_s - w).abs() < 1e-9, "step {k}");
            assert!(out.motor_torque_nm.abs() <= p.spec().peak_torque_nm + 1e-12);
            let t = (k + 1) as f64 * dt;
            let cont = 5.0 * (1.0 - crate::math::exp(-wbw * t));
            assert!((w - cont).abs() < 0.2, "t {t}: {w} vs first-order {cont}");
        }
    }

    #[test]
    fn cable_never_pushes_and_goes_slack() {
        let p = ExosuitParams::default();
        let mut st = ExosuitState::new(&p, 0.2, 10.0, 3);
        // motor holds position (speed 0) while the arm flexes fast: the cable must go slack
        let mut theta = 0.2;
        let mut slack_seen = false;
        for _ in 0..1000 {
            let inp = ExosuitInput { speed_ref_rad_per_s: 0.0, enabled: true, angle: ElbowAngle::new(theta), theta_dot_rad_per_s: 2.0 };
            let out = step(&p, &mut st, &inp, 1e-3);
            assert!(out.tension_n >= 0.0 && out.tension_motor_side_n >= 0.0);
            slack_seen |= out.slack && out.tension_n == 0.0;
            theta += 2.0e-3;
        }
        assert!(slack_seen);
    }

    #[test]
    fn coupled_with_the_arm_gravity_compensation_is_stable() {
        use crate::elbow::arm::{self, ArmInput, ArmParams, ArmState};
        // Break-phase-like use: the torque reference is the gravity torque at the current angle
        // (E-Eq 2.2), a proportional admittance maps the torque error to a speed command.
        let ap = ArmParams::from_anthropometry(110.0, 1.91).unwrap();
        let p = ExosuitParams::default();
        let mut arm_st = ArmState::at_rest(1.5);
        let mut st = ExosuitState::new(&p, 1.5, ap.gravity_torque(1.5) / p.cable().moment_arm_m(1.5), 2);
        let mut max_speed: f64 = 0.0;
        for k in 0..10_000 {
            let tau_ref = ap.gravity_torque(arm_st.theta_rad);
            let tau_meas = p.cable().moment_arm_m(arm_st.theta_rad) * st_tension(&p, &st, &arm_st);
            let inp = ExosuitInput {
                speed_ref_rad_per_s: 1.0 * (tau_ref - tau_meas),
                enabled: true,
                angle: ElbowAngle::new(arm_st.theta_rad),
                theta_dot_rad_per_s: arm_st.theta_dot_rad_per_s,
            };
            let out = step(&p, &mut st, &inp, 1e-3);
            let angle = ElbowAngle::new(arm_st.theta_rad);
            arm::step(&ap, &mut arm_st, &angle, &ArmInput { exo_torque_nm: out.elbow_torque_nm, ..Default::default() }, 1e-3);
            assert!(out.motor_torque_nm.abs() <= p.spec().peak_torque_nm);
            if k > 5000 {
                max_speed = max_speed.max(arm_st.theta_dot_rad_per_s.abs());
            }
        }
        // neutral equilibrium (no position reference): the arm settles, without oscillation growth,
        // and the cable carries the gravity torque at the final angle
        assert!((arm_st.theta_rad - 1.5).abs() < 0.3, "theta {}", arm_st.theta_rad);
        assert!(max_speed < 0.02, "residual speed {max_speed}");
        let tau_meas = p.cable().moment_arm_m(arm_st.theta_rad) * st_tension(&p, &st, &arm_st);
        let tau_g = ap.gravity_torque(arm_st.theta_rad);
        assert!((tau_meas - tau_g).abs() < 0.02 * tau_g, "{tau_meas} vs {tau_g}");
    }

    fn st_tension(p: &ExosuitParams, st: &ExosuitState, a: &crate::elbow::arm::ArmState) -> f64 {
        let stretch = p.cable().length_m(a.theta_rad) + p.cable().pulley_radius_m * st.motor_angle_rad - st.cable_offset_m;
        cable_tension_n(p, stretch, 0.0)
    }
}
