//! A node's configuration: its model of the chamber and valves, gains, limits and timing.

use pamrig_protocol::NodeId;

use crate::pwm::PwmConfig;
use crate::watchdog::WatchdogConfig;

/// ADC conversions averaged into one reading of each transducer, per control tick.
///
/// The pressure loop (52)–(61) turns the transducers' noise straight into
/// its duty command: with one conversion per tick the command chatters
/// (c_u about 0.6 on the default plant's 15 s sine, against 0.09 with
/// noise-free transducers). Like the STM32G4's hardware oversampler (ratios
/// 2..=256), the ADC takes this many conversions of each transducer in a
/// burst at the start of every tick and the firmware uses their mean. Each
/// conversion is quantised after its own noise; where that noise spans a
/// quantum or more (the rig's pressure transducer) the mean of N
/// conversions has 1/√N of one conversion's noise and a finer effective
/// quantum, where it spans less (the length transducer, a third of a
/// quantum) the mean keeps a small error that depends on the value. The
/// firmware divides the oversampler's sum by N (on the STM32G4 a result
/// above 16 bits takes a right shift of log2(N) − 4 first, which drops
/// less than 1/16 of a quantum). Averaging a burst adds no lag to the loop
/// worth the name, unlike a low-pass filter on the reading, which makes
/// the pressure loop ring below 30 rad/s.
///
/// 64 is the default: on the default plant it takes c_u of the duty
/// command from (0.59, 0.56, 0.38) to (0.13, 0.12, 0.08) and leaves the
/// tracking errors as they were (docs/experiments.md has the table for 1
/// to 256).
/// Beyond 64 it approaches the floor the noise-free transducers leave (256
/// conversions: 0.10, 0.09, 0.07, for four times the conversions). 64
/// conversions of two channels take 128 µs of the 1 ms tick at 1 µs per
/// conversion. The logic takes any value from 1; the STM32G4 wants a power
/// of two.
pub const ADC_OVERSAMPLING: u16 = 64;

/// What the valves do once the watchdog has tripped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SafeState {
    /// Both valves closed: the muscle keeps its air.
    Hold,
    /// Exhaust open: the muscle goes slack.
    Vent,
}

/// The node's nominal model of its chamber and valves (SI units, Pa absolute
/// unless named gauge).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChamberModel {
    /// Chamber volume V(x) = c0 + c1 x + c2 x² + c3 x³, m³.
    pub volume_m3: [f32; 4],
    /// Tubing volume, m³.
    pub dead_volume_m3: f32,
    /// Polytropic index n.
    pub polytropic_index: f32,
    /// Gas constant R, J/(kg·K).
    pub gas_constant_j_kg_k: f32,
    /// Air temperature T, K.
    pub temperature_k: f32,
    /// Atmospheric pressure, Pa.
    pub atmosphere_pa: f32,
    /// Supply pressure, Pa gauge.
    pub supply_pa_gauge: f32,
    /// ISO 6358 sonic conductance of each valve, m³/(s·Pa).
    pub sonic_conductance_m3_s_pa: f32,
    /// ISO 6358 critical pressure ratio.
    pub critical_ratio: f32,
}

impl Default for ChamberModel {
    /// The MAS-40 muscle with MHE2 valves on a 0.5 MPa supply.
    fn default() -> Self {
        Self {
            volume_m3: [7.536e-4, 1.031e-2, -2.979e-2, 1.434e-2],
            dead_volume_m3: 3.0e-5,
            polytropic_index: 1.2,
            gas_constant_j_kg_k: 287.0,
            temperature_k: 293.0,
            atmosphere_pa: 101_300.0,
            supply_pa_gauge: 500_000.0,
            sonic_conductance_m3_s_pa: 3.7e-9,
            critical_ratio: 0.4,
        }
    }
}

