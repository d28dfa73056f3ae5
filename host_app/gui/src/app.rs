//! The eframe app: lays out the panels, drains the loop's rows, reads its snapshot, sends commands.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Instant;

use egui::{Color32, Key, RichText};
use pamrig_experiment::view::{ControllerKind, Geometry, SessionState, Trajectory};

use crate::calibration_panel::CalibrationPanel;
use crate::gains::GainsEditor;
use crate::history::History;
use crate::node_panel::NodePanel;
use crate::plots::TimePlots;
use crate::posture::{theta_plane_ui, top_view_ui};
use crate::settings::{Settings, TrajectoryForm, TrajectoryKind};
use crate::sim_panel::SimForm;
use crate::status::{Pending, RunStatus, RunWord};
use crate::status_file::{Button, ButtonRects, StatusFile};
use pamrig_experiment::live::{
    CalibrationSnapshot, Command, Health, LiveHandle, LiveThread, Row, SYNC_PERIOD_S, Snapshot,
};

/// Key under which the settings are stored.
const SETTINGS_KEY: &str = "pamrig-gui-settings";

/// Take a screenshot of the window after a while, save it and close.
#[derive(Clone, Debug)]
pub struct ScreenshotPlan {
    /// When, s after the window opened.
    pub after_s: f64,
    /// The PNG file.
    pub path: PathBuf,
    /// What happened: set once the file is written or failed.
    pub outcome: Arc<Mutex<Option<Result<(), String>>>>,
}

/// How the app starts.
#[derive(Clone, Debug)]
pub struct AppOptions {
    /// The rig's attachment geometry, for the top view.
    pub geometry: Geometry,
    /// Start a run as soon as the nodes are up.
    pub start_at_once: bool,
    /// Take a screenshot and close.
    pub screenshot: Option<ScreenshotPlan>,
    /// The controller settings came from `--config`: the persisted ones are not applied.
    pub config_from_file: bool,
    /// Show how long drawing a frame takes (off in snapshot tests: it is wall time).
    pub show_frame_time: bool,
    /// Close the window, as its close button does, once this is raised (a
    /// signal to the process): the loop then stops the nodes and closes the recording.
    pub close_on: Option<Arc<AtomicBool>>,
    /// Write the status line and the main buttons' places to this file
    /// whenever they change ([`crate::status_file`]), for a script.
    pub status_file: Option<PathBuf>,
}

/// The pamrig desktop GUI.
pub struct PamrigApp {
    live: LiveHandle,
    /// Keeps the control thread alive; `None` when a test steps the loop.
    thread: Option<LiveThread>,
    snapshot: Snapshot,
    history: History,
    rows: Vec<Row>,
    plots: TimePlots,
    settings: Settings,
    gains: GainsEditor,
    sim: SimForm,
    nodes: NodePanel,
    calibration: CalibrationPanel,
    options: AppOptions,
    screenshot_requested: bool,
    start_pending: bool,
    ui_time_ms: f64,
    control_message: Option<String>,
    /// The trajectory form as last checked, and the trajectory or why it is refused.
    form_checked: TrajectoryForm,
    /// The nominal model the form was last checked against.
    form_nominal: String,
    form: Result<Trajectory, String>,
    /// What the status line says this frame.
    status: RunStatus,
    /// Where the main buttons were drawn, and the file they go to.
    buttons: ButtonRects,
    status_file: Option<StatusFile>,
}

