//! The device seam: what a controller sees of the thing it drives, and what it sends to it.
//!
//! A controller never reads simulator internals. Every tick it gets one *observation* (what
//! real sensors give: angles, velocities, load-cell force, EMG, motor feedback,
//! acknowledgements, a timestamp) and returns one *command* (what real actuators take: joint
//! torques, a motor velocity reference and torque limit, a stimulation pulse width). A simulated
//! plant and a real device implement the same [`Device`] trait, so one controller and one
//! supervisor run unchanged against either.
//!
//! A session loop is then a short sequence of named stages, in the spirit of MuJoCo's
//! `mj_step1` / `mj_step2` split:
//!
//! ```text
//! sense    obs = device.read()
//! control  cmd = controller.step(&obs)       (and the supervisor's filter)
//! actuate  device.write(&cmd)
//! advance  device.advance(dt)                 (simulation only: a real device's time passes by itself)
//! record   sink.record(...)
//! ```
//!
//! The observation and command types are per system: for the gait trainer, joint angles and
//! velocities in, joint torques out; for the elbow, [`crate::elbow::controller::ElbowObs`] in and
//! [`crate::elbow::controller::ElbowCommand`] out (exosuit motor + stimulator).

/// Something a controller drives: a simulated plant or real hardware.
///
/// `read` and `write` must not allocate and must return in bounded time (they run inside the
/// control tick). A real driver's `read` returns its latest readings without waiting for new
/// ones; staleness is the supervisor's business (the observation carries timestamps/flags).
pub trait Device {
    /// One tick's sensor readings.
    type Observation;
    /// One tick's actuator command (held until the next `write`).
    type Command;

    /// Sense: the sensors' readings now.
    fn read(&mut self) -> Self::Observation;

    /// Actuate: hand `command` to the actuators; it acts until the next `write`.
    fn write(&mut self, command: &Self::Command);
}

/// A simulated device: its time advances only when the session loop says so.
pub trait SimulatedDevice: Device {
    /// Advance the physics by one control period `dt_s` (s) with the last written command held.
    fn advance(&mut self, dt_s: f64);

    /// Simulation time (s) of the state that the next [`Device::read`] reports.
    fn time_s(&self) -> f64;
}
