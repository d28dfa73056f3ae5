//! What a reference may ask of the rig: postures inside the joint's stop,
//! and pressure rates the valves can deliver.
//!
//! Checked before anything moves (`pamrig run`, the GUI's Start, the
//! calibration's plan), from the controller's nominal model only:
//!
//! - **Tilt.** Every posture of the reference stays within the geometry's
//!   `tilt_limit_deg` less [`TRACKING_MARGIN_DEG`], the room left for the
//!   tracking error (the largest e_M measured on the shipped plants is about
//!   0.65°, uncalibrated).
//! - **Rate.** Along the reference, each muscle's static pressure p_s(θ_d(t))
//!   (the allocation (43) with the posture held: gravity and the residual
//!   forces only) changes at ṗ_s. A valve fully open fills a chamber at
//!   ṗ_fill = n R T ṁ(p_supply → p) / V(x) and vents it at
//!   ṗ_vent = n R T ṁ(p → p_atm) / V(x), ṁ the ISO 6358 flow of the
//!   nominal valve. The reference may use at most [`VALVE_SHARE`] of that
//!   rate, so the other half is left to the feedback. ṗ_s scales as 1/T for
//!   a sine of period T (and 1/duration for a step), so the shortest period
//!   follows from the worst sample: T_min = T · max(ṗ_s / ṗ_valve) / share.
//!
//! Not counted: the inertia and friction parts of the torque (small at the
//! rig's speeds, and friction comes from the same pressures), the volume's
//! own change, and the valves' switching delays.

use nalgebra::{Matrix3, Vector2, Vector3};
use pamrig_sim::params::{Air, Model, Valve};
use pamrig_sim::valve::Iso6358;

use crate::config::Allocation;
use crate::model::NominalModel;
use crate::trajectory::Trajectory;

/// Room left between the reference and the joint's stop for the tracking error, degrees.
pub const TRACKING_MARGIN_DEG: f64 = 1.0;

/// Share of a fully open valve's pressure rate the reference may use.
pub const VALVE_SHARE: f64 = 0.5;

/// Where the reference is checked, sampled this often, s.
const SAMPLE_S: f64 = 1e-3;

/// Why a reference is refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WorkspaceError {
    /// A posture beyond the joint's stop less the tracking margin.
    #[error(
        "the reference reaches {reach_deg:.2}° about {axis}, beyond the workspace's \
         ±{allowed_deg:.1}°: tilt_limit_deg = {limit_deg}° (from the {file}) less \
         {margin_deg}° for the tracking error"
    )]
    Tilt {
        /// `x` or `y`.
        axis: char,
        /// The reference's largest |θ| about that axis, degrees.
        reach_deg: f64,
        /// limit − margin, degrees.
        allowed_deg: f64,
        /// The geometry's stop, degrees.
        limit_deg: f64,
        /// The margin, degrees.
        margin_deg: f64,
        /// Which file the limit comes from.
        file: String,
    },
    /// Pressure rates beyond what the valves deliver.
    #[error(
        "the reference is too fast for the valves: muscle {muscle} would need \
         {need_kpa_s:.0} kPa/s to {direction} at {pressure_kpa:.0} kPa, where a fully \
         open valve gives {valve_kpa_s:.0} kPa/s and the reference may use {share_pct:.0} % \
         of it; at these amplitudes the {what} must be at least {min_s:.1} s \
         (got {got_s} s; valve and volumes from the {file})"
    )]
    TooFast {
        /// Muscle 1–3.
        muscle: usize,
        /// Fastest rate the static pressure asks for, kPa/s.
        need_kpa_s: f64,
        /// `fill` or `vent`.
        direction: &'static str,
        /// Pressure where it is asked for, kPa gauge.
        pressure_kpa: f64,
        /// A fully open valve's rate there, kPa/s.
        valve_kpa_s: f64,
        /// [`VALVE_SHARE`] in percent.
        share_pct: f64,
        /// `period` or `duration`.
        what: &'static str,
        /// The shortest period or duration, s.
        min_s: f64,
        /// The reference's, s.
        got_s: f64,
        /// Which file the valve comes from.
        file: String,
    },
}

