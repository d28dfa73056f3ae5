//! The plant obeys the physics it claims: Lagrangian structure, energy,
//! equilibrium, air mass, kinematics, ISO 6358 filling, sensors, determinism.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nalgebra::{Vector2, Vector3};
use pamrig_sim::params::{Disturbance, Method, PlantFile, Sensors};
use pamrig_sim::valve::{RHO_ANR_KG_M3, T_ANR_K};
use pamrig_sim::{Plant, ValveCommand};
use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

fn default_file() -> PlantFile {
    PlantFile::ideal_plant().unwrap()
}

fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
}

/// The default truth without disturbance, noise or friction, integrated by
/// RK4 at 50 µs: these tests check the equations' own conservation laws, to
/// the fourth-order method's accuracy (ROS2 has its own tests below).
fn ideal_file() -> PlantFile {
    let mut f = default_file();
    f.truth.integration.method = Method::Rk4;
    f.truth.integration.step_s = 5e-5;
    f.truth.disturbance = Disturbance {
        constant_n_m: [0.0; 2],
        band_rms_n_m: [0.0; 2],
        band_hz: [0.1, 2.0],
    };
    f.truth.sensors = Sensors {
        length_quantum_m: 0.0,
        length_noise_m: 0.0,
        pressure_quantum_pa: 0.0,
        pressure_noise_pa: 0.0,
        oversampling: Default::default(),
    };
    f.truth.friction.coulomb_n = 0.0;
    f.truth.friction.coulomb_per_pa = 0.0;
    f.truth.friction.viscous_n_s_m = 0.0;
    f
}

fn tilted(plant: &mut Plant, theta_deg: [f64; 2], gauge_pa: f64) {
    let mut s = *plant.state();
    s.theta_rad = Vector2::new(theta_deg[0].to_radians(), theta_deg[1].to_radians());
    let x = plant.kinematics().contractions(&s.theta_rad);
    let rt = plant.air().gas_constant_j_kg_k * plant.air().temperature_k;
    let p = gauge_pa + plant.air().atmosphere_pa;
    s.pressure_pa = Vector3::repeat(p);
    s.air_mass_kg = Vector3::from_fn(|i, _| p * plant.muscles()[i].volume_m3(x[i]) / rt);
    plant.set_state(s);
}

#[test]
fn m_dot_minus_2c_is_skew_symmetric_at_random_states() {
    let plant = Plant::new(&default_file());
    let body = plant.body();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..1000 {
        let theta = Vector2::new(uniform(&mut rng, -0.4, 0.4), uniform(&mut rng, -0.4, 0.4));
        let rate = Vector2::new(uniform(&mut rng, -3.0, 3.0), uniform(&mut rng, -3.0, 3.0));
        let n = body.mass_matrix_rate(&theta, &rate) - 2.0 * body.coriolis(&theta, &rate);
        assert!(
            (n + n.transpose()).norm() < 1e-12,
            "N + Nᵀ = {}",
            n + n.transpose()
        );
        // And M is symmetric positive definite.
        let m = body.mass_matrix(&theta);
        assert!((m - m.transpose()).norm() < 1e-15);
        assert!(m.symmetric_eigenvalues().min() > 0.0);
    }
}

/// Mechanical energy with the closed chambers' stored energy: T + V_g + Σ Φ_i,
/// Φ_i(x) = −∫ F_i dx along the adiabat of chamber i from its state at `x0`.
struct EnergyMeter {
    x0: Vector3<f64>,
    p0: Vector3<f64>,
}

impl EnergyMeter {
    fn new(plant: &Plant) -> Self {
        Self {
            x0: plant.kinematics().contractions(&plant.state().theta_rad),
            p0: plant.state().pressure_pa,
        }
    }

