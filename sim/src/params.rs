//! Plant files: the truth plant, the nominal model and the fault schedule, in TOML.
//!
//! One file holds both parameter sets: `[truth]` is what the simulated rig
//! is made of, `[nominal]` what the controller is told. Unknown keys are
//! refused by the parser and every value is checked against its physical
//! range, with the full key named in the error.

use serde::{Deserialize, Serialize};

use crate::checked::{self, Checker, FileError};
use crate::faults::FaultSpec;
use crate::mech_params::{
    ForceTableSpec, HysteresisSpec, LuGreSpec, MechSections, SupplySpec, TubingSpec,
};

mod io;
pub use io::{BusTimingSpec, LengthTransducer, PressureTransducer, ValveEffects};

/// The ideal plant file, shipped as `sim/plants/ideal.toml`: the truth in
/// the controller's own model family (the tests' plant).
pub const IDEAL_PLANT_TOML: &str = include_str!("../plants/ideal.toml");

/// The realistic plant file, shipped as `sim/plants/realistic.toml`: every
/// effect of a real rig outside the controller's model on (the rig `pamrig`
/// runs when no plant file is given).
pub const REALISTIC_PLANT_TOML: &str = include_str!("../plants/realistic.toml");

/// A whole plant file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantFile {
    /// Seed of every random source of the plant (noise, disturbance, faults).
    pub seed: u64,
    /// The simulated rig.
    pub truth: TruthPlant,
    /// The model given to the controller.
    pub nominal: Model,
    /// Scheduled faults.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<FaultSpec>,
}

/// The physical description shared by the truth plant and the nominal model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    /// Moving platform.
    pub platform: Platform,
    /// Attachment geometry.
    pub geometry: Geometry,
    /// Muscle force and volume model.
    pub muscle: Muscle,
    /// Muscle friction model.
    pub friction: Friction,
    /// Fill and exhaust valves.
    pub valve: Valve,
    /// Air and supply.
    pub air: Air,
}

/// The simulated rig: the shared description plus what no model knows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TruthPlant {
    /// Moving platform.
    pub platform: Platform,
    /// Attachment geometry.
    pub geometry: Geometry,
    /// Muscle force and volume model.
    pub muscle: Muscle,
    /// Muscle friction.
    pub friction: Friction,
    /// Fill and exhaust valves.
    pub valve: Valve,
    /// Air and supply.
    pub air: Air,
    /// Per-muscle deviations from the force and flow models.
    pub errors: ModelErrors,
    /// Disturbance torques on the platform.
    pub disturbance: Disturbance,
    /// Transducers.
    pub sensors: Sensors,
    /// State at t = 0.
    pub initial: Initial,
    /// Integrator settings.
    pub integration: Integration,
    // Mechanical and air-volume effects (crate::mech_params): a section
    // present switches its effect on; absent, the plant is as without it.
    /// Tabulated static force law with per-muscle scatter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub muscle_force: Option<ForceTableSpec>,
    /// Force/pressure hysteresis of the muscles.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hysteresis: Option<HysteresisSpec>,
    /// LuGre friction in the muscles and the joint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lugre: Option<LuGreSpec>,
    /// Regulator and receiver feeding the fill valves.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub supply: Option<SupplySpec>,
    /// Tubes between the valves and the chambers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tubing: Option<TubingSpec>,
    // Realistic valves and transducers (`params/io.rs`): a section present
    // switches its effect on; absent, the ideal parts above.
    /// Valve delays scattered and Δp-dependent, short pulses, seat leakage, ISO 6358-3 exponent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub valve_effects: Option<ValveEffects>,
    /// Pressure transducers of an accuracy class, band-limited noise, switching pick-up.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pressure_transducer: Option<PressureTransducer>,
    /// Draw-wire length transducers' linearity error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_transducer: Option<LengthTransducer>,
    /// Frame times on the built-in rig's bus and the host's SYNC release error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bus_timing: Option<BusTimingSpec>,
}

/// Platform mass properties.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Platform {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Height of the centre of mass above the joint, m.
    pub com_height_m: f64,
    /// Principal moments of inertia about the joint (body x, y, z), kg·m².
    pub inertia_kg_m2: [f64; 3],
}