/// The rig as the controller knows it, for checking references.
#[derive(Clone, Debug)]
pub struct Workspace {
    model: NominalModel,
    valve: Valve,
    air: Air,
    allocation: Allocation,
    tilt_limit_deg: f64,
    source: String,
}

/// A reference the supply cannot hold.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "the supply of {:.0} kPa cannot hold this reference: muscle {muscle} needs {:.0} kPa to hold \
     its postures where the allocation may give {:.0} kPa (the supply less \
     allocation.supply_margin_pa); expect large errors",
    supply_pa * 1e-3,
    need_pa * 1e-3,
    limit_pa * 1e-3
)]
pub struct SupplyShortfall {
    /// Muscle 1–3.
    pub muscle: usize,
    /// The static pressure it needs, Pa gauge.
    pub need_pa: f64,
    /// What the allocation may give, Pa gauge.
    pub limit_pa: f64,
    /// The supply, Pa gauge.
    pub supply_pa: f64,
}

/// The worst sample of a reference: the largest share of the valve's rate it asks for.
struct Worst {
    ratio: f64,
    muscle: usize,
    need_pa_s: f64,
    valve_pa_s: f64,
    pressure_pa: f64,
    filling: bool,
}

impl Workspace {
    /// From the nominal model and its description (`params`: the plant
    /// file's `[nominal]` or a nominal file's model), named `source` in errors.
    pub fn new(model: NominalModel, params: &Model, allocation: &Allocation, source: &str) -> Self {
        Self {
            model,
            valve: params.valve.clone(),
            air: params.air.clone(),
            allocation: allocation.clone(),
            tilt_limit_deg: params.geometry.tilt_limit_deg,
            source: source.to_owned(),
        }
    }

    /// The largest |θ| a reference may reach about either axis, degrees.
    pub fn allowed_tilt_deg(&self) -> f64 {
        (self.tilt_limit_deg - TRACKING_MARGIN_DEG).max(0.0)
    }

    /// Checks `trajectory` (already [`Trajectory::validate`]d): its
    /// postures, then its pressure rates.
    pub fn check(&self, trajectory: &Trajectory) -> Result<(), WorkspaceError> {
        let (t0, t1) = span_s(trajectory);
        let n = ((t1 - t0) / SAMPLE_S).ceil().clamp(1.0, 2.0e6) as usize;
        let times = (0..=n).map(|k| t0 + (t1 - t0) * k as f64 / n as f64);
        let postures: Vec<Vector2<f64>> = times.map(|t| trajectory.at(t).theta).collect();
        self.check_tilt(&postures)?;
        let Some((what, got_s)) = time_scale(trajectory) else {
            return Ok(());
        };
        let dt = (t1 - t0) / n as f64;
        let Some(worst) = self.worst_rate(&postures, dt) else {
            return Ok(());
        };
        if worst.ratio <= VALVE_SHARE {
            return Ok(());
        }
        Err(WorkspaceError::TooFast {
            muscle: worst.muscle + 1,
            need_kpa_s: worst.need_pa_s * 1e-3,
            direction: if worst.filling { "fill" } else { "vent" },
            pressure_kpa: worst.pressure_pa * 1e-3,
            valve_kpa_s: worst.valve_pa_s * 1e-3,
            share_pct: VALVE_SHARE * 100.0,
            what,
            min_s: got_s * worst.ratio / VALVE_SHARE,
            got_s,
            file: self.source.clone(),
        })
    }

    fn check_tilt(&self, postures: &[Vector2<f64>]) -> Result<(), WorkspaceError> {
        let allowed = self.allowed_tilt_deg();
        for (k, axis) in [(0, 'x'), (1, 'y')] {
            let reach_deg = postures
                .iter()
                .fold(0.0f64, |m, th| m.max(th[k].abs()))
                .to_degrees();
            if reach_deg > allowed + 1e-9 {
                return Err(WorkspaceError::Tilt {
                    axis,
                    reach_deg,
                    allowed_deg: allowed,
                    limit_deg: self.tilt_limit_deg,
                    margin_deg: TRACKING_MARGIN_DEG,
                    file: self.source.clone(),
                });
            }
        }
        Ok(())
    }