/// Gains of the pressure loop, the paper's (52)–(57) with its Sec. V values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopGains {
    /// K3 of (52), 1/s.
    pub k3_per_s: f32,
    /// K3s of (57), Pa/s (the paper's 20 000 is in Pa/s: it is divided by f̂_p like the other terms).
    pub k3s_pa_s: f32,
    /// ε3 of (57), Pa.
    pub eps3_pa: f32,
    /// Rate γ of the fast adaptation d̂c2 (55), 1/s (the paper's γ_d3).
    pub gamma_dc2_per_s: f32,
    /// Bound of |d̂c2|, Pa/s.
    pub dc2_max_pa_s: f32,
}

impl Default for LoopGains {
    fn default() -> Self {
        Self {
            k3_per_s: 5.0,
            k3s_pa_s: 20_000.0,
            eps3_pa: 2_000.0,
            gamma_dc2_per_s: 5.0,
            dc2_max_pa_s: 200_000.0,
        }
    }
}

/// Settings of the actuator estimator (32)–(37).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// Corner frequency χ of the filter H_f(s) = χ/(s + χ), rad/s.
    pub filter_rad_s: f32,
    /// Forgetting factor α of (37), 1/s.
    pub forgetting_per_s: f32,
    /// Normalisation ν of (36)–(37).
    pub normalization: f32,
    /// Initial adaptation rate Γ(0) (diagonal), in the estimator's scaled units.
    pub gamma0: [f32; 3],
    /// Bound ρ_M of the covariance: Γ is updated only while trace Γ ≤ ρ_M.
    pub gamma_max: f32,
    /// Lower bounds of β̂_p = (flow-gain factor, compressibility factor, d_p0 in 10⁴ Pa/s).
    pub beta_min: [f32; 3],
    /// Upper bounds of β̂_p.
    pub beta_max: [f32; 3],
    /// Initial β̂_p.
    pub beta0: [f32; 3],
    /// Rate limit of (11) on ‖dβ̂/dt‖, 1/s.
    pub beta_rate_max: f32,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            filter_rad_s: 30.0,
            forgetting_per_s: 0.2,
            normalization: 1.0,
            gamma0: [1e-8, 1e-8, 1e-8],
            gamma_max: 1e-7,
            beta_min: [0.5, 0.5, -5.0],
            beta_max: [1.5, 1.5, 5.0],
            beta0: [1.0, 1.0, 0.0],
            beta_rate_max: 1.0,
        }
    }
}

/// Limits the node enforces whatever it is told.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Highest chamber pressure, Pa gauge (0.6 MPa, the muscle's rating).
    pub max_pressure_pa_gauge: f32,
    /// The exhaust stays forced open until the pressure is this far below the limit, Pa.
    pub overpressure_hysteresis_pa: f32,
    /// Valid range of the pressure transducer, Pa gauge.
    pub pressure_sensor_pa: (f32, f32),
    /// Valid range of the length transducer, m of contraction.
    pub length_sensor_m: (f32, f32),
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_pressure_pa_gauge: pamrig_protocol::MAX_SETPOINT_PA,
            overpressure_hysteresis_pa: 10_000.0,
            pressure_sensor_pa: (-50_000.0, 1_000_000.0),
            length_sensor_m: (-0.01, 0.25),
        }
    }
}

/// Calibration of the transducers: a reading r becomes span · (r − zero).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TransducerCalibration {
    /// The pressure transducer's reading at 0 Pa gauge, Pa.
    pub pressure_zero_pa: f32,
    /// The pressure transducer's span factor.
    pub pressure_span: f32,
    /// The length transducer's reading at rest length, m.
    pub length_zero_m: f32,
    /// The length transducer's span factor.
    pub length_span: f32,
}

impl Default for TransducerCalibration {
    /// The identity: readings are used as they come.
    fn default() -> Self {
        Self {
            pressure_zero_pa: 0.0,
            pressure_span: 1.0,
            length_zero_m: 0.0,
            length_span: 1.0,
        }
    }
}

impl TransducerCalibration {
    /// A calibrated pressure, Pa gauge.
    pub fn pressure_pa(&self, reading_pa: f32) -> f32 {
        self.pressure_span * (reading_pa - self.pressure_zero_pa)
    }