impl PamrigApp {
    /// The app on `live`; `thread` runs the loop (or `None`: the caller
    /// steps it); `storage` has the persisted settings, if any.
    pub fn new(
        live: LiveHandle,
        thread: Option<LiveThread>,
        options: AppOptions,
        storage: Option<&dyn eframe::Storage>,
    ) -> Self {
        let mut settings: Settings = storage
            .and_then(|s| eframe::get_value(s, SETTINGS_KEY))
            .unwrap_or_default();
        let snapshot = live.snapshot();
        let mut gains = GainsEditor::new(&snapshot.config);
        if options.config_from_file {
            settings.config_toml = None;
        } else if let Some(text) = settings.config_toml.clone() {
            match gains.load_toml(&text) {
                Ok(config) => live.send(Command::SetConfig(Box::new(config))),
                // Settings from an older version that no longer check are dropped.
                Err(_) => settings.config_toml = None,
            }
        }
        let form = settings.trajectory.trajectory(&live.workspace());
        let status = RunStatus::of(&snapshot, &settings, &form);
        Self {
            form_checked: settings.trajectory.clone(),
            form_nominal: snapshot.nominal.clone(),
            form,
            status,
            start_pending: options.start_at_once,
            buttons: ButtonRects::default(),
            status_file: options.status_file.clone().map(StatusFile::new),
            live,
            thread,
            snapshot,
            history: History::new(),
            rows: Vec::with_capacity(pamrig_experiment::live::ROW_CHANNEL_CAPACITY),
            plots: TimePlots::default(),
            settings,
            gains,
            sim: SimForm::default(),
            nodes: NodePanel::new(),
            calibration: CalibrationPanel::default(),
            options,
            screenshot_requested: false,
            ui_time_ms: 0.0,
            control_message: None,
        }
    }

    /// The settings as they would be persisted.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The latest snapshot the GUI shows.
    pub fn snapshot(&self) -> &Snapshot {
        &self.snapshot
    }

    /// The node-settings window.
    pub fn node_panel(&self) -> &NodePanel {
        &self.nodes
    }

    /// The GUI's history of rows.
    pub fn history(&self) -> &History {
        &self.history
    }

    /// What the status line says.
    pub fn status(&self) -> &RunStatus {
        &self.status
    }

    /// The app, its plots starting from `history`.
    pub fn with_history(mut self, history: History) -> Self {
        self.history = history;
        self
    }

    /// The Calibrate panel.
    pub fn calibration_panel(&self) -> &CalibrationPanel {
        &self.calibration
    }

    /// The app, its Calibrate panel running `plan` (a shorter one than
    /// `pamrig calibrate`'s, for tests).
    pub fn with_calibration_plan(mut self, plan: pamrig_experiment::view::PlanSettings) -> Self {
        self.calibration.plan = plan;
        self
    }

    /// The app, its rolling plot window `window_s` wide.
    pub fn with_plot_window_s(mut self, window_s: f64) -> Self {
        self.settings.window_s = window_s;
        self
    }

    fn refresh(&mut self) {
        self.rows.clear();
        self.live.drain_rows(&mut self.rows);
        self.history.extend(self.rows.drain(..));
        self.snapshot = self.live.snapshot();
        for n in &self.snapshot.nodes {
            if n.nmt.is_some() {
                self.nodes.read_identity(&self.live, n.id, n.boot_ups);
            }
        }
        let replies = self.live.drain_sdo();
        if !replies.is_empty() {
            self.nodes.take_replies(replies, &self.live);
        }
        self.check_form();
    }

    /// Checks the trajectory form (again if it changed: the workspace's
    /// check samples the whole trajectory) and the status that follows.
    fn check_form(&mut self) {
        if self.settings.trajectory != self.form_checked
            || self.snapshot.nominal != self.form_nominal
        {
            self.form_checked = self.settings.trajectory.clone();
            self.form_nominal = self.snapshot.nominal.clone();
            self.form = self.settings.trajectory.trajectory(&self.live.workspace());
        }
        self.status = RunStatus::of(&self.snapshot, &self.settings, &self.form);
    }

    fn start(&mut self) {
        match &self.form {
            Ok(trajectory) => {
                self.control_message = None;
                self.live.send(Command::Start {
                    kind: self.settings.controller,
                    trajectory: *trajectory,
                });
            }
            Err(e) => self.control_message = Some(format!("trajectory refused: {e}")),
        }
    }

    fn estop(&mut self) {
        self.live.send(Command::EStop);
    }