    /// Where holding the reference's postures asks more of a muscle than
    /// the allocation may give (the supply less its margin): the posture
    /// then cannot be held, and the run tracks badly. `None` if every
    /// posture fits.
    pub fn supply_shortfall(&self, trajectory: &Trajectory) -> Option<SupplyShortfall> {
        let (t0, t1) = span_s(trajectory);
        let n = ((t1 - t0) / (100.0 * SAMPLE_S)).ceil().clamp(1.0, 2.0e4) as usize;
        let p_max = (self.air.supply_pa_gauge - self.allocation.supply_margin_pa).max(0.0);
        let mut worst: Option<SupplyShortfall> = None;
        for k in 0..=n {
            let theta = trajectory.at(t0 + (t1 - t0) * k as f64 / n as f64).theta;
            let p = self.holding_pressures(&theta);
            for i in 0..3 {
                if p[i] > p_max && worst.as_ref().is_none_or(|w| p[i] > w.need_pa) {
                    worst = Some(SupplyShortfall {
                        muscle: i + 1,
                        need_pa: p[i],
                        limit_pa: p_max,
                        supply_pa: self.air.supply_pa_gauge,
                    });
                }
            }
        }
        worst
    }

    /// The muscles' static pressures holding posture `theta`, Pa gauge:
    /// the controller's allocation (43) with no motion and no error.
    pub fn static_pressures(&self, theta: &Vector2<f64>) -> Vector3<f64> {
        let p_max = (self.air.supply_pa_gauge - self.allocation.supply_margin_pa).max(0.0);
        self.holding_pressures(theta).map(|p| {
            if p.is_finite() {
                p.clamp(0.0, p_max)
            } else {
                0.0
            }
        })
    }

    /// The allocation (43) of the torque that holds posture `theta` still,
    /// not yet kept within the supply, Pa gauge.
    fn holding_pressures(&self, theta: &Vector2<f64>) -> Vector3<f64> {
        let terms = self.model.terms(
            theta,
            &Vector2::zeros(),
            &Vector3::repeat(self.allocation.null_space_pa),
        );
        allocate(
            &terms.f_t,
            &(terms.g - terms.g_t),
            self.allocation.null_space_pa,
        )
    }

    /// A fully open valve's pressure rate into (`filling`) or out of
    /// muscle `i` at `p_pa` gauge and contraction `x_m`, Pa/s.
    pub fn valve_rate_pa_s(&self, i: usize, x_m: f64, p_pa: f64, filling: bool) -> f64 {
        let a = &self.air;
        let flow = Iso6358 {
            conductance_m3_s_pa: self.valve.sonic_conductance_m3_s_pa,
            critical_ratio: self.valve.critical_ratio,
        };
        let p_abs = p_pa + a.atmosphere_pa;
        let m_dot = if filling {
            flow.mass_flow(a.supply_pa_gauge + a.atmosphere_pa, p_abs, a.temperature_k)
        } else {
            flow.mass_flow(p_abs, a.atmosphere_pa, a.temperature_k)
        };
        let volume = self.model.muscles()[i].volume_m3(x_m);
        a.polytropic_index * a.gas_constant_j_kg_k * a.temperature_k * m_dot / volume
    }

    /// The shortest time over which each muscle's friction compensation
    /// of `coulomb_n` may change sign, s: a flip of tanh(t / t_flip) shape
    /// asks for at most F_c / t_flip of force, i.e. F_c / (A t_flip) of
    /// pressure rate, which must stay within [`VALVE_SHARE`] of the slower
    /// of a fully open valve's fill and vent, both at the bias contraction
    /// and the null-space pressure p̄0.
    pub fn friction_flip_s(&self, coulomb_n: f64) -> [f64; 3] {
        let x = self.model.bias_contraction_m();
        let p = self.allocation.null_space_pa;
        std::array::from_fn(|i| {
            let area = self.model.muscles()[i].area_m2(x);
            let rate = VALVE_SHARE
                * self
                    .valve_rate_pa_s(i, x, p, true)
                    .min(self.valve_rate_pa_s(i, x, p, false));
            let t = coulomb_n.abs() / (area * rate);
            if t.is_finite() { t } else { 0.0 }
        })
    }

