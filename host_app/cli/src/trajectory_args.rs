//! The trajectory and settle options `pamrig run` and `pamrig campaign` share.

use pamrig_control::trajectory::{DEFAULT_START_RAMP_S, Trajectory};
use pamrig_experiment::stepper::Settle;

/// Which desired posture.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub(crate) enum TrajectoryArg {
    Sine,
    Step,
    Varying,
}

/// The desired posture, the run's length and the hold before it.
#[derive(clap::Args, Debug)]
pub(crate) struct TrajectoryArgs {
    /// Trajectory.
    #[arg(long, value_enum, default_value = "sine")]
    pub(crate) trajectory: TrajectoryArg,
    /// Amplitudes about x and y, degrees (sine; the step's target).
    #[arg(long, value_name = "X,Y", value_delimiter = ',', default_values_t = [3.0, 5.0], allow_hyphen_values = true)]
    pub(crate) amp_deg: Vec<f64>,
    /// Period of the sine, s.
    #[arg(long, default_value_t = 15.0, allow_negative_numbers = true)]
    pub(crate) period_s: f64,
    /// The sines start from rest: over this long the posture's deviation
    /// from its start is faded in by a C³ smooth step (0: the sine starts at
    /// full speed, its velocity stepping), s.
    #[arg(long, value_name = "S", default_value_t = DEFAULT_START_RAMP_S, allow_negative_numbers = true)]
    pub(crate) start_ramp_s: f64,
    /// When the step starts, s after the trajectory's start.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    pub(crate) step_start_s: f64,
    /// How long the step takes from start to target, s.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 3.0,
        allow_negative_numbers = true
    )]
    pub(crate) step_duration_s: f64,
    /// Length of the run, s.
    #[arg(long, default_value_t = 60.0, allow_negative_numbers = true)]
    pub(crate) duration_s: f64,
    /// Hold the trajectory's first posture at least this long before it
    /// starts (not counted in the indexes), s.
    #[arg(long, default_value_t = Settle::default().min_s, allow_negative_numbers = true)]
    pub(crate) settle_s: f64,
    /// Then hold it until both axes' error stays within this for 1 s,
    /// degrees (0: hold exactly --settle-s).
    #[arg(long, value_name = "DEG", default_value_t = Settle::default().tolerance_deg, allow_negative_numbers = true)]
    pub(crate) settle_tolerance_deg: f64,
    /// But never longer than this, s (the run then reports `settled: false`).
    #[arg(long, value_name = "S", default_value_t = Settle::default().max_s, allow_negative_numbers = true)]
    pub(crate) settle_max_s: f64,
}

/// The flag that sets each field a trajectory's check may name.
const FLAGS: [(&str, &str); 8] = [
    ("start_ramp_s", "--start-ramp-s"),
    ("amplitude_rad", "--amp-deg"),
    ("to_rad", "--amp-deg"),
    ("period_s", "--period-s"),
    ("start_s", "--step-start-s"),
    ("duration_s", "--step-duration-s"),
    ("before_rad", "--amp-deg"),
    ("after_rad", "--amp-deg"),
];

impl TrajectoryArgs {
    /// The desired posture, checked; an error names the flag.
    pub(crate) fn trajectory(&self) -> anyhow::Result<Trajectory> {
        let [ax, ay] = match self.amp_deg.as_slice() {
            [x, y] => [x.to_radians(), y.to_radians()],
            other => anyhow::bail!("--amp-deg takes two values X,Y, got {other:?}"),
        };
        let trajectory = match self.trajectory {
            TrajectoryArg::Sine => Trajectory::Sine {
                amplitude_rad: [ax, ay],
                period_s: self.period_s,
                phase_rad: [0.0, 0.0],
                start_ramp_s: self.start_ramp_s,
            },
            TrajectoryArg::Step => Trajectory::SmoothStep {
                from_rad: [0.0, 0.0],
                to_rad: [ax, ay],
                start_s: self.step_start_s,
                duration_s: self.step_duration_s,
            },
            TrajectoryArg::Varying => {
                Trajectory::paper_varying().with_start_ramp_s(self.start_ramp_s)
            }
        };
        trajectory
            .validate()
            .map_err(|e| anyhow::anyhow!(flag_named(&e)))?;
        Ok(trajectory)
    }

    /// The run's length, checked.
    pub(crate) fn duration_s(&self) -> anyhow::Result<f64> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            anyhow::bail!("--duration-s must be positive, got {}", self.duration_s);
        }
        Ok(self.duration_s)
    }

    /// The hold before the trajectory, checked.
    pub(crate) fn settle(&self) -> anyhow::Result<Settle> {
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0) {
            anyhow::bail!("--settle-s must be zero or positive, got {}", self.settle_s);
        }
        let settle = Settle {
            min_s: self.settle_s,
            tolerance_deg: self.settle_tolerance_deg,
            max_s: self.settle_max_s.max(self.settle_s),
            ..Settle::default()
        };
        settle
            .validate()
            .map_err(|e| anyhow::anyhow!("--settle-tolerance-deg/--settle-max-s: {e}"))?;
        Ok(settle)
    }
}

/// A trajectory check's message (`trajectory.period_s must be > 0, got 0`)
/// with the field's flag in place of its key.
fn flag_named(message: &str) -> String {
    let key = message.split_whitespace().next().unwrap_or_default();
    let field = key.strip_prefix("trajectory.").unwrap_or(key);
    let field = field.split('[').next().unwrap_or(field);
    match FLAGS.iter().find(|(f, _)| *f == field) {
        Some((_, flag)) => message.replacen(key, flag, 1),
        None => message.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::flag_named;

    #[test]
    fn a_trajectory_field_is_named_by_its_flag() {
        assert_eq!(
            flag_named("trajectory.period_s must be > 0, got 0"),
            "--period-s must be > 0, got 0"
        );
        assert_eq!(
            flag_named("trajectory.duration_s must be > 0, got -1"),
            "--step-duration-s must be > 0, got -1"
        );
        assert_eq!(flag_named("something else"), "something else");
    }
}