    fn connection_bar_ui(&mut self, ui: &mut egui::Ui) {
        let s = &self.snapshot;
        let status = &self.status;
        let ui_time_ms = self.options.show_frame_time.then_some(self.ui_time_ms);
        let mut estop_response = None;
        // The right side first: what the left side holds is truncated before
        // it reaches the E-STOP button or the frame time.
        egui::containers::Sides::new()
            .shrink_left()
            .truncate()
            .show(
                ui,
                |ui| {
                    ui.shrink_clip_rect(ui.max_rect());
                    ui.heading("pamrig");
                    ui.separator();
                    ui.label(RichText::new(&s.source).strong());
                    ui.separator();
                    ui.label(
                        RichText::new(status.word.name())
                            .color(word_color(status.word))
                            .strong(),
                    );
                    if status.ack_needed {
                        ui.label(RichText::new("ack needed").color(AMBER))
                            .on_hover_text("Start waits for Acknowledge");
                    }
                    ui.separator();
                    let clock = match status.run_clock_s {
                        Some(t) => format!("t {t:.1} s"),
                        None => "t –".to_owned(),
                    };
                    let clock = RichText::new(clock);
                    ui.label(if s.running {
                        clock
                    } else {
                        clock.color(ui.visuals().weak_text_color())
                    })
                    .on_hover_text("Run clock: since the last Start, stopped with the run");
                    if let Some(path) = &s.recording {
                        ui.separator();
                        ui.label(
                            RichText::new(format!("REC {}", path.display()))
                                .color(Color32::from_rgb(230, 60, 60)),
                        );
                    }
                    ui.separator();
                    ui.label(match s.bus_load_percent {
                        Some(p) => format!("bus load {p:.1} %"),
                        None => "bus load –".to_owned(),
                    });
                    ui.separator();
                    let st = &s.stats;
                    ui.label(format!(
                        "rx {}  tx {}  rejected {}  error {}",
                        st.frames_rx, st.frames_tx, st.rejected_frames, st.error_frames
                    ));
                    ui.separator();
                    let missed = RichText::new(format!("missed samples {}", st.missed_samples));
                    ui.label(if st.missed_samples > 0 {
                        missed.color(AMBER)
                    } else {
                        missed
                    });
                    if let Some(t) = &s.sync_timing {
                        ui.separator();
                        sync_timing_label(ui, t);
                    }
                    if st.foreign_frames > 0 {
                        ui.separator();
                        let per_id: Vec<String> = s
                            .foreign_by_id
                            .iter()
                            .map(|(name, n)| format!("{name} {n}"))
                            .collect();
                        ui.label(
                            RichText::new(format!("foreign frames {}", st.foreign_frames))
                                .color(Color32::from_rgb(230, 60, 60))
                                .strong(),
                        )
                        .on_hover_text(format!(
                            "frames from another transmitter on the host's identifiers: {}",
                            per_id.join(", ")
                        ));
                    }
                    if s.rows_dropped > 0 {
                        ui.separator();
                        ui.label(format!("rows not drawn {}", s.rows_dropped));
                    }
                },
                |ui| {
                    let estop = egui::Button::new(
                        RichText::new("E-STOP")
                            .size(22.0)
                            .strong()
                            .color(Color32::WHITE),
                    )
                    .fill(Color32::from_rgb(200, 30, 30))
                    .min_size(egui::vec2(150.0, 40.0));
                    estop_response = Some(
                        ui.add(estop)
                            .on_hover_text("Every node to its safe state (Esc)"),
                    );
                    if let Some(ms) = ui_time_ms {
                        ui.label(RichText::new(format!("ui {ms:.1} ms")).small().weak());
                    }
                },
            );
        if let Some(estop) = estop_response {
            self.buttons.note(Button::EStop, &estop);
            if estop.clicked() {
                self.estop();
            }
        }
    }