    fn worst_rate(&self, postures: &[Vector2<f64>], dt: f64) -> Option<Worst> {
        let kinematics = self.model.kinematics();
        let mut worst: Option<Worst> = None;
        let mut last: Option<Vector3<f64>> = None;
        for theta in postures {
            let p = self.static_pressures(theta);
            let x = kinematics.contractions(theta);
            if let Some(prev) = last {
                for i in 0..3 {
                    let rate = (p[i] - prev[i]) / dt;
                    if rate == 0.0 {
                        continue;
                    }
                    let filling = rate > 0.0;
                    let valve = self.valve_rate_pa_s(i, x[i], p[i], filling);
                    let ratio = if valve > 0.0 {
                        rate.abs() / valve
                    } else {
                        f64::INFINITY
                    };
                    if worst.as_ref().is_none_or(|w| ratio > w.ratio) {
                        worst = Some(Worst {
                            ratio,
                            muscle: i,
                            need_pa_s: rate.abs(),
                            valve_pa_s: valve,
                            pressure_pa: p[i],
                            filling,
                        });
                    }
                }
            }
            last = Some(p);
        }
        worst
    }
}

/// The allocation (43): F_t⁺ τ plus the null-space pressure, Pa gauge
/// (every muscle at `null_space_pa` when F_t has no right inverse).
pub fn allocate(
    f_t: &nalgebra::Matrix2x3<f64>,
    tau_pa: &Vector2<f64>,
    null_space_pa: f64,
) -> Vector3<f64> {
    match (f_t * f_t.transpose()).try_inverse() {
        Some(inv) => {
            let pinv = f_t.transpose() * inv;
            pinv * tau_pa + (Matrix3::identity() - pinv * f_t) * Vector3::repeat(null_space_pa)
        }
        None => Vector3::repeat(null_space_pa),
    }
}

/// Times over which `trajectory` shows every posture and rate it has, s.
fn span_s(trajectory: &Trajectory) -> (f64, f64) {
    match *trajectory {
        Trajectory::Sine {
            period_s,
            start_ramp_s,
            ..
        } => (0.0, start_ramp_s.max(0.0) + period_s),
        Trajectory::SmoothStep {
            start_s,
            duration_s,
            ..
        } => (start_s, start_s + duration_s),
        Trajectory::VaryingSine {
            period_s,
            switch_s,
            start_ramp_s,
            ..
        } => (0.0, switch_s.max(start_ramp_s).max(0.0) + period_s),
        Trajectory::Hold { .. } => (0.0, 0.0),
    }
}

