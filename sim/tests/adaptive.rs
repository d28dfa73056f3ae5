//! The error-controlled ROS2 (`"ros2_adaptive"`) against the fixed-step
//! ROS2 it must agree with: an open-loop run of the realistic plant under
//! switching valves, a tighter tolerance, determinism (the energy of a
//! frictionless swing is in `physics.rs`).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nalgebra::{Vector2, Vector3};
use pamrig_sim::params::{Method, PlantFile};
use pamrig_sim::{Plant, ValveCommand};

/// Posture (deg) and chamber gauge pressures (kPa) of an open-loop run.
struct Trace {
    theta_deg: Vec<Vector2<f64>>,
    pressure_kpa: Vec<Vector3<f64>>,
    steps: u64,
    fixed_steps: u64,
    state_bits: Vec<u64>,
}

/// `seconds` of the plant driven open loop: each muscle's valves switched
/// on a 20 ms PWM whose duty follows a slow sine (fill while positive,
/// exhaust while negative), the edges on the 0.1 ms grid; sampled every
/// millisecond. The plant advances from edge to edge, as the rig drives it.
fn open_loop(file: &PlantFile, seconds: f64) -> Trace {
    let mut plant = Plant::new(file);
    let step_s = file.truth.integration.step_s;
    let per_ms = (1e-3 / step_s).round() as u64;
    let period = 20 * per_ms;
    let total = (seconds / step_s).round() as u64;
    let mut trace = Trace {
        theta_deg: Vec::new(),
        pressure_kpa: Vec::new(),
        steps: 0,
        fixed_steps: 0,
        state_bits: Vec::new(),
    };
    let atm = file.truth.air.atmosphere_pa;
    let mut n = 0;
    while n < total {
        let in_period = n % period;
        let k = n / period;
        // The commands of this grid step.
        for i in 0..3 {
            let phase = i as f64 * 2.1;
            let duty = 0.6 * (0.9 * (k as f64) * 0.02 * std::f64::consts::TAU + phase).sin();
            let width = (duty.abs() * period as f64).round() as u64;
            let on = in_period < width;
            plant.command(
                i,
                ValveCommand::Switched {
                    fill: on && duty > 0.0,
                    exhaust: on && duty < 0.0,
                },
            );
        }
        if n % per_ms == 0 {
            let s = plant.state();
            trace.theta_deg.push(s.theta_rad.map(f64::to_degrees));
            trace
                .pressure_kpa
                .push(s.pressure_pa.map(|p| (p - atm) / 1e3));
        }
        // The next grid step where a command may change or a sample is due.
        let mut next = n + 1;
        while next < total && next % per_ms != 0 {
            next += 1;
        }
        plant.advance_steps(next - n);
        n = next;
    }
    trace.steps = plant.integration_steps();
    trace.fixed_steps = n;
    let v = plant.state();
    trace.state_bits = [
        v.theta_rad[0],
        v.theta_rad[1],
        v.theta_dot_rad_s[0],
        v.theta_dot_rad_s[1],
        v.pressure_pa[0],
        v.pressure_pa[1],
        v.pressure_pa[2],
        v.air_mass_kg[0],
        v.bristle_m[0],
        v.tube_mass_kg[0],
        v.reservoir_pa,
    ]
    .map(f64::to_bits)
    .to_vec();
    trace
}

fn with_method(method: Method) -> PlantFile {
    let mut file = PlantFile::realistic_plant().unwrap();
    file.truth.integration.method = method;
    file
}

/// Largest difference of two traces: posture (deg), pressure (kPa).
fn worst(a: &Trace, b: &Trace) -> (f64, f64) {
    assert_eq!(a.theta_deg.len(), b.theta_deg.len());
    let theta = a
        .theta_deg
        .iter()
        .zip(&b.theta_deg)
        .map(|(x, y)| (x - y).amax())
        .fold(0.0, f64::max);
    let pressure = a
        .pressure_kpa
        .iter()
        .zip(&b.pressure_kpa)
        .map(|(x, y)| (x - y).amax())
        .fold(0.0, f64::max);
    (theta, pressure)
}

#[test]
fn the_adaptive_trajectory_stays_near_the_fixed_step_reference() {
    // Edges every millisecond at the most (the samples), as under the nodes' 1 kHz ticks.
    let seconds = 3.0;
    let reference = open_loop(&with_method(Method::Ros2), seconds);
    let adaptive = open_loop(&with_method(Method::Ros2Adaptive), seconds);
    let (theta, pressure) = worst(&adaptive, &reference);
    let swing = reference
        .theta_deg
        .iter()
        .map(|t| t.amax())
        .fold(0.0, f64::max);
    eprintln!(
        "adaptive vs fixed ROS2 over {seconds} s: worst |Δθ| {theta:.2e} deg (swing {swing:.2} deg), \
         worst |Δp| {pressure:.3} kPa; steps {} vs {}",
        adaptive.steps, reference.steps
    );
    assert!(swing > 0.5, "the platform should move ({swing} deg)");
    // The stated tolerance: 0.01° of posture and 1 kPa of pressure.
    assert!(theta < 0.01, "posture differs by {theta} deg");
    assert!(pressure < 1.0, "pressure differs by {pressure} kPa");
    // And it must take fewer steps, or it buys nothing.
    assert!(
        adaptive.steps * 2 < reference.steps,
        "{} adaptive steps against {} fixed",
        adaptive.steps,
        reference.steps
    );
    assert_eq!(adaptive.fixed_steps, reference.fixed_steps);
}

#[test]
fn a_tighter_tolerance_comes_closer_to_the_reference() {
    let seconds = 1.0;
    let reference = open_loop(&with_method(Method::Ros2), seconds);
    let mut loose = with_method(Method::Ros2Adaptive);
    loose.truth.integration.tolerance = 3e-2;
    let mut tight = loose.clone();
    tight.truth.integration.tolerance = 1e-4;
    let loose = open_loop(&loose, seconds);
    let tight = open_loop(&tight, seconds);
    let (l_theta, l_p) = worst(&loose, &reference);
    let (t_theta, t_p) = worst(&tight, &reference);
    eprintln!(
        "tolerance 3e-2: {l_theta:.2e} deg, {l_p:.3} kPa, {} steps; \
         1e-4: {t_theta:.2e} deg, {t_p:.3} kPa, {} steps",
        loose.steps, tight.steps
    );
    assert!(
        t_p < l_p,
        "pressure error {t_p} kPa at 1e-4 against {l_p} at 3e-2"
    );
    assert!(tight.steps > loose.steps);
}

#[test]
fn the_adaptive_run_repeats_to_the_bit() {
    let file = with_method(Method::Ros2Adaptive);
    let a = open_loop(&file, 0.5);
    let b = open_loop(&file, 0.5);
    assert_eq!(a.state_bits, b.state_bits);
    assert_eq!(a.steps, b.steps);
}

#[test]
fn advance_steps_is_repeated_steps_for_the_fixed_methods() {
    let file = with_method(Method::Ros2);
    let mut one = Plant::new(&file);
    let mut many = Plant::new(&file);
    for p in [&mut one, &mut many] {
        p.command(
            0,
            ValveCommand::Switched {
                fill: true,
                exhaust: false,
            },
        );
    }
    for _ in 0..250 {
        one.step();
    }
    many.advance_steps(250);
    assert_eq!(one.state(), many.state());
    assert_eq!(many.integration_steps(), 250);
}