    fn controls_ui(&mut self, ui: &mut egui::Ui) {
        ui.heading("Run");
        let state = self.snapshot.state;
        let ack_needed = self.snapshot.ack_needed;
        ui.horizontal(|ui| {
            let why_not = if state == SessionState::Booting {
                Some("the nodes have not all booted yet")
            } else if ack_needed {
                Some("the nodes were sent to their safe state: Acknowledge first")
            } else if matches!(
                self.snapshot.calibration,
                Some(CalibrationSnapshot::Running(_))
            ) {
                Some("a calibration is going: Stop it first")
            } else if self.form.is_err() {
                Some("the trajectory is refused")
            } else {
                None
            };
            let start = ui
                .add_enabled(why_not.is_none(), egui::Button::new("Start"))
                .on_disabled_hover_text(why_not.unwrap_or_default());
            self.buttons.note(Button::Start, &start);
            if start.clicked() {
                self.start();
            }
            if ui
                .add_enabled(self.snapshot.running, egui::Button::new("Stop"))
                .on_hover_text("End the run: valves held closed")
                .clicked()
            {
                self.live.send(Command::Stop);
            }
            let what = match state {
                SessionState::Faulted => "the fault",
                _ => "the E-STOP",
            };
            let ack = ui
                .add_enabled(ack_needed, egui::Button::new("Acknowledge"))
                .on_hover_text(format!(
                    "The nodes were sent to their safe state by {what}: acknowledge it to allow Start"
                ));
            self.buttons.note(Button::Acknowledge, &ack);
            if ack.clicked() {
                self.control_message = None;
                self.live.send(Command::Acknowledge);
            }
        });
        // One line is kept for the answer whether or not there is one, so
        // that what comes and goes there moves nothing below.
        let message = self
            .control_message
            .as_deref()
            .or(self.snapshot.message.as_deref());
        reserved_rows_ui(ui, 2, message, AMBER);
        ui.add_space(4.0);
        ui.horizontal(|ui| {
            ui.label("Controller");
            ui.radio_value(
                &mut self.settings.controller,
                ControllerKind::Diarc,
                "DIARC",
            );
            ui.radio_value(&mut self.settings.controller, ControllerKind::Darc, "DARC");
        });
        let form = &mut self.settings.trajectory;
        ui.horizontal(|ui| {
            ui.label("Trajectory");
            for kind in TrajectoryKind::ALL {
                ui.selectable_value(&mut form.kind, kind, kind.label());
            }
        });
        // No range on the boxes: a value the rig cannot take is refused below
        // in the words of the check Start makes, not clamped out of sight.
        egui::Grid::new("trajectory_form")
            .num_columns(3)
            .show(ui, |ui| match form.kind {
                TrajectoryKind::Sine => {
                    pair_ui(ui, "amplitude", &mut form.amplitude_deg, 0.1);
                    let l = ui.label("period, s");
                    ui.add(egui::DragValue::new(&mut form.period_s).speed(0.1))
                        .labelled_by(l.id);
                    ui.end_row();
                }
                TrajectoryKind::Step => {
                    pair_ui(ui, "target", &mut form.target_deg, 0.1);
                    let l = ui.label("duration, s");
                    ui.add(egui::DragValue::new(&mut form.step_duration_s).speed(0.1))
                        .labelled_by(l.id);
                    ui.end_row();
                }
                TrajectoryKind::Hold => pair_ui(ui, "posture", &mut form.target_deg, 0.1),
                TrajectoryKind::Varying => {
                    ui.label("(3°, −6°) then (6°, 1°) at 45 s, 15 s period");
                    ui.end_row();
                }
            });
        // The form as edited in this frame.
        self.check_form();
        // Why Start refuses what the boxes hold, in full: the user is reading it.
        if let Err(why) = &self.form {
            ui.label(RichText::new(format!("refused: {why}")).color(ui.visuals().warn_fg_color))
                .on_hover_text("Start refuses this trajectory");
        }
        // What the run goes on with, and what waits for the next Start.
        let running = self.snapshot.run.as_ref().filter(|_| self.snapshot.running);
        let pending: Vec<String> = self
            .status
            .pending
            .iter()
            .map(|p| match p {
                Pending::Controller => {
                    format!("controller {}", kind_name(self.settings.controller))
                }
                Pending::Trajectory => {
                    format!("trajectory {}", self.settings.trajectory.kind.label())
                }
                Pending::Nominal => format!("nominal model {}", self.snapshot.nominal),
            })
            .collect();
        let pending = match running {
            Some(run) if !pending.is_empty() => Some(format!(
                "pending, applies at the next Start: {}; the run goes on as {} along its own trajectory",
                pending.join(", "),
                kind_name(run.kind)
            )),
            _ => None,
        };
        reserved_rows_ui(ui, 2, pending.as_deref(), AMBER);
        let run_line = self.snapshot.run.as_ref().map(|run| {
            if run.t_s < 0.0 {
                format!("{}: settling, {:.1} s", kind_name(run.kind), -run.t_s)
            } else if run.settling {
                format!(
                    "{}: settling, until within {}° for {} s",
                    kind_name(run.kind),
                    pamrig_experiment::stepper::Settle::default().tolerance_deg,
                    pamrig_experiment::stepper::Settle::default().hold_s
                )
            } else {
                format!("{}: t = {:.1} s", kind_name(run.kind), run.t_s)
            }
        });
        let color = ui.visuals().text_color();
        reserved_rows_ui(ui, 1, run_line.as_deref(), color);
        ui.add_space(6.0);
        ui.horizontal(|ui| {
            let label = ui.label("MCAP file");
            ui.add(egui::TextEdit::singleline(&mut self.settings.record_path).desired_width(150.0))
                .labelled_by(label.id);
            match &self.snapshot.recording {
                None => {
                    let record = ui
                        .button("Record")
                        .on_hover_text("Record the bus to this MCAP file");
                    self.buttons.note(Button::Record, &record);
                    if record.clicked() {
                        let path = PathBuf::from(self.settings.record_path.trim());
                        self.live.send(Command::Record(Some(path)));
                    }
                }
                Some(_) => {
                    let stop = ui.button("Stop recording");
                    self.buttons.note(Button::Record, &stop);
                    if stop.clicked() {
                        self.live.send(Command::Record(None));
                    }
                }
            }
        });
    }