/// Where the muscles attach.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Radius of the base attachment circle, m.
    pub base_radius_m: f64,
    /// Radius of the platform attachment circle, m.
    pub platform_radius_m: f64,
    /// Angular positions of muscles 1–3 about the vertical, degrees.
    pub angles_deg: [f64; 3],
    /// Height of the joint centre (and platform plane) above the base plane, m.
    pub joint_height_m: f64,
    /// Contraction of every muscle at θ = 0, m.
    pub bias_contraction_m: f64,
    /// Tilt at which the joint meets its mechanical stop, degrees.
    pub tilt_limit_deg: f64,
    /// Gravitational acceleration, m/s².
    pub gravity_m_s2: f64,
}

/// Muscle static force and volume, as cubic polynomials of the contraction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Muscle {
    /// Rest length L0, m.
    pub rest_length_m: f64,
    /// Largest contraction the muscle reaches, m.
    pub max_contraction_m: f64,
    /// Effective area A(x) = c0 + c1 x + c2 x² + c3 x³, m².
    pub area_m2: [f64; 4],
    /// Residual force F_r(x), N.
    pub residual_force_n: [f64; 4],
    /// Chamber volume V(x), m³.
    pub volume_m3: [f64; 4],
    /// Volume of tubing and fittings, m³.
    pub dead_volume_m3: f64,
}

/// Friction and hysteresis of a muscle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// Pressure-independent Coulomb part, N.
    pub coulomb_n: f64,
    /// Pressure-proportional Coulomb part, N/Pa.
    pub coulomb_per_pa: f64,
    /// Viscous coefficient, N·s/m.
    pub viscous_n_s_m: f64,
    /// Velocity scale of the tanh that smooths the Coulomb sign, m/s.
    pub stribeck_m_s: f64,
}

/// A 3/2 fast switching valve (the same for fill and exhaust).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Valve {
    /// ISO 6358 sonic conductance C, m³/(s·Pa).
    pub sonic_conductance_m3_s_pa: f64,
    /// ISO 6358 critical pressure ratio b.
    pub critical_ratio: f64,
    /// Delay from command to open, s.
    pub on_delay_s: f64,
    /// Delay from command to closed, s.
    pub off_delay_s: f64,
    /// PWM carrier period, s.
    pub pwm_period_s: f64,
}

/// Air properties, atmosphere and supply.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Air {
    /// Polytropic index n of the chamber process.
    pub polytropic_index: f64,
    /// Specific gas constant R, J/(kg·K).
    pub gas_constant_j_kg_k: f64,
    /// Air temperature T, K.
    pub temperature_k: f64,
    /// Atmospheric pressure, Pa (absolute).
    pub atmosphere_pa: f64,
    /// Supply pressure, Pa gauge.
    pub supply_pa_gauge: f64,
}

/// Per-muscle deviations of the truth from the models.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelErrors {
    /// Gain on the static force A(x) p + F_r(x).
    pub force_gain: [f64; 3],
    /// Extra area ΔA(x) (cubic coefficients), m².
    pub area_m2: [[f64; 4]; 3],
    /// Extra residual force ΔF_r(x) (cubic coefficients), N.
    pub residual_force_n: [[f64; 4]; 3],
    /// Gain on both valves' sonic conductance.
    pub flow_gain: [f64; 3],
}

/// Disturbance torques: a constant plus band-limited noise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    /// Constant torque about x and y, N·m.
    pub constant_n_m: [f64; 2],
    /// RMS of the band-limited part about x and y, N·m.
    pub band_rms_n_m: [f64; 2],
    /// Frequency band of the band-limited part, Hz.
    pub band_hz: [f64; 2],
}

/// Transducers: quantisation and white noise (standard deviation).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensors {
    /// Length transducer resolution, m.
    pub length_quantum_m: f64,
    /// Length transducer noise, m.
    pub length_noise_m: f64,
    /// Pressure transducer resolution, Pa.
    pub pressure_quantum_pa: f64,
    /// Pressure transducer noise, Pa.
    pub pressure_noise_pa: f64,
    /// How the mean of an oversampled reading's conversions is drawn
    /// (`oversampling = "distribution" | "conversions"`, default
    /// `"distribution"`; see [`crate::oversampling`]).
    #[serde(default, skip_serializing_if = "Oversampling::is_default")]
    pub oversampling: Oversampling,
}

/// How the mean of N oversampled conversions is drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Oversampling {
    /// From the mean's distribution, a few draws per reading.
    #[default]
    Distribution,
    /// Conversion by conversion, a noise deviate each (the reference).
    Conversions,
}