/// What sets a trajectory's speed, and its value: the period or the move's duration.
fn time_scale(trajectory: &Trajectory) -> Option<(&'static str, f64)> {
    match *trajectory {
        Trajectory::Sine { period_s, .. } | Trajectory::VaryingSine { period_s, .. } => {
            Some(("period", period_s))
        }
        Trajectory::SmoothStep { duration_s, .. } => Some(("duration", duration_s)),
        Trajectory::Hold { .. } => None,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;
    use crate::config::ControllerConfig;
    use pamrig_sim::PlantFile;

    fn workspace(plant: &str) -> Workspace {
        let file = match plant {
            "ideal" => PlantFile::ideal_plant().unwrap(),
            name => PlantFile::load(
                &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                    .join(format!("../../sim/plants/{name}.toml")),
            )
            .unwrap(),
        };
        let config = ControllerConfig::paper().unwrap();
        Workspace::new(
            NominalModel::new(&file.nominal),
            &file.nominal,
            &config.allocation,
            "plant file",
        )
    }

    fn sine(amplitude_deg: [f64; 2], period_s: f64) -> Trajectory {
        Trajectory::Sine {
            amplitude_rad: amplitude_deg.map(f64::to_radians),
            period_s,
            phase_rad: [0.0; 2],
            start_ramp_s: crate::trajectory::DEFAULT_START_RAMP_S,
        }
    }

    #[test]
    fn a_supply_below_the_postures_needs_is_named() {
        let plant = PlantFile::ideal_plant().unwrap();
        let config = crate::config::ControllerConfig::paper().unwrap();
        let ws = |supply_pa: f64| {
            let mut params = plant.nominal.clone();
            params.air.supply_pa_gauge = supply_pa;
            Workspace::new(
                NominalModel::new(&params),
                &params,
                &config.allocation,
                "plant",
            )
        };
        assert_eq!(ws(5e5).supply_shortfall(&Trajectory::paper_sine()), None);
        let short = ws(1e5).supply_shortfall(&Trajectory::paper_sine()).unwrap();
        assert!(short.need_pa > short.limit_pa, "{short:?}");
        assert!(
            short
                .to_string()
                .starts_with("the supply of 100 kPa cannot hold"),
            "{short}"
        );
    }

    #[test]
    fn the_papers_runs_fit_the_rig_they_ran_on() {
        let ws = workspace("ideal");
        ws.check(&Trajectory::paper_sine()).unwrap();
        ws.check(&Trajectory::paper_varying()).unwrap();
        ws.check(&Trajectory::paper_step()).unwrap();
        // The 5 s sine ran with the larger MHE4 valves.
        workspace("mhe4").check(&sine([3.0, 5.0], 5.0)).unwrap();
    }

    #[test]
    fn a_posture_beyond_the_stop_is_refused_with_the_limit_and_its_source() {
        let err = workspace("ideal")
            .check(&sine([30.0, 30.0], 15.0))
            .unwrap_err();
        let text = err.to_string();
        assert!(
            matches!(err, WorkspaceError::Tilt { axis: 'x', .. }),
            "{text}"
        );
        assert!(
            text.contains("tilt_limit_deg = 12° (from the plant file)"),
            "{text}"
        );
        assert!(text.contains("plant file"), "{text}");
        // Just inside the margin passes, just beyond it does not.
        let ws = workspace("ideal");
        ws.check(&Trajectory::Hold {
            theta_rad: [0.0, 10.9f64.to_radians()],
        })
        .unwrap();
        assert!(matches!(
            ws.check(&Trajectory::Hold {
                theta_rad: [0.0, 11.1f64.to_radians()],
            }),
            Err(WorkspaceError::Tilt { axis: 'y', .. })
        ));
    }

    #[test]
    fn a_period_too_short_is_refused_with_the_shortest_that_works() {
        let ws = workspace("ideal");
        let err = ws.check(&sine([3.0, 5.0], 0.5)).unwrap_err();
        let WorkspaceError::TooFast { min_s, got_s, .. } = err else {
            panic!("{err}");
        };
        assert_eq!(got_s, 0.5);
        // The bound is the boundary: a little above it passes, below fails.
        ws.check(&sine([3.0, 5.0], min_s * 1.01)).unwrap();
        assert!(ws.check(&sine([3.0, 5.0], min_s * 0.99)).is_err());
        // Half the amplitude, about half the period (not exactly: the
        // pressures, and with them the valves' rates, differ).
        let half = ws.check(&sine([1.5, 2.5], 0.25)).unwrap_err();
        let WorkspaceError::TooFast {
            min_s: half_min, ..
        } = half
        else {
            panic!("{half}");
        };
        assert!(
            (0.4 * min_s..0.6 * min_s).contains(&half_min),
            "{half_min} vs {min_s}"
        );
    }

    #[test]
    fn the_static_pressures_hold_the_posture() {
        let ws = workspace("ideal");
        let theta = Vector2::new(2f64.to_radians(), -3f64.to_radians());
        let p = ws.static_pressures(&theta);
        let terms = ws.model.terms(&theta, &Vector2::zeros(), &p);
        let residual = terms.f_t * p + terms.g_t - terms.g;
        assert!(residual.norm() < 1e-6, "{residual}");
    }
}