    fn nodes_ui(&mut self, ui: &mut egui::Ui) {
        let mut reset = None;
        egui::Grid::new("nodes")
            .striped(true)
            .num_columns(13)
            .show(ui, |ui| {
                for h in [
                    "node",
                    "firmware",
                    "serial",
                    "NMT",
                    "heartbeat",
                    "p, kPa",
                    "p_d, kPa",
                    "x, mm",
                    "u (cmd)",
                    "sample age",
                    "d_c2, kPa/s",
                    "faults",
                ] {
                    ui.label(RichText::new(h).strong());
                }
                ui.toggle_value(&mut self.nodes.open, "Node settings")
                    .on_hover_text("Each node's object dictionary over SDO: read, write, save");
                ui.end_row();
                for n in &self.snapshot.nodes {
                    let (color, word) = health_style(n.health);
                    let identity = |name: &str| self.nodes.plain(n.id, name).unwrap_or("–");
                    let error_register = self
                        .nodes
                        .plain(n.id, "error_register")
                        .and_then(|v| v.parse::<u8>().ok())
                        .map_or_else(|| "–".to_owned(), |v| format!("0x{v:02X}"));
                    ui.label(
                        RichText::new(format!("node {} · {word}", n.id))
                            .color(color)
                            .strong(),
                    )
                    .on_hover_text(format!(
                        "{}; error register {error_register} when read",
                        identity("device_name")
                    ));
                    ui.label(identity("software_version"));
                    // In hex, as `pamrig node list` and `lss scan` print it.
                    ui.label(
                        identity("identity.serial")
                            .parse::<u32>()
                            .map_or_else(|_| "–".to_owned(), |v| format!("0x{v:08X}")),
                    );
                    ui.label(n.nmt.map_or("–", |s| s.name()));
                    ui.label(match n.heartbeat_age_s {
                        Some(a) => format!("{:.0} ms", a * 1e3),
                        None => "–".to_owned(),
                    });
                    // A value older than a cycle is greyed: the node (or the
                    // host) has sent nothing newer since.
                    let weak = ui.visuals().weak_text_color();
                    let sample_stale = is_stale(n.sample_age_s);
                    let value = |text: String, stale: bool, age: Option<f64>| {
                        let rich = RichText::new(text);
                        if stale {
                            (rich.color(weak), Some(age_words(age)))
                        } else {
                            (rich, None)
                        }
                    };
                    let show = |ui: &mut egui::Ui, (text, why): (RichText, Option<String>)| {
                        let r = ui.label(text);
                        if let Some(why) = why {
                            r.on_hover_text(format!("stale: {why}"));
                        }
                    };
                    let p_d = match n.p_d_pa {
                        Some(p) => value(
                            format!("{:.1}", p * 1e-3),
                            is_stale(n.setpoint_age_s),
                            n.setpoint_age_s,
                        ),
                        None => (RichText::new("–"), None),
                    };
                    match n.sample {
                        Some(s) => {
                            let age = n.sample_age_s;
                            show(
                                ui,
                                value(format!("{:.1}", s.pressure_pa * 1e-3), sample_stale, age),
                            );
                            show(ui, p_d);
                            show(
                                ui,
                                value(format!("{:.2}", s.contraction_m * 1e3), sample_stale, age),
                            );
                            show(
                                ui,
                                value(format!("{:+.1} %", s.duty_cmd * 100.0), sample_stale, age),
                            );
                            ui.label(if sample_stale {
                                RichText::new(age_words(age)).color(AMBER)
                            } else {
                                RichText::new("live").color(weak)
                            });
                        }
                        None => {
                            ui.label("–");
                            show(ui, p_d);
                            for _ in 0..3 {
                                ui.label("–");
                            }
                        }
                    }
                    ui.label(match n.dc2_pa_s {
                        Some(d) => format!("{:+.1}", d * 1e-3),
                        None => "not reported".to_owned(),
                    });
                    let mut words = n.faults.join(", ");
                    if let Some(e) = &n.last_emergency {
                        if !words.is_empty() {
                            words.push_str("; ");
                        }
                        words.push_str("last ");
                        words.push_str(e);
                    }
                    ui.label(if words.is_empty() {
                        "–".to_owned()
                    } else {
                        words
                    });
                    if ui.button(format!("Reset node {}", n.id)).clicked() {
                        reset = Some(n.id);
                    }
                    ui.end_row();
                }
            });
        if let Some(id) = reset {
            self.live.send(Command::ResetNode(id));
        }
    }