    /// A calibrated contraction, m.
    pub fn contraction_m(&self, reading_m: f32) -> f32 {
        self.length_span * (reading_m - self.length_zero_m)
    }
}

/// Everything a node needs to know.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NodeConfig {
    /// Its node id (1..=3 on the rig).
    pub node_id: NodeId,
    /// Period of the pressure loop, µs (default 1 ms).
    pub control_period_us: u32,
    /// ADC conversions averaged into each transducer reading per tick
    /// (default [`ADC_OVERSAMPLING`]); the [`hal`](crate::hal) sensors return
    /// the mean of this many conversions.
    pub adc_oversampling: u16,
    /// Heartbeat period, µs (default 100 ms).
    pub heartbeat_period_us: u32,
    /// Corner frequency of the length differentiator that estimates ẋ, rad/s.
    pub velocity_filter_rad_s: f32,
    /// What a tripped watchdog leaves the valves in.
    pub safe_state: SafeState,
    /// The pressure loop computes the duty once per PWM period, at its last
    /// tick, from the pressure and p_d averaged over the period (a comb
    /// filter with nulls at the PWM frequency and its harmonics), instead of
    /// at every tick from the last reading. Only the last tick's duty of a
    /// period reaches the valves either way.
    pub duty_per_period: bool,
    /// Valve PWM.
    pub pwm: PwmConfig,
    /// SYNC and setpoint supervision.
    pub watchdog: WatchdogConfig,
    /// Chamber and valve model.
    pub chamber: ChamberModel,
    /// Pressure-loop gains.
    pub gains: LoopGains,
    /// Actuator estimator.
    pub estimator: EstimatorConfig,
    /// Enforced limits.
    pub limits: Limits,
    /// Transducer calibration (identity by default).
    pub transducers: TransducerCalibration,
}

impl NodeConfig {
    /// The default configuration of node `node_id`.
    pub fn new(node_id: NodeId) -> Self {
        Self {
            node_id,
            control_period_us: 1_000,
            adc_oversampling: ADC_OVERSAMPLING,
            heartbeat_period_us: 100_000,
            velocity_filter_rad_s: 2.0 * core::f32::consts::PI * 20.0,
            safe_state: SafeState::Hold,
            duty_per_period: false,
            pwm: PwmConfig::default(),
            watchdog: WatchdogConfig::default(),
            chamber: ChamberModel::default(),
            gains: LoopGains::default(),
            estimator: EstimatorConfig::default(),
            limits: Limits::default(),
            transducers: TransducerCalibration::default(),
        }
    }
}

impl ChamberModel {
    /// Chamber volume V(x), m³ (x the contraction, m).
    pub fn volume_m3(&self, x_m: f32) -> f32 {
        let c = &self.volume_m3;
        ((c[3] * x_m + c[2]) * x_m + c[1]) * x_m + c[0] + self.dead_volume_m3
    }

    /// dV/dx, m².
    pub fn volume_slope_m2(&self, x_m: f32) -> f32 {
        let c = &self.volume_m3;
        (3.0 * c[3] * x_m + 2.0 * c[2]) * x_m + c[1]
    }

    /// f_p(x) of (7): pressure rate per unit mass flow, n R T / V(x), Pa/kg.
    pub fn f_p(&self, x_m: f32) -> f32 {
        self.polytropic_index * self.gas_constant_j_kg_k * self.temperature_k / self.volume_m3(x_m)
    }

    /// g_p(x, ẋ, p) of (7): pressure rate from the volume change, −n p V'(x) ẋ / V(x), Pa/s.
    pub fn g_p(&self, x_m: f32, x_dot_m_s: f32, p_gauge_pa: f32) -> f32 {
        let p = p_gauge_pa + self.atmosphere_pa;
        -self.polytropic_index * p * self.volume_slope_m2(x_m) * x_dot_m_s / self.volume_m3(x_m)
    }
}
