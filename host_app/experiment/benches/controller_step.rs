//! One controller step (posture, estimator, control law, allocation) on the host, and the whole
//! closed loop on the built-in rig (plant, three nodes, bus, session, controller) per simulated second.

#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Vector2, Vector3};
use pamrig_control::config::{ControllerConfig, ControllerKind};
use pamrig_control::controller::Controller;
use pamrig_control::model::NominalModel;
use pamrig_control::trajectory::Trajectory;
use pamrig_sim::PlantFile;

fn bench(c: &mut Criterion) {
    let plant = PlantFile::ideal_plant().unwrap();
    let config = ControllerConfig::paper().unwrap();
    for (name, kind) in [
        ("diarc", ControllerKind::Diarc),
        ("darc", ControllerKind::Darc),
    ] {
        let model = NominalModel::new(&plant.nominal);
        let kin = NominalModel::new(&plant.nominal).kinematics().clone();
        let mut controller = Controller::new(kind, &config, model, 5e5);
        let trajectory = Trajectory::paper_sine();
        let mut k = 0u64;
        c.bench_function(&format!("controller_step/{name}"), |b| {
            b.iter(|| {
                k += 1;
                let t = k as f64 * 0.002;
                let reference = trajectory.at(t);
                // Measurements near the reference, so every term is live.
                let theta = reference.theta + Vector2::new(1e-4, -2e-4);
                let x = kin.contractions(&theta);
                let p = Vector3::new(2.4e5, 2.5e5, 2.6e5);
                std::hint::black_box(controller.step(t, &x, &p, &reference))
            })
        });
    }
}

fn closed_loop(c: &mut Criterion) {
    use pamrig_experiment::runner::{RunSpec, run_builtin};
    let mut group = c.benchmark_group("closed_loop");
    group.sample_size(10);
    for (name, mode) in [
        ("pwm", pamrig_sim::params::ValveMode::Pwm),
        ("averaged", pamrig_sim::params::ValveMode::Averaged),
    ] {
        let mut plant = PlantFile::ideal_plant().unwrap();
        plant.truth.integration.valve_mode = mode;
        let spec = RunSpec {
            controller: ControllerKind::Diarc,
            config: ControllerConfig::paper().unwrap(),
            trajectory: Trajectory::paper_sine(),
            duration_s: 1.0,
            plant,
            nominal: None,
            sync_period_s: 0.002,
            max_missed: 10,
            trace_every: 0,
            settle: pamrig_experiment::stepper::Settle::fixed(0.0),
        };
        // One simulated second of the run (boot and start included).
        group.bench_function(format!("one_simulated_second/{name}"), |b| {
            b.iter(|| std::hint::black_box(run_builtin(&spec, |_| {}).unwrap().indexes))
        });
        if mode == pamrig_sim::params::ValveMode::Pwm {
            // The same with one ADC conversion per reading: what the nodes'
            // oversampling costs the simulation.
            group.bench_function(format!("one_simulated_second/{name}_one_conversion"), |b| {
                b.iter(|| {
                    let link = pamrig_session::BuiltinRig::new(&spec.plant, spec.sync_period_s);
                    link.handle()
                        .with_mut(|rig| rig.reconfigure_nodes(|c| c.adc_oversampling = 1));
                    let r = pamrig_experiment::runner::run_on(&spec, link.into(), None, |_| {});
                    std::hint::black_box(r.unwrap().indexes)
                })
            });
        }
    }
    // The default rig, every realistic effect on (PWM valves, as shipped).
    let spec = RunSpec {
        settle: pamrig_experiment::stepper::Settle::fixed(0.0),
        ..RunSpec::paper(
            ControllerKind::Diarc,
            Trajectory::paper_sine(),
            PlantFile::realistic_plant().unwrap(),
            1.0,
        )
        .unwrap()
    };
    group.bench_function("one_simulated_second/realistic", |b| {
        b.iter(|| std::hint::black_box(run_builtin(&spec, |_| {}).unwrap().indexes))
    });
    // The same with the error-controlled integration, next to the fixed
    // ROS2 it is measured against (docs/realistic-plant.md, "Speed").
    let mut adaptive = spec.clone();
    adaptive.plant.truth.integration.method = pamrig_sim::params::Method::Ros2Adaptive;
    group.bench_function("one_simulated_second/realistic_adaptive", |b| {
        b.iter(|| std::hint::black_box(run_builtin(&adaptive, |_| {}).unwrap().indexes))
    });
    group.finish();
}

criterion_group!(benches, bench, closed_loop);
criterion_main!(benches);