    fn posture_ui(&mut self, ui: &mut egui::Ui) {
        let last = self.history.last();
        let theta = last.map_or([f64::NAN; 2], |r| r.theta_rad);
        let theta_d = last.map_or([f64::NAN; 2], |r| r.theta_d_rad);
        let p = last.map_or([f64::NAN; 3], |r| r.p_pa);
        let size = 240.0;
        ui.horizontal(|ui| {
            top_view_ui(ui, &self.options.geometry, theta, theta_d, p, size);
            theta_plane_ui(ui, &self.history, 15.0, size);
            ui.vertical(|ui| {
                let deg = |v: f64| {
                    if v.is_finite() {
                        format!("{:+.2}°", v.to_degrees())
                    } else {
                        "–".to_owned()
                    }
                };
                ui.label(RichText::new("Posture").strong());
                ui.label(format!("θx {}   θx_d {}", deg(theta[0]), deg(theta_d[0])));
                ui.label(format!("θy {}   θy_d {}", deg(theta[1]), deg(theta_d[1])));
                ui.add_space(6.0);
                crate::metrics::metrics_ui(ui, &self.snapshot);
            });
        });
    }

    fn plot_toolbar_ui(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            let now = self.history.last().map_or(0.0, |r| r.t_s);
            let label = if self.plots.paused { "Resume" } else { "Pause" };
            if ui
                .button(label)
                .on_hover_text("Paused: drag to pan, scroll or ctrl-scroll to zoom (Space)")
                .clicked()
            {
                let paused = !self.plots.paused;
                self.plots.set_paused(paused, now);
            }
            ui.label("window");
            for (w, label) in crate::settings::PLOT_WINDOWS {
                ui.selectable_value(&mut self.settings.window_s, w, label);
            }
            if ui.button("Clear").clicked() {
                self.history.clear();
            }
            ui.separator();
            for (name, shown) in crate::plots::PLOT_NAMES
                .iter()
                .zip(&mut self.settings.plots_shown)
            {
                ui.toggle_value(shown, *name);
            }
        });
    }

    fn take_screenshot_if_due(&mut self, ctx: &egui::Context) {
        let Some(plan) = &self.options.screenshot else {
            return;
        };
        if self.screenshot_requested || ctx.input(|i| i.time) < plan.after_s {
            return;
        }
        self.screenshot_requested = true;
        let plan = plan.clone();
        let close = ctx.clone();
        ctx.request_screenshot(move |image| {
            let outcome = save_png(&image, &plan.path);
            *plan.outcome.lock().unwrap_or_else(PoisonError::into_inner) = Some(outcome);
            close.send_viewport_cmd(egui::ViewportCommand::Close);
            close.request_repaint();
        });
    }
}

fn save_png(image: &egui::ColorImage, path: &std::path::Path) -> Result<(), String> {
    let [w, h] = image.size;
    let bytes: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_array()).collect();
    let (Ok(w), Ok(h)) = (u32::try_from(w), u32::try_from(h)) else {
        return Err("screenshot too large".to_owned());
    };
    let Some(rgba) = image::RgbaImage::from_raw(w, h, bytes) else {
        return Err("screenshot of inconsistent size".to_owned());
    };
    rgba.save(path)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// Two boxes (θx, θy) in degrees after the label "`what`, °", each named
