//! The realistic valves and transducers: their plant-file sections are
//! checked key by key, switch their effect on only where present, and
//! leave every plant file without them behaving exactly as before.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

use pamrig_sim::params::IDEAL_PLANT_TOML;
use pamrig_sim::{Plant, PlantFile, ValveCommand};

fn realistic_text() -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("plants/realistic_io.toml");
    std::fs::read_to_string(path).unwrap()
}

fn realistic() -> PlantFile {
    PlantFile::from_toml(&realistic_text(), "realistic_io.toml").unwrap()
}

fn refusal(text: &str) -> String {
    PlantFile::from_toml(text, "test.toml")
        .unwrap_err()
        .to_string()
}

/// A fingerprint of a run: 0.6 s of the plant's own PWM carrier at three
/// duties, read every millisecond with 64 conversions and with one, every
/// state and reading's bits folded in (FNV-1a).
fn run_fingerprint(file: &PlantFile) -> u64 {
    let mut plant = Plant::new(file);
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut fold = |v: f64| {
        for b in v.to_bits().to_le_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for (i, duty) in [0.45, -0.3, 0.2].into_iter().enumerate() {
        plant.command(i, ValveCommand::Duty(duty));
    }
    for ms in 0..600 {
        if ms == 300 {
            for i in 0..3 {
                plant.command(
                    i,
                    ValveCommand::Switched {
                        fill: i != 1,
                        exhaust: i == 1,
                    },
                );
            }
        }
        for r in plant.read_sensors_oversampled([64; 3]) {
            fold(r.contraction_m);
            fold(r.pressure_pa_gauge);
        }
        for r in plant.read_sensors() {
            fold(r.contraction_m);
            fold(r.pressure_pa_gauge);
        }
        plant.advance(1e-3);
        let s = plant.state();
        for v in s.theta_rad.iter().chain(s.pressure_pa.iter()) {
            fold(*v);
        }
    }
    h
}

#[test]
fn the_default_plant_runs_to_the_bit_as_before_the_realistic_parts_existed() {
    // Taken from the code before the realistic valves and transducers,
    // whose oversampled readings drew every conversion: the reference path.
    let mut file = PlantFile::ideal_plant().unwrap();
    file.truth.sensors.oversampling = pamrig_sim::params::Oversampling::Conversions;
    assert_eq!(run_fingerprint(&file), 0x8f13_3e7c_612e_8c82);
    file.truth.integration.valve_mode = pamrig_sim::params::ValveMode::Averaged;
    assert_eq!(run_fingerprint(&file), 0x7beb_76f6_6d46_b35d);
}

#[test]
fn without_its_sections_the_realistic_file_is_the_ideal_plant() {
    let mut file = realistic();
    assert!(file.truth.valve_effects.is_some());
    assert!(file.truth.pressure_transducer.is_some());
    assert!(file.truth.length_transducer.is_some());
    file.truth.valve_effects = None;
    file.truth.pressure_transducer = None;
    file.truth.length_transducer = None;
    assert_eq!(file, PlantFile::ideal_plant().unwrap());
    // And the sections survive a round trip.
    let again = PlantFile::from_toml(&realistic().to_toml().unwrap(), "round trip").unwrap();
    assert_eq!(again, realistic());
    // The default plant serialises without them.
    assert!(
        !PlantFile::ideal_plant()
            .unwrap()
            .to_toml()
            .unwrap()
            .contains("valve_effects")
    );
}

#[test]
fn every_key_of_the_sections_is_refused_by_name_out_of_its_range() {
    let text = realistic_text();
    let cases = [
        (
            "on_delay_s = 1.9e-3",
            "on_delay_s = 0.0",
            "truth.valve_effects.on_delay_s",
        ),
        (
            "off_delay_s = 1.7e-3",
            "off_delay_s = -1.0",
            "truth.valve_effects.off_delay_s",
        ),
        (
            "reference_dp_pa = 6.0e5",
            "reference_dp_pa = 0.0",
            "truth.valve_effects.reference_dp_pa",
        ),
        (
            "on_delay_per_mpa = 0.4",
            "on_delay_per_mpa = 3.0",
            "truth.valve_effects.on_delay_per_mpa",
        ),
        (
            "off_delay_per_mpa = -0.25",
            "off_delay_per_mpa = -2.5",
            "truth.valve_effects.off_delay_per_mpa",
        ),
        (
            "delay_scatter = [-0.30, 0.10]",
            "delay_scatter = [0.1, 0.10]",
            "truth.valve_effects.delay_scatter[0]",
        ),
        (
            "delay_scatter = [-0.30, 0.10]",
            "delay_scatter = [-0.3, -0.1]",
            "truth.valve_effects.delay_scatter[1]",
        ),
        // The stroke would be negative, or longer than the off delay.
        (
            "min_pulse_s = 1.0e-3",
            "min_pulse_s = 1.0e-4",
            "truth.valve_effects.min_pulse_s",
        ),
        (
            "min_pulse_s = 1.0e-3",
            "min_pulse_s = 2.0e-3",
            "truth.valve_effects.min_pulse_s",
        ),
        (
            "seat_leakage_l_min = 0.01",
            "seat_leakage_l_min = -0.01",
            "truth.valve_effects.seat_leakage_l_min",
        ),
        (
            "subsonic_exponent = 0.6",
            "subsonic_exponent = 1.5",
            "truth.valve_effects.subsonic_exponent",
        ),
        (
            "full_scale_pa = 1.0e6",
            "full_scale_pa = 0.0",
            "truth.pressure_transducer.full_scale_pa",
        ),
        (
            "offset_fs = 0.003",
            "offset_fs = 0.2",
            "truth.pressure_transducer.offset_fs",
        ),
        (
            "gain_fs = 0.003",
            "gain_fs = -0.003",
            "truth.pressure_transducer.gain_fs",
        ),
        (
            "nonlinearity_fs = 0.0025",
            "nonlinearity_fs = 0.5",
            "truth.pressure_transducer.nonlinearity_fs",
        ),
        (
            "hysteresis_fs = 0.001",
            "hysteresis_fs = nan",
            "truth.pressure_transducer.hysteresis_fs",
        ),
        (
            "noise_pa = 300.0",
            "noise_pa = -300.0",
            "truth.pressure_transducer.noise_pa",
        ),
        (
            "bandwidth_hz = 117.0",
            "bandwidth_hz = 0.0",
            "truth.pressure_transducer.bandwidth_hz",
        ),
        (
            "conversion_interval_s = 2.0e-6",
            "conversion_interval_s = 0.0",
            "truth.pressure_transducer.conversion_interval_s",
        ),
        (
            "pickup_pa = 1000.0",
            "pickup_pa = inf",
            "truth.pressure_transducer.pickup_pa",
        ),
        (
            "pickup_decay_s = 3.0e-5",
            "pickup_decay_s = 0.0",
            "truth.pressure_transducer.pickup_decay_s",
        ),
        (
            "full_scale_m = 0.25",
            "full_scale_m = 0.0",
            "truth.length_transducer.full_scale_m",
        ),
        // The stroke no longer fits in the range.
        (
            "mount_m = 0.05",
            "mount_m = 0.15",
            "truth.length_transducer.mount_m",
        ),
        (
            "linearity_fs = 0.001",
            "linearity_fs = -0.001",
            "truth.length_transducer.linearity_fs",
        ),
    ];
    for (from, to, key) in cases {
        // Whole lines, so `noise_pa` is not `pressure_noise_pa`.
        let (from, to) = (format!("\n{from}"), format!("\n{to}"));
        assert_eq!(text.matches(&from).count(), 1, "{from}");
        let e = refusal(&text.replacen(&from, &to, 1));
        assert!(e.contains(key), "expected {key} in: {e}");
    }
}

#[test]
fn a_misspelled_or_missing_key_of_the_sections_is_refused_by_name() {
    let text = realistic_text();
    for (from, to, name) in [
        ("min_pulse_s = 1.0e-3", "min_pulse = 1.0e-3", "min_pulse"),
        (
            "\nnoise_pa = 300.0",
            "\nnoise_pa = 300.0\nnoise_hz = 1.0",
            "noise_hz",
        ),
        ("linearity_fs = 0.001", "linearty_fs = 0.001", "linearty_fs"),
    ] {
        let e = refusal(&text.replacen(from, to, 1));
        assert!(e.contains(name), "expected {name} in: {e}");
    }
    let e = refusal(&text.replacen("bandwidth_hz = 117.0", "", 1));
    assert!(e.contains("bandwidth_hz"), "{e}");
    let e = refusal(&format!(
        "{IDEAL_PLANT_TOML}\n[truth.valve_effects]\non_delay_s = 0.001\n"
    ));
    assert!(e.contains("off_delay_s"), "{e}");
}

#[test]
fn each_effect_draws_from_its_own_stream_and_leaves_the_others_alone() {
    let default = PlantFile::ideal_plant().unwrap();
    let run = |file: &PlantFile| {
        let mut plant = Plant::new(file);
        plant.lock_platform(true);
        let mut readings = Vec::new();
        for _ in 0..50 {
            readings.push(plant.read_sensors_oversampled([64; 3]));
            plant.advance(1e-3);
        }
        readings
    };
    let base = run(&default);
    // Draw-wire linearity only: the pressures read exactly as before.
    let mut length_only = default.clone();
    length_only.truth.length_transducer = realistic().truth.length_transducer;
    let got = run(&length_only);
    for (a, b) in base.iter().zip(&got) {
        for i in 0..3 {
            assert_eq!(a[i].pressure_pa_gauge, b[i].pressure_pa_gauge);
        }
    }
    assert!(
        base.iter()
            .zip(&got)
            .any(|(a, b)| a[0].contraction_m != b[0].contraction_m)
    );
    // Pressure class only: the lengths read exactly as before.
    let mut pressure_only = default.clone();
    pressure_only.truth.pressure_transducer = realistic().truth.pressure_transducer;
    let got = run(&pressure_only);
    for (a, b) in base.iter().zip(&got) {
        for i in 0..3 {
            assert_eq!(a[i].contraction_m, b[i].contraction_m);
        }
    }
    // The pressures read otherwise (a unit whose errors nearly cancel at
    // this pressure may read the same value now and then: the mean of 64
    // conversions lies on a lattice of q/64, some ten steps wide here).
    for i in 0..3 {
        let same = base
            .iter()
            .zip(&got)
            .filter(|(a, b)| a[i].pressure_pa_gauge == b[i].pressure_pa_gauge)
            .count();
        assert!(same <= 10, "muscle {i}: {same} of 50 readings unchanged");
    }
    // The same seed gives the same realistic run; another seed another one.
    let file = realistic();
    assert_eq!(run_fingerprint(&file), run_fingerprint(&file));
    let mut other = realistic();
    other.seed = 2;
    assert_ne!(run_fingerprint(&file), run_fingerprint(&other));
}

#[test]
fn the_realistic_valves_fill_a_blocked_muscle_at_other_times_than_the_ideal_ones() {
    // A 5 ms pulse into a blocked muscle at 2 bar: the realistic valve opens
    // later or earlier than the 2 ms the node assumes, and passes air while closed.
    let fill = |file: &PlantFile| {
        let mut plant = Plant::new(file);
        plant.lock_platform(true);
        let p0 = plant.state().pressure_pa[0];
        let mut opened_at = None;
        for k in 0..400 {
            let t = f64::from(k) * 1e-4;
            plant.command(
                0,
                ValveCommand::Switched {
                    fill: t < 5e-3,
                    exhaust: false,
                },
            );
            plant.step();
            if opened_at.is_none() && plant.valves_open(0).0 {
                opened_at = Some(t);
            }
        }
        (opened_at, plant.state().pressure_pa[0] - p0)
    };
    let (ideal_open, ideal_rise) = fill(&PlantFile::ideal_plant().unwrap());
    let (real_open, real_rise) = fill(&realistic());
    assert!(ideal_open.is_some() && real_open.is_some());
    assert!(ideal_rise > 0.0 && real_rise > 0.0);
    assert_ne!(ideal_open, real_open);
    assert!(
        (real_rise / ideal_rise - 1.0).abs() > 0.01,
        "{real_rise} vs {ideal_rise}"
    );
    // Closed valves: the ideal muscle holds its air, the real one leaks
    // through the fill seat from the 5 bar supply.
    let hold = |file: &PlantFile| {
        let mut plant = Plant::new(file);
        plant.lock_platform(true);
        let p0 = plant.state().pressure_pa[0];
        plant.advance(1.0);
        plant.state().pressure_pa[0] - p0
    };
    assert_eq!(hold(&PlantFile::ideal_plant().unwrap()), 0.0);
    let leak = hold(&realistic());
    // Supply in, atmosphere out: the fill seat sees 3 bar, the exhaust 2 bar;
    // about 10 Pa/s either way at 0.01 l/min into 0.8 l.
    assert!(leak.abs() > 0.1 && leak.abs() < 100.0, "{leak} Pa in 1 s");
}

/// Standard deviation of muscle 0's pressure reading of a still, closed
/// plant, over `reads` reads a millisecond apart with `n` conversions each.
fn reading_sigma(file: &PlantFile, n: u16, reads: usize) -> f64 {
    let mut plant = Plant::new(file);
    plant.lock_platform(true);
    let mut v = Vec::with_capacity(reads);
    for _ in 0..reads {
        v.push(plant.read_sensors_oversampled([n; 3])[0].pressure_pa_gauge);
        plant.advance(1e-3);
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

#[test]
fn with_the_realistic_transducers_64_conversions_gain_far_less_than_root_64() {
    let mut file = realistic();
    // Closed valves, so only the transducers move the reading; no leakage drift.
    file.truth.valve_effects = None;
    let reads = 20_000;
    let s1 = reading_sigma(&file, 1, reads);
    let s64 = reading_sigma(&file, 64, reads);
    let gain = s1 / s64;
    // The analytic gain: band-limited σ_b (AR(1) at 2 µs, 117 Hz) plus the
    // ADC's white σ_w and quantum q, which average as 1/N.
    let c = file.truth.pressure_transducer.as_ref().unwrap();
    let tau = 1.0 / (std::f64::consts::TAU * c.bandwidth_hz);
    let phi = (-c.conversion_interval_s / tau).exp();
    let factor = pamrig_sim::transducer_class::mean_variance_factor(phi, 64);
    let sb2 = c.noise_pa.powi(2);
    let white2 = file.truth.sensors.pressure_noise_pa.powi(2)
        + file.truth.sensors.pressure_quantum_pa.powi(2) / 12.0;
    let expected = ((sb2 + white2) / (sb2 * factor + white2 / 64.0)).sqrt();
    // Reads 1 ms apart are correlated (0.48): some 3 % statistical error.
    assert!(
        (gain / expected - 1.0).abs() < 0.08,
        "gain {gain} vs {expected}"
    );
    assert!(gain < 2.0, "gain {gain}");
    // The ideal transducers gain about √64.
    let ideal = PlantFile::ideal_plant().unwrap();
    let ideal_gain = reading_sigma(&ideal, 1, 4000) / reading_sigma(&ideal, 64, 4000);
    assert!(ideal_gain > 7.0, "ideal gain {ideal_gain}");
    println!("N = 64 gain: realistic {gain:.3} (analytic {expected:.3}), ideal {ideal_gain:.2}");
}

#[test]
fn in_the_plant_the_pickup_shows_in_the_burst_after_a_coil_edge_only() {
    let mut file = realistic();
    file.truth.sensors.pressure_noise_pa = 0.0;
    file.truth.sensors.pressure_quantum_pa = 0.0;
    let mut quiet = file.clone();
    if let Some(p) = quiet.truth.pressure_transducer.as_mut() {
        p.pickup_pa = 0.0;
    }
    // Muscle 0's reading minus the same plant's without pick-up, read each
    // step; the fill valve commanded open at 1 ms.
    let readings = |file: &PlantFile| {
        let mut plant = Plant::new(file);
        plant.lock_platform(true);
        let mut v = Vec::new();
        for k in 0..40 {
            plant.command(
                0,
                ValveCommand::Switched {
                    fill: k >= 10,
                    exhaust: false,
                },
            );
            v.push(plant.read_sensors_oversampled([64; 3])[0].pressure_pa_gauge);
            plant.step();
        }
        v
    };
    let (with, without) = (readings(&file), readings(&quiet));
    let diff: Vec<f64> = with.iter().zip(&without).map(|(a, b)| a - b).collect();
    // The edge happens in step 10 (at 1.0 ms); the read at 1.0 ms comes
    // before it, the one at 1.1 ms holds it in its last 100 µs.
    assert!(diff[..=10].iter().all(|d| *d == 0.0), "{:?}", &diff[..=10]);
    assert!(diff[11] > 50.0, "{}", diff[11]);
    assert!(diff[12] > 0.0 && diff[12] < diff[11]);
    assert!(
        diff[20..].iter().all(|d| d.abs() < 1e-6),
        "{:?}",
        &diff[20..]
    );
}

/// How long muscle 1's fill poppet takes to leave its seat after a command,
/// on the full realistic plant with its receiver set to `receiver_pa_gauge`,
/// integrated at 5 µs; and the pressure difference across it at the command.
fn fill_lift_delay_s(receiver_pa_gauge: f64) -> (f64, f64) {
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("plants/realistic.toml"),
    )
    .unwrap()
    .replace("step_s = 1.0e-4", "step_s = 5.0e-6");
    let file = PlantFile::from_toml(&text, "realistic.toml").unwrap();
    let mut plant = Plant::new(&file);
    let mut state = *plant.state();
    state.reservoir_pa = file.truth.air.atmosphere_pa + receiver_pa_gauge;
    plant.set_state(state);
    let dp_pa = plant.valve_supply_pa() - plant.valve_port_pa(0);
    let t0 = plant.time_s();
    plant.command(
        0,
        ValveCommand::Switched {
            fill: true,
            exhaust: false,
        },
    );
    while !plant.valves_open(0).0 {
        plant.step();
        assert!(plant.time_s() - t0 < 0.01, "the fill valve never opened");
    }
    (plant.time_s() - t0, dp_pa)
}

#[test]
fn the_fill_valves_dead_time_follows_the_receivers_actual_pressure_by_the_configured_slope() {
    // realistic.toml: on_delay_per_mpa = 0.4 at reference_dp_pa = 6 bar, so the
    // dead time scales by 1 + 0.4e-6 (Δp − 6e5) with the Δp across the valve.
    let (t_hi, dp_hi) = fill_lift_delay_s(6.0e5);
    let (t_lo, dp_lo) = fill_lift_delay_s(3.0e5);
    let factor = |dp: f64| 1.0 + 0.4e-6 * (dp - 6.0e5);
    let expected = factor(dp_lo) / factor(dp_hi);
    assert!((dp_hi - dp_lo - 3.0e5).abs() < 1.0, "{dp_hi} {dp_lo}");
    assert!(
        (t_lo / t_hi - expected).abs() < 0.02,
        "delays {t_lo} s and {t_hi} s: ratio {} against {expected}",
        t_lo / t_hi
    );
}

#[test]
fn the_bus_timing_section_is_refused_by_name_when_misspelled_or_out_of_range() {
    let base = format!(
        "{IDEAL_PLANT_TOML}\n[truth.bus_timing]\nbit_rate_bps = 1.0e6\narbitration = true\nsync_jitter = \"measured\"\n"
    );
    let ok = PlantFile::from_toml(&base, "test.toml").unwrap();
    assert!(ok.truth.bus_timing.is_some());
    let quantiles = base.replace(
        "\"measured\"",
        "\"quantiles\"\nsync_jitter_us = [20.0, 60.0, 300.0, 900.0]",
    );
    assert!(PlantFile::from_toml(&quantiles, "test.toml").is_ok());
    for (from, to, name) in [
        ("bit_rate_bps = 1.0e6", "bit_rate = 1.0e6", "bit_rate"),
        (
            "bit_rate_bps = 1.0e6",
            "bit_rate_bps = 2.0e6",
            "truth.bus_timing.bit_rate_bps",
        ),
        (
            "bit_rate_bps = 1.0e6",
            "bit_rate_bps = 0.0",
            "truth.bus_timing.bit_rate_bps",
        ),
        ("arbitration = true", "arbitraton = true", "arbitraton"),
        (
            "\"measured\"",
            "\"measureed\"",
            "truth.bus_timing.sync_jitter",
        ),
        (
            "\"measured\"",
            "\"quantiles\"",
            "truth.bus_timing.sync_jitter_us",
        ),
        (
            "\"measured\"",
            "\"measured\"\nsync_jitter_us = [1.0, 2.0, 3.0, 4.0]",
            "truth.bus_timing.sync_jitter_us",
        ),
    ] {
        let e = refusal(&base.replacen(from, to, 1));
        assert!(e.contains(name), "expected {name} in: {e}");
    }
    // Quantiles must not decrease.
    let e = refusal(&quantiles.replace("300.0, 900.0", "30.0, 900.0"));
    assert!(e.contains("truth.bus_timing.sync_jitter_us[2]"), "{e}");
}

#[test]
fn the_realistic_plant_times_its_bus_at_1_mbit_s_with_the_measured_release_error() {
    let file = PlantFile::realistic_plant().unwrap();
    let b = file.truth.bus_timing.unwrap();
    assert_eq!(b.bit_rate_bps, 1.0e6);
    assert!(b.arbitration);
    assert_eq!(b.sync_jitter, "measured");
}
