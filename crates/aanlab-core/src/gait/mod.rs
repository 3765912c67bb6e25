//! Lower-limb gait trainer (Maggioni et al. 2018): leg, treadmill, virtual subject,
//! joint / end-point / hybrid impedance control and the joint and hybrid AAN laws.
//!
//! One file per idea:
//! - [`kinematics`]: forward kinematics, Jacobians, foot points (design.md 3.1)
//! - [`leg`]: anthropometry (Winter) and rigid-body dynamics of the two-link leg (3.2)
//! - [`contact`]: treadmill penalty contact, belt friction, body-weight support (3.2)
//! - [`reference`]: periodic reference gait (hip/knee mean and SD over the cycle)
//! - [`impedance`]: joint (L-Eq 1), end-point (L-Eq 2–3) and hybrid (L-Eq 7–12) controllers
//! - [`aggf`]: asymmetric generalised Gaussian deadbands (Elguebaly & Bouguila 2013)
//! - [`joint_aan`]: joint-space AAN (L-Eq 4–6)
//! - [`hybrid_aan`]: end-point stiffness-ellipse AAN (L-Eq 13–23)
//! - [`stability`]: variable-impedance stability guard (Kronander & Billard 2016)
//! - [`ellipse`]: stiffness-ellipse metrics and force fields (L-Appendix 1)
//! - [`subject`]: virtual subjects (design.md 3.3)
//! - [`session`]: the closed loop that steps them together
pub mod aggf;
pub mod contact;
pub mod ellipse;
pub mod hybrid_aan;
pub mod impedance;
pub mod joint_aan;
pub mod kinematics;
pub mod leg;
pub mod reference;
pub mod session;
pub mod stability;
pub mod subject;