    fn energy(&self, plant: &Plant) -> f64 {
        let s = plant.state();
        let body = plant.body();
        let x = plant.kinematics().contractions(&s.theta_rad);
        let air = plant.air();
        let mut stored = 0.0;
        for i in 0..3 {
            let m = &plant.muscles()[i];
            let v0 = m.volume_m3(self.x0[i]);
            let force = |xi: f64| {
                let p = self.p0[i] * (v0 / m.volume_m3(xi)).powf(air.polytropic_index);
                m.static_force_n(xi, p - air.atmosphere_pa).max(0.0)
            };
            // Simpson's rule from x0 to x.
            let n = 200;
            let h = (x[i] - self.x0[i]) / n as f64;
            let mut sum = force(self.x0[i]) + force(x[i]);
            for k in 1..n {
                sum += force(self.x0[i] + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
            }
            stored -= sum * h / 3.0;
        }
        body.kinetic_energy(&s.theta_rad, &s.theta_dot_rad_s)
            + body.potential_energy(&s.theta_rad)
            + stored
    }
}

#[test]
fn energy_is_conserved_without_friction_with_valves_closed() {
    let (worst, peak_kinetic) = energy_drift(Method::Rk4, 5e-5);
    eprintln!("energy drift {worst:e} J, peak kinetic {peak_kinetic} J");
    assert!(
        peak_kinetic > 0.1,
        "the platform should swing (peak T = {peak_kinetic} J)"
    );
    assert!(
        worst < 1e-6 * peak_kinetic.max(1.0) + 1e-7,
        "energy drift {worst} J, peak T {peak_kinetic} J"
    );
}

/// Largest energy drift over 2 s of a frictionless swing, and the peak
/// kinetic energy, with `method` at `step_s`.
fn energy_drift(method: Method, step_s: f64) -> (f64, f64) {
    let mut file = ideal_file();
    file.truth.integration.method = method;
    file.truth.integration.step_s = step_s;
    energy_drift_of(&file).0
}

/// [`energy_drift`] of a plant file, and the integration steps it took.
fn energy_drift_of(file: &PlantFile) -> ((f64, f64), u64) {
    let mut plant = Plant::new(file);
    tilted(&mut plant, [3.0, -2.0], 2.5e5);
    let meter = EnergyMeter::new(&plant);
    let e0 = meter.energy(&plant);
    let (mut worst, mut peak): (f64, f64) = (0.0, 0.0);
    for _ in 0..200 {
        plant.advance(0.01);
        let s = plant.state();
        peak = peak.max(
            plant
                .body()
                .kinetic_energy(&s.theta_rad, &s.theta_dot_rad_s),
        );
        worst = worst.max((meter.energy(&plant) - e0).abs());
    }
    ((worst, peak), plant.integration_steps())
}

/// The energy test of the fixed step for `"ros2_adaptive"`: its drift
/// shrinks with the tolerance, and at 3e-4 it keeps the fixed ROS2's bound
/// at 0.1 ms. At the default 1e-2 it does not (0.39 J of 6.4 J peak over
/// 2 s, against 5e-4 J fixed): the local error control lets Heun's energy
/// growth of an undamped oscillation run over 1 ms steps, which is why the
/// shipped plant files stay on `"ros2"` (docs/sim.md, integration).
#[test]
fn adaptive_ros2_keeps_the_energy_drift_bound_at_a_tight_tolerance() {
    let adaptive = |tolerance: f64| {
        let mut file = ideal_file();
        file.truth.integration.method = Method::Ros2Adaptive;
        file.truth.integration.step_s = 1e-4;
        file.truth.integration.tolerance = tolerance;
        energy_drift_of(&file)
    };
    let ((loose, peak), loose_steps) = adaptive(default_file().truth.integration.tolerance);
    let ((middle, _), middle_steps) = adaptive(1e-3);
    let ((tight, _), tight_steps) = adaptive(3e-4);
    eprintln!(
        "adaptive ROS2 energy drift over 2 s: {loose:e} J at the default tolerance \
         ({loose_steps} steps), {middle:e} J at 1e-3 ({middle_steps}), {tight:e} J at 3e-4 \
         ({tight_steps}); peak T {peak} J"
    );
    assert!(peak > 0.1, "the platform should swing (peak T = {peak} J)");
    assert!(tight < middle && middle < loose, "{tight} {middle} {loose}");
    // The fixed ROS2's bound at 0.1 ms.
    assert!(tight < 2e-4 * peak, "drift {tight} J at tolerance 3e-4");
    // 2 s is 20 000 fixed steps; a looser tolerance takes fewer.
    assert!(loose_steps < middle_steps && middle_steps < tight_steps);
    assert!(tight_steps <= 20_000);
}

/// Over 1 s with the valves closed, from a tilt at 200 kPa: how far the
/// muscles moved (m) and the relative change of each chamber's p Vⁿ; the air
/// masses must not change at all.
fn polytrope_drift(file: &PlantFile) -> (f64, [f64; 3]) {
    let mut plant = Plant::new(file);
    tilted(&mut plant, [4.0, 3.0], 2.0e5);
    let m0 = plant.state().air_mass_kg;
    let n = plant.air().polytropic_index;
    let pv_n = |plant: &Plant| {
        let x = plant.kinematics().contractions(&plant.state().theta_rad);
        Vector3::from_fn(|i, _| {
            plant.state().pressure_pa[i] * plant.muscles()[i].volume_m3(x[i]).powf(n)
        })
    };
    let (k0, x0) = (
        pv_n(&plant),
        plant.kinematics().contractions(&plant.state().theta_rad),
    );
    plant.advance(1.0);
    let (k1, x1) = (
        pv_n(&plant),
        plant.kinematics().contractions(&plant.state().theta_rad),
    );
    assert_eq!(plant.state().air_mass_kg, m0);
    (
        (x1 - x0).norm(),
        [0, 1, 2].map(|i| ((k1[i] - k0[i]) / k0[i]).abs()),
    )
}

#[test]
fn ros2_keeps_air_mass_and_the_polytrope_with_friction() {
    let mut file = ideal_file();
    file.truth.friction = default_file().truth.friction;
    file.truth.integration = default_file().truth.integration;
    assert_eq!(file.truth.integration.method, Method::Ros2);
    let (_, drift) = polytrope_drift(&file);
    for (i, d) in drift.iter().enumerate() {
        eprintln!("ROS2 p V^n drift of muscle {i}: {d:e}");
        assert!(*d < 1e-6, "p V^n of muscle {i} changed by {d:e}");
    }
}

#[test]
fn energy_decays_with_friction() {
    let mut file = ideal_file();
    file.truth.friction = default_file().truth.friction;
    let mut plant = Plant::new(&file);
    tilted(&mut plant, [3.0, -2.0], 2.5e5);
    let meter = EnergyMeter::new(&plant);
    let e0 = meter.energy(&plant);
    let mut last = e0;
    for _ in 0..100 {
        plant.advance(0.01);
        let e = meter.energy(&plant);
        assert!(e <= last + 1e-6, "energy rose from {last} to {e}");
        last = e;
    }
    let s = plant.state();
    let kinetic = plant
        .body()
        .kinetic_energy(&s.theta_rad, &s.theta_dot_rad_s);
    eprintln!("with friction: E {e0} → {last} J, kinetic left {kinetic} J");
    assert!(e0 - last > 0.1, "friction removed only {} J", e0 - last);
    assert!(
        kinetic < 1e-3,
        "the platform should have come to rest, T = {kinetic} J"
    );
}

#[test]
fn theta_zero_is_an_equilibrium_with_equal_forces_and_no_gravity_offset() {
    let mut file = ideal_file();
    file.truth.errors.force_gain = [1.0; 3];
    file.truth.errors.area_m2 = [[0.0; 4]; 3];
    file.truth.errors.residual_force_n = [[0.0; 4]; 3];
    let mut plant = Plant::new(&file);
    tilted(&mut plant, [0.0, 0.0], 3.0e5);
    assert_eq!(plant.body().gravity(&Vector2::zeros()), Vector2::zeros());
    let out = plant.outputs();
    assert!(
        (out.tension_n[0] - out.tension_n[1]).abs() < 1e-9
            && (out.tension_n[1] - out.tension_n[2]).abs() < 1e-9
    );
    assert!(out.tension_n[0] > 100.0);
    plant.advance(1.0);
    assert!(
        plant.state().theta_rad.norm() < 1e-12,
        "drifted to {}",
        plant.state().theta_rad
    );
}

#[test]
fn closed_valves_keep_air_mass_and_the_polytrope() {
    let (moved, drift) = polytrope_drift(&ideal_file());
    assert!(moved > 1e-4, "the muscles should have moved");
    for (i, d) in drift.iter().enumerate() {
        assert!(*d < 1e-9, "p V^n of muscle {i} changed by {d:e}");
    }
}

#[test]
fn forward_kinematics_inverts_the_length_map() {
    let plant = Plant::new(&default_file());
    let k = plant.kinematics();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..2000 {
        let theta = Vector2::new(uniform(&mut rng, -0.2, 0.2), uniform(&mut rng, -0.2, 0.2));
        let x = k.contractions(&theta);
        let back = k.forward(&x, &Vector2::zeros()).unwrap();
        assert!((back - theta).norm() < 1e-10, "{theta} → {back}");
    }
    assert!(
        k.forward(&Vector3::new(f64::NAN, 0.0, 0.0), &Vector2::zeros())
            .is_err()
    );
    assert!(
        k.forward(&Vector3::new(0.5, -0.4, 0.3), &Vector2::zeros())
            .is_err()
    );
}

#[test]
fn fill_time_of_a_blocked_muscle_matches_the_iso_6358_closed_form() {
    let mut plant = Plant::new(&ideal_file());
    tilted(&mut plant, [0.0, 0.0], 0.0);
    plant.lock_platform(true);
    plant.command(
        0,
        ValveCommand::Switched {
            fill: true,
            exhaust: false,
        },
    );
    let file = ideal_file();
    let t = &file.truth;
    let air = &t.air;
    let ps = air.supply_pa_gauge + air.atmosphere_pa;
    let b = t.valve.critical_ratio;
    let x = plant.kinematics().contractions(&Vector2::zeros())[0];
    let v = plant.muscles()[0].volume_m3(x);
    let c = t.valve.sonic_conductance_m3_s_pa * t.errors.flow_gain[0];
    // Choked: ṗ = n R T C ρ0 p_s √(T0/T) / V = a, constant. Subsonic: with
    // u = (p/p_s − b)/(1 − b), du/dt = a √(1 − u²) / (p_s (1 − b)).
    let a = air.polytropic_index
        * air.gas_constant_j_kg_k
        * air.temperature_k
        * c
        * RHO_ANR_KG_M3
        * ps
        * (T_ANR_K / air.temperature_k).sqrt()
        / v;
    let target = 0.9 * ps;
    let u = (target / ps - b) / (1.0 - b);
    let expected =
        t.valve.on_delay_s + (b * ps - air.atmosphere_pa) / a + ps * (1.0 - b) * u.asin() / a;
    let mut filled_at = None;
    while plant.time_s() < 5.0 {
        plant.step();
        if plant.state().pressure_pa[0] >= target {
            filled_at = Some(plant.time_s());
            break;
        }
    }
    let got = filled_at.expect("never filled");
    assert!(
        (got - expected).abs() < 2.0 * plant.step_s() + 1e-3 * expected,
        "filled in {got} s, closed form {expected} s"
    );
    // The other muscles stayed closed.
    assert_eq!(plant.state().pressure_pa[1], air.atmosphere_pa);
}

#[test]
fn quantisation_and_noise_show_in_the_samples() {
    let file = default_file();
    let q_len = file.truth.sensors.length_quantum_m;
    let q_p = file.truth.sensors.pressure_quantum_pa;
    let mut plant = Plant::new(&file);
    let mut distinct = std::collections::BTreeSet::new();
    for _ in 0..200 {
        for r in plant.read_sensors() {
            let kx = r.contraction_m / q_len;
            let kp = r.pressure_pa_gauge / q_p;
            assert!(
                (kx - kx.round()).abs() < 1e-6,
                "{} is not a multiple of {q_len}",
                r.contraction_m
            );
            assert!(
                (kp - kp.round()).abs() < 1e-9,
                "{} is not a multiple of {q_p}",
                r.pressure_pa_gauge
            );
            distinct.insert(kp.round() as i64);
        }
    }
    assert!(
        distinct.len() > 2,
        "noise should spread the pressure readings over several steps"
    );
}

fn scripted_run(seed: u64) -> (Vec<[u64; 10]>, Vec<[u64; 6]>) {
    let mut file = default_file();
    file.seed = seed;
    let mut plant = Plant::new(&file);
    let mut states = Vec::new();
    let mut readings = Vec::new();
    for k in 0..250 {
        let t = f64::from(k) * 0.002;
        for i in 0..3 {
            plant.command(i, ValveCommand::Duty((t * 3.0 + i as f64).sin() * 0.6));
        }
        plant.advance(0.002);
        let s = plant.state();
        let v = [
            s.theta_rad.x,
            s.theta_rad.y,
            s.theta_dot_rad_s.x,
            s.theta_dot_rad_s.y,
            s.pressure_pa[0],
            s.pressure_pa[1],
            s.pressure_pa[2],
            s.air_mass_kg[0],
            s.air_mass_kg[1],
            s.air_mass_kg[2],
        ];
        states.push(v.map(f64::to_bits));
        let r = plant.read_sensors();
        readings.push(
            [
                r[0].contraction_m,
                r[1].contraction_m,
                r[2].contraction_m,
                r[0].pressure_pa_gauge,
                r[1].pressure_pa_gauge,
                r[2].pressure_pa_gauge,
            ]
            .map(f64::to_bits),
        );
    }
    (states, readings)
}

#[test]
fn the_same_seed_gives_the_same_run_bit_for_bit() {
    let a = scripted_run(42);
    assert_eq!(a, scripted_run(42));
    let other = scripted_run(43);
    assert_ne!(a.1, other.1, "another seed should give other sensor noise");
}