/// for screen readers and tests ("amplitude θx, °").
fn pair_ui(ui: &mut egui::Ui, what: &str, v: &mut [f64; 2], speed: f64) {
    ui.label(format!("{what}, °"));
    ui.horizontal(|ui| {
        for (value, axis) in v.iter_mut().zip(["x", "y"]) {
            ui.add(
                egui::DragValue::new(value)
                    .speed(speed)
                    .prefix(format!("{axis} ")),
            )
            .accessible_name(format!("{what} θ{axis}, °"));
        }
    });
    ui.end_row();
}

/// `text` in at most `rows` lines (elided beyond, the whole on hover), in
/// a space `rows` lines high whether there is a text or not.
fn reserved_rows_ui(ui: &mut egui::Ui, rows: usize, text: Option<&str>, color: Color32) {
    let font = egui::TextStyle::Body.resolve(ui.style());
    // As high as a text of that many lines is laid out.
    let lines = vec!["–"; rows.max(1)].join("\n");
    let height = ui
        .fonts_mut(|f| f.layout_no_wrap(lines, font.clone(), color))
        .size()
        .y;
    ui.vertical(|ui| {
        ui.set_min_height(height);
        if let Some(text) = text {
            let mut job =
                egui::text::LayoutJob::simple(text.to_owned(), font, color, ui.available_width());
            job.wrap.max_rows = rows;
            ui.add(egui::Label::new(job).wrap());
        }
    });
}

/// Amber: something to look at.
const AMBER: Color32 = Color32::from_rgb(230, 160, 40);

/// Colour of the GUI's word for the run.
pub fn word_color(word: RunWord) -> Color32 {
    state_color(match word {
        RunWord::Booting => SessionState::Booting,
        RunWord::Idle => SessionState::Ready,
        RunWord::Running | RunWord::Calibrating => SessionState::Running,
        RunWord::Stopped => SessionState::Holding,
        RunWord::EStopped => SessionState::EStopped,
        RunWord::Faulted => SessionState::Faulted,
    })
}

/// Whether a value this old (s; `None`: of unknown age) is older than a cycle.
fn is_stale(age_s: Option<f64>) -> bool {
    // A value of the last cycle is one period old when the snapshot is
    // taken, at the next SYNC.
    age_s.is_none_or(|a| a > 1.5 * SYNC_PERIOD_S)
}

/// A stale value's age in words.
fn age_words(age_s: Option<f64>) -> String {
    match age_s {
        Some(a) if a < 1.0 => format!("{:.0} ms ago", a * 1e3),
        Some(a) => format!("{a:.1} s ago"),
        None => "age unknown".to_owned(),
    }
}

/// Colour of a session state.
pub fn state_color(state: SessionState) -> Color32 {
    match state {
        SessionState::Running => Color32::from_rgb(60, 190, 90),
        SessionState::Holding => Color32::from_rgb(90, 150, 230),
        SessionState::Booting | SessionState::Ready => Color32::GRAY,
        SessionState::EStopped | SessionState::Faulted => Color32::from_rgb(230, 60, 60),
    }
}

/// Colour and word of a node's health.
pub fn health_style(health: Health) -> (Color32, &'static str) {
    match health {
        Health::Ok => (Color32::from_rgb(60, 190, 90), "OK"),
        Health::Warning => (Color32::from_rgb(230, 170, 40), "WARN"),
        Health::Fault => (Color32::from_rgb(230, 60, 60), "FAULT"),
        Health::Unknown => (Color32::GRAY, "–"),
    }
}