impl Oversampling {
    /// Whether this is the default (left out when a plant file is written).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// Initial state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    /// Pressure of every muscle, Pa gauge.
    pub pressure_pa_gauge: f64,
    /// Posture (θx, θy), degrees.
    pub theta_deg: [f64; 2],
}

/// How valves are simulated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ValveMode {
    /// Each valve opens and closes, with its switching delays.
    Pwm,
    /// The flow is the duty-weighted mean over a PWM period.
    Averaged,
}

/// The integration method of the truth plant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Classical fourth-order Runge–Kutta, four state derivatives a step.
    #[default]
    Rk4,
    /// Second-order Rosenbrock W-method (ROS2) with the friction's damping
    /// as its Jacobian: two state derivatives a step, and stable where the
    /// friction is stiff.
    Ros2,
    /// ROS2 with error control: between two input changes (node ticks,
    /// valve edges, disturbance windows, frame arrivals) it takes steps of
    /// whole multiples of `step_s`, as long as the embedded first-order
    /// solution's error allows, up to `max_step_s`. Where an input changes
    /// inside a step (a poppet in travel) it takes `step_s` as `"ros2"` does.
    #[serde(rename = "ros2_adaptive")]
    Ros2Adaptive,
}

/// Integrator settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Integration {
    /// Fixed step, s.
    pub step_s: f64,
    /// Integration method (default `"rk4"`).
    #[serde(default)]
    pub method: Method,
    /// Valve simulation.
    pub valve_mode: ValveMode,
    /// With `"ros2_adaptive"`: the relative error a step may make, against
    /// each state's magnitude or its reference scale, whichever is larger
    /// (default 1e-2).
    #[serde(
        default = "default_tolerance",
        skip_serializing_if = "is_default_tolerance"
    )]
    pub tolerance: f64,
    /// With `"ros2_adaptive"`: the longest step, s, rounded down to whole
    /// `step_s` (default 2 ms).
    #[serde(
        default = "default_max_step_s",
        skip_serializing_if = "is_default_max_step_s"
    )]
    pub max_step_s: f64,
}

fn default_tolerance() -> f64 {
    1e-2
}

fn default_max_step_s() -> f64 {
    2e-3
}

// Written out only where they differ from the defaults, so the plant files
// written before these keys existed (and their content hashes) stay as they were.
#[allow(clippy::trivially_copy_pass_by_ref, clippy::float_cmp)]
fn is_default_tolerance(v: &f64) -> bool {
    *v == default_tolerance()
}

#[allow(clippy::trivially_copy_pass_by_ref, clippy::float_cmp)]
fn is_default_max_step_s(v: &f64) -> bool {
    *v == default_max_step_s()
}

impl Integration {
    /// The longest adaptive step in whole fixed steps (at least one).
    pub fn max_steps(&self) -> u64 {
        ((self.max_step_s / self.step_s + 1e-9).floor() as u64).max(1)
    }
}

impl TruthPlant {
    /// The mechanical and air-volume effect sections, present or not.
    pub fn mech_sections(&self) -> MechSections<'_> {
        MechSections {
            muscle_force: self.muscle_force.as_ref(),
            hysteresis: self.hysteresis.as_ref(),
            lugre: self.lugre.as_ref(),
            supply: self.supply.as_ref(),
            tubing: self.tubing.as_ref(),
            step_s: self.integration.step_s,
        }
    }

    /// The shared description of the truth plant.
    pub fn model(&self) -> Model {
        Model {
            platform: self.platform.clone(),
            geometry: self.geometry.clone(),
            muscle: self.muscle.clone(),
            friction: self.friction.clone(),
            valve: self.valve.clone(),
            air: self.air.clone(),
        }
    }
}

