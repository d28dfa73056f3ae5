//! The run's state as the GUI tells it: one word, the acknowledgement, what waits for the next Start, what is refused, and the one-line status.

use pamrig_experiment::live::{CalibrationSnapshot, Snapshot};
use pamrig_experiment::view::{SessionState, Trajectory};

use crate::settings::Settings;

/// What the rig is doing, in the GUI's words.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunWord {
    /// Waiting for every node.
    Booting,
    /// Every node is there and no run was started.
    Idle,
    /// The controller runs.
    Running,
    /// The calibration plan runs.
    Calibrating,
    /// A run ended on Stop (valves held closed) or by a node reset.
    Stopped,
    /// Every node was stopped by the E-STOP.
    EStopped,
    /// Every node was sent to its safe state after a supervision fault.
    Faulted,
}

impl RunWord {
    /// The word of `snapshot`.
    pub fn of(snapshot: &Snapshot) -> Self {
        if snapshot.state == SessionState::Running
            && matches!(snapshot.calibration, Some(CalibrationSnapshot::Running(_)))
        {
            return Self::Calibrating;
        }
        match snapshot.state {
            SessionState::Booting => Self::Booting,
            SessionState::Ready if snapshot.run.is_none() => Self::Idle,
            SessionState::Ready | SessionState::Holding => Self::Stopped,
            SessionState::Running => Self::Running,
            SessionState::EStopped => Self::EStopped,
            SessionState::Faulted => Self::Faulted,
        }
    }

    /// The word as shown and as the status line writes it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Booting => "BOOTING",
            Self::Idle => "IDLE",
            Self::Running => "RUNNING",
            Self::Calibrating => "CALIBRATING",
            Self::Stopped => "STOPPED",
            Self::EStopped => "E-STOPPED",
            Self::Faulted => "FAULTED",
        }
    }
}

/// An edit that applies only at the next Start, while a run goes on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pending {
    /// Another controller is picked.
    Controller,
    /// The trajectory form gives another trajectory.
    Trajectory,
    /// Another nominal model was saved or loaded.
    Nominal,
}

impl Pending {
    /// Its name in the status line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Controller => "controller",
            Self::Trajectory => "trajectory",
            Self::Nominal => "nominal",
        }
    }
}

/// Everything the status line says.
#[derive(Clone, Debug, PartialEq)]
pub struct RunStatus {
    /// What the rig is doing.
    pub word: RunWord,
    /// The run clock, s (`None` before the first Start).
    pub run_clock_s: Option<f64>,
    /// Start waits for an acknowledgement of the E-STOP or fault.
    pub ack_needed: bool,
    /// Edits waiting for the next Start.
    pub pending: Vec<Pending>,
    /// Why the trajectory form is refused, in the words of the check
    /// `pamrig run` makes (`None`: it is accepted).
    pub refused: Option<String>,
    /// The calibration: `none`, the fraction of its plan done while it
    /// runs (`0.421`), `done` or `failed`.
    pub calibration: String,
}

impl RunStatus {
    /// The status of `snapshot` with the controls holding `settings`, whose
    /// trajectory form gave `form` (the trajectory or why it is refused).
    pub fn of(snapshot: &Snapshot, settings: &Settings, form: &Result<Trajectory, String>) -> Self {
        let mut pending = Vec::new();
        if let Some(run) = snapshot.run.as_ref().filter(|_| snapshot.running) {
            if settings.controller != run.kind {
                pending.push(Pending::Controller);
            }
            if form.as_ref().is_ok_and(|t| *t != run.trajectory) {
                pending.push(Pending::Trajectory);
            }
            if snapshot.nominal != run.nominal {
                pending.push(Pending::Nominal);
            }
        }
        let calibration = match &snapshot.calibration {
            None => "none".to_owned(),
            Some(CalibrationSnapshot::Running(p)) => format!("{:.3}", p.fraction),
            Some(CalibrationSnapshot::Done(_)) => "done".to_owned(),
            Some(CalibrationSnapshot::Failed(_)) => "failed".to_owned(),
        };
        Self {
            word: RunWord::of(snapshot),
            run_clock_s: snapshot.run_clock_s,
            ack_needed: snapshot.ack_needed,
            pending,
            refused: form.as_ref().err().cloned(),
            calibration,
        }
    }

    /// The one-line, machine-readable status, e.g.
    /// `state: RUNNING run_s=12.34 ack=none pending=controller refused=none calibration=none`.
    pub fn line(&self) -> String {
        let run_s = self
            .run_clock_s
            .map_or_else(|| "-".to_owned(), |t| format!("{t:.2}"));
        let ack = if self.ack_needed { "needed" } else { "none" };
        let pending = if self.pending.is_empty() {
            "none".to_owned()
        } else {
            let names: Vec<&str> = self.pending.iter().map(|p| p.name()).collect();
            names.join(",")
        };
        let refused = if self.refused.is_some() {
            "trajectory"
        } else {
            "none"
        };
        format!(
            "state: {} run_s={run_s} ack={ack} pending={pending} refused={refused} calibration={}",
            self.word.name(),
            self.calibration
        )
    }
}
