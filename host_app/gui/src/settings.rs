//! What the GUI remembers across restarts: the trajectory form, the controller, the plot window, the record file.

use serde::{Deserialize, Serialize};

use pamrig_experiment::view::{ControllerKind, Trajectory, Workspace};

/// The trajectory kinds the controls offer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryKind {
    /// A sine per axis.
    Sine,
    /// A smooth step to a posture.
    Step,
    /// The paper's Sec. V-D sine whose amplitudes change at 45 s.
    Varying,
    /// Hold one posture.
    Hold,
}

impl TrajectoryKind {
    /// Every kind, in the order shown.
    pub const ALL: [TrajectoryKind; 4] = [Self::Sine, Self::Step, Self::Varying, Self::Hold];

    /// Its name in the controls.
    pub fn label(self) -> &'static str {
        match self {
            Self::Sine => "sine",
            Self::Step => "step",
            Self::Varying => "varying",
            Self::Hold => "hold",
        }
    }
}

/// The trajectory form, in the units shown (degrees, seconds).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TrajectoryForm {
    /// Which trajectory.
    pub kind: TrajectoryKind,
    /// Sine amplitudes (θx, θy), degrees.
    pub amplitude_deg: [f64; 2],
    /// Sine period, s.
    pub period_s: f64,
    /// Step target and hold posture (θx, θy), degrees.
    pub target_deg: [f64; 2],
    /// Step duration, s.
    pub step_duration_s: f64,
}

impl Default for TrajectoryForm {
    fn default() -> Self {
        Self {
            kind: TrajectoryKind::Sine,
            amplitude_deg: [3.0, 5.0],
            period_s: 15.0,
            target_deg: [2.0, 3.0],
            step_duration_s: 3.0,
        }
    }
}

impl TrajectoryForm {
    /// The trajectory, checked against the rig's `workspace`; the error
    /// names the field or the limit.
    pub fn trajectory(&self, workspace: &Workspace) -> Result<Trajectory, String> {
        self.check_fields()?;
        let rad = |d: [f64; 2]| d.map(f64::to_radians);
        let t = match self.kind {
            TrajectoryKind::Sine => Trajectory::Sine {
                amplitude_rad: rad(self.amplitude_deg),
                period_s: self.period_s,
                phase_rad: [0.0, 0.0],
                start_ramp_s: pamrig_experiment::view::DEFAULT_START_RAMP_S,
            },
            TrajectoryKind::Step => Trajectory::SmoothStep {
                from_rad: [0.0, 0.0],
                to_rad: rad(self.target_deg),
                start_s: 1.0,
                duration_s: self.step_duration_s,
            },
            TrajectoryKind::Varying => Trajectory::paper_varying(),
            TrajectoryKind::Hold => Trajectory::Hold {
                theta_rad: rad(self.target_deg),
            },
        };
        t.validate()?;
        workspace.check(&t).map_err(|e| e.to_string())?;
        Ok(t)
    }
}

impl TrajectoryForm {
    /// The form's own fields, named as the form labels them ("period, s"),
    /// before the trajectory's checks (which name its keys in radians).
    fn check_fields(&self) -> Result<(), String> {
        let positive = |label: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!(
                    "{label} = {v}: must be a positive number of seconds"
                ))
            }
        };
        let finite = |label: &str, v: [f64; 2]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(format!(
                    "{label} = {}, {}: must be numbers of degrees",
                    v[0], v[1]
                ))
            }
        };
        match self.kind {
            TrajectoryKind::Sine => {
                finite("amplitude, °", self.amplitude_deg)?;
                positive("period, s", self.period_s)
            }
            TrajectoryKind::Step => {
                finite("target, °", self.target_deg)?;
                positive("duration, s", self.step_duration_s)
            }
            TrajectoryKind::Hold => finite("target, °", self.target_deg),
            TrajectoryKind::Varying => Ok(()),
        }
    }
}

/// The widths the rolling plot window offers, s, and their labels: up to
/// the whole history ([`crate::history::HISTORY_S`]).
pub const PLOT_WINDOWS: [(f64, &str); 7] = [
    (5.0, "5 s"),
    (10.0, "10 s"),
    (20.0, "20 s"),
    (60.0, "60 s"),
    (120.0, "2 min"),
    (300.0, "5 min"),
    (600.0, "10 min"),
];

/// The persisted GUI settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// The trajectory form.
    pub trajectory: TrajectoryForm,
    /// DIARC or DARC.
    pub controller: ControllerKind,
    /// Width of the rolling plot window, s.
    pub window_s: f64,
    /// The MCAP file name of the Record control.
    pub record_path: String,
    /// Controller settings as TOML, as last applied in the gains editor
    /// (`None`: the shipped defaults or `--config`).
    pub config_toml: Option<String>,
    /// Which time plots are shown (see `plots::PLOT_NAMES`).
    pub plots_shown: [bool; 7],
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            trajectory: TrajectoryForm::default(),
            controller: ControllerKind::Diarc,
            window_s: 20.0,
            record_path: "pamrig.mcap".to_owned(),
            config_toml: None,
            plots_shown: [true; 7],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn workspace() -> Workspace {
        let plant = pamrig_sim::PlantFile::ideal_plant().unwrap();
        let config = pamrig_control::config::ControllerConfig::paper().unwrap();
        Workspace::new(
            pamrig_control::model::NominalModel::new(&plant.nominal),
            &plant.nominal,
            &config.allocation,
            "plant file",
        )
    }

    #[test]
    fn the_default_form_gives_the_papers_sine() {
        let t = TrajectoryForm::default().trajectory(&workspace()).unwrap();
        assert_eq!(t, Trajectory::paper_sine());
    }

    #[test]
    fn bad_forms_are_refused_with_the_field() {
        let form = TrajectoryForm {
            period_s: 0.0,
            ..TrajectoryForm::default()
        };
        let ws = workspace();
        let why = form.trajectory(&ws).unwrap_err();
        assert!(why.starts_with("period, s = 0: "), "{why}");
        let form = TrajectoryForm {
            kind: TrajectoryKind::Step,
            step_duration_s: -1.0,
            ..TrajectoryForm::default()
        };
        let why = form.trajectory(&ws).unwrap_err();
        assert!(why.starts_with("duration, s = -1: "), "{why}");
        let form = TrajectoryForm {
            amplitude_deg: [f64::NAN, 1.0],
            ..TrajectoryForm::default()
        };
        let why = form.trajectory(&ws).unwrap_err();
        assert!(why.starts_with("amplitude, ° = NaN, 1: "), "{why}");
        let form = TrajectoryForm {
            amplitude_deg: [3.0, 20.0],
            ..TrajectoryForm::default()
        };
        let why = form.trajectory(&ws).unwrap_err();
        assert!(why.contains("tilt_limit_deg"), "{why}");
        let form = TrajectoryForm {
            period_s: 0.6,
            ..TrajectoryForm::default()
        };
        let why = form.trajectory(&ws).unwrap_err();
        assert!(why.contains("too fast for the valves"), "{why}");
    }

    #[test]
    fn settings_missing_keys_take_defaults() {
        let s: Settings = serde_json::from_str(r#"{"window_s": 5.0}"#).unwrap();
        assert_eq!(s.window_s, 5.0);
        assert_eq!(s.trajectory, TrajectoryForm::default());
    }
}