/// The plant's own checks, on the shared checker.
impl Checker<'_> {
    fn model(&mut self, prefix: &str, m: &Model) {
        let k = |s: &str| format!("{prefix}.{s}");
        let p = &m.platform;
        self.positive(&k("platform.mass_kg"), p.mass_kg, 1000.0);
        self.range(
            &k("platform.com_height_m"),
            p.com_height_m,
            -1.0,
            1.0,
            false,
        );
        for (i, v) in p.inertia_kg_m2.iter().enumerate() {
            self.positive(&k(&format!("platform.inertia_kg_m2[{i}]")), *v, 100.0);
        }
        let g = &m.geometry;
        self.positive(&k("geometry.base_radius_m"), g.base_radius_m, 5.0);
        self.positive(&k("geometry.platform_radius_m"), g.platform_radius_m, 5.0);
        self.finite(&k("geometry.angles_deg"), &g.angles_deg);
        let [a, b, c] = g.angles_deg;
        let apart =
            |x: f64, y: f64| ((x - y).rem_euclid(360.0)).min((y - x).rem_euclid(360.0)) > 10.0;
        if !(apart(a, b) && apart(b, c) && apart(a, c)) {
            self.fail(
                k("geometry.angles_deg"),
                format!("{:?}", g.angles_deg),
                "muscles must be at least 10 degrees apart",
            );
        }
        self.positive(&k("geometry.joint_height_m"), g.joint_height_m, 10.0);
        self.range(
            &k("geometry.bias_contraction_m"),
            g.bias_contraction_m,
            0.0,
            m.muscle.max_contraction_m,
            false,
        );
        self.positive(&k("geometry.tilt_limit_deg"), g.tilt_limit_deg, 45.0);
        self.non_negative(&k("geometry.gravity_m_s2"), g.gravity_m_s2, 30.0);
        let mu = &m.muscle;
        self.positive(&k("muscle.rest_length_m"), mu.rest_length_m, 10.0);
        self.positive(
            &k("muscle.max_contraction_m"),
            mu.max_contraction_m,
            0.5 * mu.rest_length_m,
        );
        self.finite(&k("muscle.area_m2"), &mu.area_m2);
        self.finite(&k("muscle.residual_force_n"), &mu.residual_force_n);
        self.finite(&k("muscle.volume_m3"), &mu.volume_m3);
        self.non_negative(&k("muscle.dead_volume_m3"), mu.dead_volume_m3, 0.1);
        for step in 0..=20 {
            let x = mu.max_contraction_m * f64::from(step) / 20.0;
            let v = crate::muscle::poly(&mu.volume_m3, x) + mu.dead_volume_m3;
            if v.is_nan() || v <= 0.0 {
                self.fail(
                    k("muscle.volume_m3"),
                    format!("{:?}", mu.volume_m3),
                    format!("volume must stay positive over the stroke (V({x:.3}) = {v:e})"),
                );
                break;
            }
        }
        let f = &m.friction;
        self.non_negative(&k("friction.coulomb_n"), f.coulomb_n, 1e4);
        self.non_negative(&k("friction.coulomb_per_pa"), f.coulomb_per_pa, 1e-2);
        self.non_negative(&k("friction.viscous_n_s_m"), f.viscous_n_s_m, 1e5);
        self.positive(&k("friction.stribeck_m_s"), f.stribeck_m_s, 1.0);
        let v = &m.valve;
        self.positive(
            &k("valve.sonic_conductance_m3_s_pa"),
            v.sonic_conductance_m3_s_pa,
            1e-6,
        );
        self.positive(&k("valve.critical_ratio"), v.critical_ratio, 0.999);
        self.non_negative(&k("valve.on_delay_s"), v.on_delay_s, 0.1);
        self.non_negative(&k("valve.off_delay_s"), v.off_delay_s, 0.1);
        self.positive(&k("valve.pwm_period_s"), v.pwm_period_s, 1.0);
        let air = &m.air;
        self.range(
            &k("air.polytropic_index"),
            air.polytropic_index,
            1.0,
            1.4,
            false,
        );
        self.positive(&k("air.gas_constant_j_kg_k"), air.gas_constant_j_kg_k, 1e4);
        self.range(
            &k("air.temperature_k"),
            air.temperature_k,
            200.0,
            400.0,
            false,
        );
        self.range(
            &k("air.atmosphere_pa"),
            air.atmosphere_pa,
            5e4,
            1.5e5,
            false,
        );
        self.positive(&k("air.supply_pa_gauge"), air.supply_pa_gauge, 1.0e6);
    }

    fn truth(&mut self, t: &TruthPlant) {
        self.model("truth", &t.model());
        let e = &t.errors;
        for i in 0..3 {
            self.range(
                &format!("truth.errors.force_gain[{i}]"),
                e.force_gain[i],
                0.5,
                1.5,
                false,
            );
            self.range(
                &format!("truth.errors.flow_gain[{i}]"),
                e.flow_gain[i],
                0.5,
                1.5,
                false,
            );
            self.finite(&format!("truth.errors.area_m2[{i}]"), &e.area_m2[i]);
            self.finite(
                &format!("truth.errors.residual_force_n[{i}]"),
                &e.residual_force_n[i],
            );
        }
        let d = &t.disturbance;
        self.finite("truth.disturbance.constant_n_m", &d.constant_n_m);
        for i in 0..2 {
            self.non_negative(
                &format!("truth.disturbance.band_rms_n_m[{i}]"),
                d.band_rms_n_m[i],
                1e3,
            );
        }
        self.positive("truth.disturbance.band_hz[0]", d.band_hz[0], 1e3);
        self.range(
            "truth.disturbance.band_hz[1]",
            d.band_hz[1],
            d.band_hz[0],
            1e3,
            false,
        );
        let s = &t.sensors;
        self.non_negative("truth.sensors.length_quantum_m", s.length_quantum_m, 1e-2);
        self.non_negative("truth.sensors.length_noise_m", s.length_noise_m, 1e-2);
        self.non_negative(
            "truth.sensors.pressure_quantum_pa",
            s.pressure_quantum_pa,
            1e4,
        );
        self.non_negative("truth.sensors.pressure_noise_pa", s.pressure_noise_pa, 1e4);
        self.range(
            "truth.initial.pressure_pa_gauge",
            t.initial.pressure_pa_gauge,
            0.0,
            t.air.supply_pa_gauge,
            false,
        );
        for i in 0..2 {
            self.range(
                &format!("truth.initial.theta_deg[{i}]"),
                t.initial.theta_deg[i],
                -t.geometry.tilt_limit_deg,
                t.geometry.tilt_limit_deg,
                false,
            );
        }
        self.positive("truth.integration.step_s", t.integration.step_s, 1e-3);
        self.positive("truth.integration.tolerance", t.integration.tolerance, 0.1);
        self.range(
            "truth.integration.max_step_s",
            t.integration.max_step_s,
            t.integration.step_s,
            0.1,
            false,
        );
        t.mech_sections().check(self);
        if t.integration.method == Method::Rk4 && (t.lugre.is_some() || t.tubing.is_some()) {
            self.fail(
                "truth.integration.method",
                "rk4",
                "the LuGre bristles and the tubes are stiff: [truth.lugre] and [truth.tubing] need \"ros2\" or \"ros2_adaptive\"",
            );
        }
        self.io_effects(t);
    }
}

