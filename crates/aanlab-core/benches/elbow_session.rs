//! Criterion benches of the closed elbow loop (`aanlab_core::elbow::session`).
//!
//! - `elbow/session_repetition/<condition>`: one repetition of the thesis protocol (Break with the
//!   intention attempt, 3-s minimum-jerk flexion, [Compensation], extension) of subject 6, the whole
//!   loop at 1 kHz (arm, Ding 2007 biceps, exosuit, EMG, subject, controller, stimulator), no
//!   calibration, no recording; reported per tick through `Throughput::Elements`.
//! - `elbow/calibration_sweep`: the 25-level calibration sweep (≈ 125 s simulated) alone.
use aanlab_core::elbow::controller::Condition;
use aanlab_core::elbow::session::{ElbowSession, ElbowSessionSpec, NullElbowSink};
use criterion::{criterion_group, Criterion, Throughput};
use std::hint::black_box;

fn repetition_spec(condition: Condition) -> ElbowSessionSpec {
    let mut spec = ElbowSessionSpec::for_study(0, 5, condition, 1);
    spec.run_calibration = false;
    spec.post_test = false;
    spec.fes_curve_abc = [0.107, 0.0168, 0.0148]; // subject 6's fitted curve (aanlab elbow calibrate)
    spec
}

fn bench_repetition(c: &mut Criterion) {
    let mut g = c.benchmark_group("elbow/session_repetition");
    for (name, cond) in [("exo", Condition::Exo), ("fes", Condition::Fes), ("hybrid", Condition::Hybrid)] {
        let session = ElbowSession::new(repetition_spec(cond)).expect("valid spec");
        let ticks = session.run(&mut NullElbowSink).ticks;
        g.throughput(Throughput::Elements(ticks));
        g.bench_function(name, |b| b.iter(|| black_box(session.run(&mut NullElbowSink))));
    }
    g.finish();
}

fn bench_calibration(c: &mut Criterion) {
    let mut spec = ElbowSessionSpec::for_study(0, 5, Condition::Hybrid, 0);
    spec.post_test = false;
    let session = ElbowSession::new(spec).expect("valid spec");
    let ticks = session.run(&mut NullElbowSink).ticks;
    let mut g = c.benchmark_group("elbow");
    g.throughput(Throughput::Elements(ticks));
    g.sample_size(10);
    g.bench_function("calibration_sweep", |b| b.iter(|| black_box(session.run(&mut NullElbowSink))));
    g.finish();
}

criterion_group!(benches, bench_repetition, bench_calibration);

/// `AANLAB_CALLGRIND=<exo|fes|hybrid|calibration|bench>:<runs>` runs that many repetitions (or
/// calibration sweeps) of the benched session without criterion and exits: for instruction counts
/// with `valgrind --tool=callgrind` (run once with 0 runs and subtract the set-up cost).
fn callgrind_mode() -> bool {
    let Ok(v) = std::env::var("AANLAB_CALLGRIND") else { return false };
    let (name, n) = v.split_once(':').unwrap_or((v.as_str(), "1"));
    let n: u32 = n.parse().unwrap_or(1);
    let spec = match name {
        "exo" => repetition_spec(Condition::Exo),
        "fes" => repetition_spec(Condition::Fes),
        // the session `aanlab bench` times: subject 6, hybrid, calibration + 5 flexions + post-test
        "bench" => ElbowSessionSpec::for_study(0, 5, Condition::Hybrid, 5),
        "calibration" => {
            let mut spec = ElbowSessionSpec::for_study(0, 5, Condition::Hybrid, 0);
            spec.post_test = false;
            spec
        }
        _ => repetition_spec(Condition::Hybrid),
    };
    let session = ElbowSession::new(spec).expect("valid spec");
    let mut ticks = 0;
    for _ in 0..n {
        ticks += black_box(session.run(&mut NullElbowSink)).ticks;
    }
    println!("{name}: {n} runs, {ticks} ticks");
    true
}

fn main() {
    if callgrind_mode() {
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