impl eframe::App for PamrigApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let began = Instant::now();
        let ctx = ui.ctx().clone();
        self.refresh();
        if ctx.input(|i| i.key_pressed(Key::Escape)) {
            self.estop();
        }
        if ctx.input(|i| i.key_pressed(Key::Space)) && !ctx.egui_wants_keyboard_input() {
            let now = self.history.last().map_or(0.0, |r| r.t_s);
            let paused = !self.plots.paused;
            self.plots.set_paused(paused, now);
        }
        if self.start_pending && self.snapshot.state == SessionState::Ready {
            self.start_pending = false;
            self.start();
        }
        egui::Panel::top("connection").show(ui, |ui| self.connection_bar_ui(ui));
        // The one-line status, for a reader of the accessibility tree as much as for a person.
        egui::Panel::bottom("status").show(ui, |ui| {
            ui.add(egui::Label::new(RichText::new(self.status.line()).monospace()).truncate());
        });
        egui::Panel::left("controls")
            .resizable(true)
            .default_size(330.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    self.controls_ui(ui);
                    ui.separator();
                    egui::CollapsingHeader::new("Gains")
                        .default_open(true)
                        .show(ui, |ui| {
                            if let Some(config) = self.gains.ui(ui) {
                                self.settings.config_toml = toml::to_string(&config).ok();
                                self.live.send(Command::SetConfig(Box::new(config)));
                            }
                        });
                    if let Some(sim) = &self.snapshot.sim {
                        egui::CollapsingHeader::new("Simulated rig")
                            .default_open(true)
                            .show(ui, |ui| {
                                if let Some(overrides) = self.sim.ui(ui, sim) {
                                    self.live.send(Command::SimFaults(overrides));
                                }
                            });
                    }
                    egui::CollapsingHeader::new("Faults")
                        .default_open(true)
                        .show(ui, |ui| {
                            if self.snapshot.faults.is_empty() {
                                ui.label("none");
                            }
                            for f in self.snapshot.faults.iter().take(12) {
                                let text = if f.count > 1 {
                                    format!(
                                        "{} ×{}, {:.1}–{:.1} s",
                                        f.fault, f.count, f.first_s, f.last_s
                                    )
                                } else {
                                    f.fault.clone()
                                };
                                ui.label(RichText::new(text).small());
                            }
                        });
                    egui::CollapsingHeader::new("Calibration")
                        .default_open(false)
                        .show(ui, |ui| {
                            self.calibration.ui(ui, &self.snapshot, &self.live);
                        });
                });
            });
        egui::CentralPanel::default().show(ui, |ui| {
            self.nodes_ui(ui);
            ui.separator();
            self.posture_ui(ui);
            ui.separator();
            self.plot_toolbar_ui(ui);
            let bounds = self.snapshot.beta_bounds;
            let dc2 = self.snapshot.builtin;
            self.plots.ui(
                ui,
                &self.history,
                self.settings.window_s,
                bounds,
                dc2,
                self.settings.plots_shown,
            );
        });
        self.nodes.ui(&ctx, &self.live);
        self.take_screenshot_if_due(&ctx);
        if let Some(file) = &mut self.status_file {
            let text = crate::status_file::contents(
                &self.status,
                self.snapshot.recording.as_deref(),
                self.snapshot
                    .run
                    .as_ref()
                    .map(|r| crate::status_file::RunProgress {
                        t_s: r.t_s,
                        settling: r.settling,
                    }),
                &self.buttons,
                ctx.pixels_per_point(),
            );
            // The window goes on without it: said once, on the terminal.
            if let Some(why) = file.update(text) {
                eprintln!("{why}");
            }
        }
        let ms = began.elapsed().as_secs_f64() * 1e3;
        self.ui_time_ms += (ms - self.ui_time_ms) * 0.05;
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, SETTINGS_KEY, &self.settings);
    }

    fn on_exit(&mut self) {
        if let Some(thread) = self.thread.take() {
            thread.shutdown();
        }
    }
}

/// The controller's name as the paper writes it.
pub fn kind_name(kind: ControllerKind) -> &'static str {
    match kind {
        ControllerKind::Diarc => "DIARC",
        ControllerKind::Darc => "DARC",
    }
}

/// The SYNC timing in the connection bar: p99 and max of the release error,
/// overruns; amber when a cycle overran or a slot went without SYNC.
fn sync_timing_label(ui: &mut egui::Ui, t: &pamrig_experiment::view::SyncTimingReport) {
    let j = &t.sync_jitter_us;
    let text = RichText::new(format!(
        "SYNC p99 {:.0} µs  max {:.1} ms  overruns {}",
        j.p99,
        j.max * 1e-3,
        t.overruns
    ));
    let text = if t.overruns > 0 || t.missed_slots > 0 {
        text.color(Color32::from_rgb(230, 160, 40))
    } else {
        text
    };
    ui.label(text).on_hover_text(t.summary());
}