impl Model {
    /// Checks every value against its physical range as a plant file's
    /// `[nominal]` is checked, naming keys under `prefix` (e.g. `model` gives
    /// `model.platform.mass_kg`); `path` names the file in the error.
    pub fn check(&self, prefix: &str, path: &str) -> Result<(), FileError> {
        let mut checker = Checker::new(path);
        self.check_into(prefix, &mut checker);
        checker.finish()
    }

    /// The same checks on a checker of the caller's (a file that embeds a
    /// model, as nominal-model files do).
    pub fn check_into(&self, prefix: &str, checker: &mut Checker<'_>) {
        checker.model(prefix, self);
    }
}

impl PlantFile {
    /// Parses and checks a plant file; `path` names it in errors.
    pub fn from_toml(text: &str, path: &str) -> Result<Self, FileError> {
        checked::parse(text, path, Self::check_into)
    }

    /// Checks every value against its physical range as [`PlantFile::from_toml`]
    /// does; `path` names the file (or where the plant came from) in the error.
    pub fn check(&self, path: &str) -> Result<(), FileError> {
        let mut checker = Checker::new(path);
        self.check_into(&mut checker);
        checker.finish()
    }

    fn check_into(&self, checker: &mut Checker<'_>) {
        checker.model("nominal", &self.nominal);
        checker.truth(&self.truth);
        for (i, fault) in self.faults.iter().enumerate() {
            if let Err((key, value, rule)) = fault.check() {
                checker.fail(format!("faults[{i}].{key}"), value, rule);
            }
        }
    }

    /// Reads and checks a plant file from disk.
    pub fn load(path: &std::path::Path) -> Result<Self, FileError> {
        let (text, shown) = checked::read(path)?;
        Self::from_toml(&text, &shown)
    }

    /// The ideal plant ([`IDEAL_PLANT_TOML`]).
    pub fn ideal_plant() -> Result<Self, FileError> {
        Self::from_toml(IDEAL_PLANT_TOML, "sim/plants/ideal.toml")
    }

    /// The realistic plant ([`REALISTIC_PLANT_TOML`]), `pamrig`'s default rig.
    pub fn realistic_plant() -> Result<Self, FileError> {
        Self::from_toml(REALISTIC_PLANT_TOML, "sim/plants/realistic.toml")
    }

    /// Serialises the file back to TOML.
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }
}
