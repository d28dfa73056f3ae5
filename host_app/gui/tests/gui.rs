//! The GUI driven through its real widgets (egui_kittest), the control loop stepped in lockstep beside it.
//!
//! The behaviour is read from egui's widget tree and the painted shapes, so
//! these tests need no GPU. The `*_snapshot` tests render with wgpu and are
//! ignored: they need a Vulkan driver (mesa's lavapipe), and `.ci/run` runs
//! them with `--ignored`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use egui::{Key, Modifiers};
use egui_kittest::kittest::{NodeT as _, Queryable};
use egui_kittest::{Harness, SnapshotOptions};
use pamrig_control::config::ControllerConfig;
use pamrig_experiment::live::CalibrationSnapshot;
use pamrig_experiment::live::{LiveLoop, LiveOptions, SYNC_PERIOD_S, Source};
use pamrig_experiment::stepper::Nominal;
use pamrig_experiment::view::{ControllerKind, NominalFile, PlanSettings, Trajectory};
use pamrig_gui::{AppOptions, PamrigApp};
use pamrig_protocol::NmtState;
use pamrig_session::{BuiltinRig, SessionState};
use pamrig_sim::PlantFile;

struct Rig<'a> {
    live: LiveLoop,
    ui: Harness<'a, PamrigApp>,
}

impl Rig<'_> {
    /// The GUI on the default built-in rig, nodes booted.
    fn new() -> Self {
        let plant = PlantFile::ideal_plant().unwrap();
        Self::on(BuiltinRig::new(&plant, SYNC_PERIOD_S))
    }

    /// The GUI on `link`, the default plant's rig, nodes booted.
    fn on(link: BuiltinRig) -> Self {
        Self::with(link, 1480.0, false)
    }

    /// The GUI `width` points wide on `link`, the frame time shown or not, nodes booted.
    fn with(link: BuiltinRig, width: f32, show_frame_time: bool) -> Self {
        let plant = PlantFile::ideal_plant().unwrap();
        let options = LiveOptions {
            source: Source::Builtin,
            plant: plant.clone(),
            nominal: None,
            nominal_name: None,
            config: ControllerConfig::paper().unwrap(),
        };
        let (mut live, handle) = LiveLoop::on_link(link.into(), &options);
        live.run_cycles(50).unwrap();
        let app_options = AppOptions {
            geometry: plant.nominal.geometry.clone(),
            start_at_once: false,
            screenshot: None,
            config_from_file: true,
            show_frame_time,
            close_on: None,
            status_file: None,
        };
        let ui = Harness::builder()
            .with_size(egui::vec2(width, 920.0))
            .build_eframe(move |_cc| {
                PamrigApp::new(handle, None, app_options, None)
                    .with_calibration_plan(short_calibration_plan())
            });
        let mut rig = Rig { live, ui };
        rig.frame();
        // The node table reads each node's identity once it is heard.
        for node in 1..=3 {
            rig.until_sdo_done(node);
        }
        rig
    }

    /// One GUI frame: what was clicked is sent, what the loop published is drawn.
    fn frame(&mut self) {
        self.ui.step();
    }

    /// One more frame with nothing new: egui sizes some things (a plot's
    /// axes) from what the frame before drew, as a window does at 60 frames
    /// a second.
    fn settle_layout(&mut self) {
        self.frame();
    }

    /// `seconds` of the rig in lockstep, then a frame.
    fn run_s(&mut self, seconds: f64) {
        self.live
            .run_cycles((seconds / SYNC_PERIOD_S).round() as u64)
            .unwrap();
        self.frame();
    }

    fn click(&mut self, label: &str) {
        self.ui.get_by_label(label).click();
        self.frame();
    }

    /// Clicks the widget labelled `label` as a screen reader does: it may
    /// be below the fold of the left panel.
    fn press(&mut self, label: &str) {
        let node = self.ui.get_by_label(label);
        node.click_accesskit();
        self.frame();
    }

    fn rig_nmt(&self) -> Vec<NmtState> {
        self.live
            .sim()
            .unwrap()
            .with(|rig| rig.nodes().iter().map(|n| n.nmt_state()).collect())
    }

    fn node_label(&self, id: u8) -> String {
        let prefix = format!("node {id} ·");
        let node = self.ui.get_by_label_contains(&prefix);
        node.value().unwrap_or_default()
    }

    /// Every text painted in the last frame, and where, in points.
    fn painted_texts(&self) -> Vec<(String, egui::Rect)> {
        self.painted()
            .into_iter()
            .map(|(text, rect, _)| (text, rect))
            .collect()
    }

    /// Every text painted in the last frame, where (in points, within its
    /// clip rect) and in which colour (its first section's).
    fn painted(&self) -> Vec<(String, egui::Rect, egui::Color32)> {
        fn walk(
            shape: &egui::Shape,
            clip: egui::Rect,
            out: &mut Vec<(String, egui::Rect, egui::Color32)>,
        ) {
            match shape {
                egui::Shape::Text(t) => {
                    let color = t
                        .galley
                        .job
                        .sections
                        .first()
                        .map(|s| s.format.color)
                        .filter(|c| *c != egui::Color32::PLACEHOLDER)
                        .unwrap_or(t.fallback_color);
                    let color = t.override_text_color.unwrap_or(color);
                    let rect = t.visual_bounding_rect().intersect(clip);
                    if rect.is_positive() {
                        out.push((t.galley.text().to_owned(), rect, color));
                    }
                }
                egui::Shape::Vec(shapes) => shapes.iter().for_each(|s| walk(s, clip, out)),
                _ => {}
            }
        }
        let mut out = Vec::new();
        for clipped in &self.ui.output().shapes {
            walk(&clipped.shape, clipped.clip_rect, &mut out);
        }
        out
    }

    /// Every text painted in the last frame with its (first section's) font
    /// size, points.
    fn painted_sizes(&self) -> Vec<(String, f32)> {
        fn walk(shape: &egui::Shape, out: &mut Vec<(String, f32)>) {
            match shape {
                egui::Shape::Text(t) => {
                    // A label's text is one section.
                    if let Some(s) = t.galley.job.sections.first() {
                        out.push((t.galley.text().to_owned(), s.format.font_id.size));
                    }
                }
                egui::Shape::Vec(shapes) => shapes.iter().for_each(|s| walk(s, out)),
                _ => {}
            }
        }
        let mut out = Vec::new();
        for clipped in &self.ui.output().shapes {
            walk(&clipped.shape, &mut out);
        }
        out
    }

    /// The one-line status the app shows.
    fn status_line(&self) -> String {
        let line = self.ui.get_by_label_contains("state: ");
        line.value().unwrap_or_default()
    }

    /// The run clock of the connection bar ("t 12.3 s"), s.
    fn clock_s(&self) -> f64 {
        let clocks: Vec<f64> = self
            .ui
            .query_all_by(|n| {
                n.role() == egui::accesskit::Role::Label
                    && n.value()
                        .as_deref()
                        .and_then(|v| {
                            v.strip_prefix("t ")?
                                .strip_suffix(" s")?
                                .parse::<f64>()
                                .ok()
                        })
                        .is_some()
            })
            .map(|n| {
                let v = n.value().unwrap_or_default();
                v[2..v.len() - 2].parse().unwrap()
            })
            .collect();
        assert_eq!(clocks.len(), 1, "{clocks:?}");
        clocks[0]
    }

    fn is_enabled(&self, label: &str) -> bool {
        !self.ui.get_by_label(label).accesskit_node().is_disabled()
    }

    /// Replaces the text of the field labelled `label`.
    fn type_into(&mut self, label: &str, text: &str) {
        self.ui.get_by_label(label).focus();
        self.frame();
        self.ui.key_press_modifiers(Modifiers::COMMAND, Key::A);
        self.frame();
        self.ui.get_by_label(label).type_text(text);
        self.frame();
        // Widgets drawn before the field see the new text in the next frame.
        self.frame();
    }
}

/// A calibration plan of a minute or so of simulated time (the full one is ten).
fn short_calibration_plan() -> PlanSettings {
    PlanSettings {
        null_space_pa: vec![1.5e5, 3.0e5],
        rings: vec![(2.5, 3)],
        ramp_speeds_deg_s: vec![2.0, 4.0],
        ..PlanSettings::default()
    }
}

fn snapshot_options() -> SnapshotOptions {
    // Mesa's software Vulkan renders the same run after run: each pixel may
    // differ by kittest's default colour tolerance, none beyond it (a changed
    // digit in a gains field is 14 pixels).
    SnapshotOptions::new().threshold(0.6).max_failed_pixels(0)
}

/// Started, held until settled, then 4 s into the sine: on it.
fn running_sine() -> Rig<'static> {
    let mut rig = Rig::new();
    assert_eq!(rig.ui.state().snapshot().state, SessionState::Ready);
    rig.click("Start");
    rig.run_s(1.0);
    assert!(
        rig.ui
            .query_all_by_label_contains("settling")
            .next()
            .is_some()
    );
    // The hold ends once the platform has settled (7 s or so on this plant);
    // 4 s of the paper's 15 s sine later θ_d is near (3°, 5°).
    for _ in 0..30 {
        let run = rig.ui.state().snapshot().run.clone().unwrap();
        if !run.settling && run.t_s >= 4.0 {
            break;
        }
        rig.run_s(0.5);
    }
    let app = rig.ui.state();
    assert_eq!(app.snapshot().state, SessionState::Running);
    let last = *app.history().last().unwrap();
    let theta = last.theta_rad.map(f64::to_degrees);
    let theta_d = last.theta_d_rad.map(f64::to_degrees);
    assert!(theta_d[0] > 2.5 && theta_d[1] > 4.5, "θ_d = {theta_d:?}");
    for k in 0..2 {
        assert!(
            (theta[k] - theta_d[k]).abs() < 0.5,
            "axis {k}: θ = {theta:?}, θ_d = {theta_d:?}"
        );
    }
    assert!(rig.ui.query_by_label("RUNNING").is_some());
    let indexes = &app.snapshot().run.as_ref().unwrap().indexes;
    assert!(indexes.samples > 1000);
    rig
}

#[test]
fn start_makes_the_posture_follow_the_sine() {
    running_sine();
}

/// The θy–θx plane labels at least three ticks on each axis (egui_plot's
/// own left it the one "0"), and its legend sits under it, off the data.
#[test]
fn the_theta_plane_has_ticks_on_both_axes_and_its_legend_under_it() {
    let mut rig = running_sine();
    rig.settle_layout();
    let texts = rig.painted_texts();
    let find = |label: &str| {
        texts
            .iter()
            .find(|(t, _)| t == label)
            .map(|(_, r)| *r)
            .unwrap_or_else(|| panic!("no {label:?} painted: {texts:?}"))
    };
    let (x_name, y_name) = (find("θx, °"), find("θy, °"));
    // The plane: right of its y axis' name, above its x axis' name.
    let plane = egui::Rect::from_min_max(
        egui::pos2(y_name.right(), x_name.top() - 240.0),
        egui::pos2(y_name.right() + 240.0, x_name.top()),
    );
    let numbers = |keep: &dyn Fn(&egui::Rect) -> bool| -> Vec<f64> {
        let mut v: Vec<f64> = texts
            .iter()
            .filter(|(_, r)| keep(r))
            .filter_map(|(t, _)| t.parse().ok())
            .collect();
        v.dedup();
        v
    };
    // x ticks: just above the x axis' name; y ticks: just right of the y axis' name.
    let x_ticks = numbers(&|r| {
        r.bottom() <= x_name.top() + 1.0
            && r.top() >= x_name.top() - 24.0
            && plane.x_range().contains(r.center().x)
    });
    let y_ticks = numbers(&|r| {
        r.left() >= y_name.right() - 1.0
            && r.left() <= y_name.right() + 30.0
            && plane.y_range().contains(r.center().y)
    });
    assert!(x_ticks.len() >= 3, "x ticks {x_ticks:?} in {texts:?}");
    assert!(y_ticks.len() >= 3, "y ticks {y_ticks:?} in {texts:?}");
    assert!(x_ticks.iter().any(|v| *v != 0.0) && y_ticks.iter().any(|v| *v != 0.0));
    let (actual, desired) = (find("actual θ"), find("desired θ_d"));
    for legend in [actual, desired] {
        assert!(
            legend.top() >= x_name.bottom() - 1.0,
            "{legend:?} above {x_name:?}"
        );
    }
}

/// Each time plot's title in view is at least 12 points; θ and its
/// desired θ_d have legend entries in different colours, beside the title
/// (outside the plot).
#[test]
fn plot_titles_are_readable_and_desired_traces_have_their_own_colour() {
    let mut rig = running_sine();
    rig.settle_layout();
    let sizes = rig.painted_sizes();
    for title in ["θ and θ_d, °", "error z1 = θ − θ_d, °"] {
        let size = sizes
            .iter()
            .find(|(t, _)| t == title)
            .map(|(_, s)| *s)
            .unwrap_or_else(|| panic!("no title {title:?}"));
        assert!(size >= 12.0, "{title}: {size} pt");
    }
    let painted = rig.painted();
    let entry = |name: &str| {
        painted
            .iter()
            .find(|(t, _, _)| t == name)
            .map(|(_, r, c)| (*r, *c))
            .unwrap_or_else(|| panic!("no legend entry {name:?}"))
    };
    let theta_title = rig.ui.get_by_label("θ and θ_d, °").rect();
    for (actual, desired) in [("θx", "θx_d"), ("θy", "θy_d")] {
        let (a_rect, a) = entry(actual);
        let (d_rect, d) = entry(desired);
        assert_ne!(a, d, "{actual} and {desired} share a colour");
        for r in [a_rect, d_rect] {
            assert!(
                r.left() > theta_title.right() && r.center().y < theta_title.bottom() + 2.0,
                "{actual}/{desired} legend at {r:?}, title at {theta_title:?}"
            );
        }
    }
}

#[test]
#[ignore = "renders with wgpu: needs a Vulkan driver (mesa's lavapipe); .ci/run runs it"]
fn running_sine_snapshot() {
    let mut rig = running_sine();
    rig.settle_layout();
    rig.ui
        .snapshot_options("gui_running_sine", &snapshot_options());
}

#[test]
fn the_error_plot_reads_its_small_values_and_units() {
    let mut rig = Rig::new();
    rig.click("Start");
    // Past the settle by more than the plots' window: only the sine's
    // fraction-of-a-degree tracking error is in view. A frame a second, so
    // that no row overflows the loop's channel to the GUI.
    for _ in 0..30 {
        rig.run_s(1.0);
    }
    let last = *rig.ui.state().history().last().unwrap();
    assert!(
        last.error_rad.iter().all(|e| e.to_degrees().abs() < 0.5),
        "{:?}",
        last.error_rad
    );
    // The texts painted between the error plot's title and the next plot's.
    let top = rig.ui.get_by_label("error z1 = θ − θ_d, °").rect();
    let next = rig
        .ui
        .get_by_label("disturbance estimate d_c1 (host), N·m")
        .rect();
    let texts: Vec<String> = rig
        .painted_texts()
        .into_iter()
        .filter(|(_, r)| {
            r.right() > top.left() && r.top() > top.bottom() && r.bottom() < next.top()
        })
        .map(|(t, _)| t)
        .collect();
    let y_ticks: Vec<f64> = texts.iter().filter_map(|t| t.parse().ok()).collect();
    assert!(y_ticks.len() >= 2, "{texts:?}");
    assert!(
        y_ticks.iter().any(|v| *v != 0.0 && v.abs() < 1.0),
        "{texts:?}"
    );
    assert!(
        texts.iter().any(|t| t == "°"),
        "no unit on the y axis: {texts:?}"
    );
    let x_ticks = texts
        .iter()
        .filter_map(|t| t.strip_suffix(" s")?.parse::<f64>().ok())
        .count();
    assert!(x_ticks >= 2, "{texts:?}");
}

#[test]
fn the_estop_button_sends_every_node_to_its_safe_state() {
    let mut rig = Rig::new();
    rig.click("Start");
    rig.run_s(1.5);
    assert_eq!(rig.rig_nmt(), vec![NmtState::Operational; 3]);
    rig.click("E-STOP");
    rig.run_s(0.1);
    assert_eq!(rig.rig_nmt(), vec![NmtState::Stopped; 3]);
    assert_eq!(rig.ui.state().snapshot().state, SessionState::EStopped);
    assert!(rig.ui.query_by_label("E-STOPPED").is_some());
}

#[test]
fn the_escape_key_is_an_estop() {
    let mut rig = Rig::new();
    rig.click("Start");
    rig.run_s(1.0);
    rig.ui.key_press(Key::Escape);
    rig.frame();
    rig.run_s(0.1);
    assert_eq!(rig.rig_nmt(), vec![NmtState::Stopped; 3]);
}

/// Node 2 silenced in the settle.
fn silenced_node() -> Rig<'static> {
    let mut rig = Rig::new();
    rig.click("Start");
    // In the settle, past the valves' saturation while the pressures leave
    // the rig's initial 200 kPa (a warning).
    rig.run_s(2.5);
    assert!(rig.node_label(2).contains("OK"), "{}", rig.node_label(2));
    rig.click("silence node 2");
    rig.run_s(0.5);
    assert!(rig.node_label(2).contains("FAULT"), "{}", rig.node_label(2));
    // The others are not faulty, but not controlled either: amber, with why.
    for id in [1, 3] {
        assert!(
            rig.node_label(id).contains("WARN"),
            "{}",
            rig.node_label(id)
        );
    }
    assert_eq!(rig.ui.query_all_by_label("stopped by a fault").count(), 2);
    assert_eq!(rig.ui.state().snapshot().state, SessionState::Faulted);
    rig
}

#[test]
fn a_silenced_node_is_shown_faulted() {
    silenced_node();
}

#[test]
#[ignore = "renders with wgpu: needs a Vulkan driver (mesa's lavapipe); .ci/run runs it"]
fn silenced_node_snapshot() {
    let mut rig = silenced_node();
    rig.settle_layout();
    rig.ui
        .snapshot_options("gui_silenced_node", &snapshot_options());
}

#[test]
fn invalid_gains_are_refused_and_valid_ones_applied_between_cycles() {
    let mut rig = Rig::new();
    rig.click("Start");
    rig.run_s(0.2);
    rig.type_into("K2 θx, N·m·s/rad", "-5");
    rig.click("Apply gains");
    let refused = rig.ui.get_by_label_contains("refused:");
    let text = refused.value().unwrap_or_default();
    assert!(
        text.contains("gains.k2[0]") && text.contains("positive"),
        "{text}"
    );
    rig.run_s(0.1);
    let gains = |rig: &Rig| {
        let c = rig.live.controller().unwrap().config();
        (c.gains.k2[0], rig.ui.state().snapshot().config.gains.k2[0])
    };
    assert_eq!(gains(&rig), (30.0, 30.0));
    rig.type_into("K2 θx, N·m·s/rad", "40");
    rig.click("Apply gains");
    assert!(rig.ui.query_by_label_contains("refused:").is_none());
    rig.run_s(0.1);
    assert_eq!(gains(&rig), (40.0, 40.0));
    assert_eq!(rig.ui.state().snapshot().state, SessionState::Running);
}

/// 20 s into the run, only the β_t plots shown.
fn beta_plots() -> Rig<'static> {
    let mut rig = Rig::new();
    rig.click("Start");
    rig.run_s(20.0);
    let bounds = rig.ui.state().snapshot().beta_bounds.unwrap();
    let last = rig.ui.state().history().last().unwrap().beta;
    for k in 0..8 {
        assert!(
            bounds[k][0] < 0.0 && 0.0 < bounds[k][1],
            "{k}: {:?}",
            bounds[k]
        );
        assert!(
            bounds[k][0] <= last[k] && last[k] <= bounds[k][1],
            "{k}: {} outside {:?}",
            last[k],
            bounds[k]
        );
    }
    // The friction correction is on its way up: the truth has twice the nominal
    // friction (+34 N at p̄); 17 s into the sine the estimate is at 13 N.
    assert!(last[6] > 5.0, "friction level {} N", last[6]);
    // Only the β_t plots, so they fill the window.
    for name in ["θ", "error", "d_c1", "d_c2", "pressure", "duty"] {
        // The toolbar's toggle is the last widget of that name (the node table has a "duty" column).
        rig.ui.get_all_by_label(name).last().unwrap().click();
        rig.frame();
    }
    for title in ["d_t0", "ΔA", "ΔF_r", "friction correction"] {
        assert!(
            rig.ui.query_all_by_label_contains(title).next().is_some(),
            "no β_t plot titled {title}"
        );
    }
    rig
}

#[test]
fn the_beta_plots_show_each_estimate_against_its_bounds() {
    beta_plots();
}

#[test]
#[ignore = "renders with wgpu: needs a Vulkan driver (mesa's lavapipe); .ci/run runs it"]
fn beta_plots_snapshot() {
    let mut rig = beta_plots();
    rig.settle_layout();
    rig.ui
        .snapshot_options("gui_beta_plots", &snapshot_options());
}

#[test]
fn foreign_frames_show_in_the_connection_bar_and_recurring_faults_once_with_a_count() {
    let mut rig = Rig::new();
    rig.click("Start");
    rig.run_s(0.5);
    assert!(rig.ui.query_by_label_contains("foreign frames").is_none());
    {
        use socketcan::EmbeddedFrame as _;
        let bus = rig.live.sim().unwrap().bus();
        let sync = socketcan::StandardId::new(0x080).unwrap();
        for _ in 0..5 {
            bus.inject(socketcan::CanAnyFrame::Normal(
                socketcan::CanDataFrame::new(sync, &[9]).unwrap(),
            ));
        }
    }
    rig.run_s(0.1);
    rig.ui.get_by_label("foreign frames 5");
    rig.ui.get_by_label_contains(
        "another transmitter sends SYNC (0x080), an identifier of the host ×5",
    );
    assert_eq!(rig.ui.state().snapshot().state, SessionState::Running);
}

#[test]
fn a_rig_paced_on_the_wall_clock_shows_its_sync_timing_in_the_connection_bar() {
    // In lockstep there is no wall clock to keep, and nothing is shown.
    let rig = Rig::new();
    assert!(rig.ui.query_by_label_contains("SYNC p99").is_none());
    let plant = PlantFile::ideal_plant().unwrap();
    let period = std::time::Duration::from_secs_f64(SYNC_PERIOD_S);
    let paced = BuiltinRig::new(&plant, SYNC_PERIOD_S).paced(pamrig_timing::pacing::Pacer::new(
        period,
        std::time::Duration::ZERO,
    ));
    let mut rig = Rig::on(paced);
    rig.run_s(0.2);
    rig.ui.get_by_label_contains("SYNC p99");
    rig.ui.get_by_label_contains("overruns");
    let snapshot = rig.ui.state().snapshot();
    let timing = snapshot.sync_timing.unwrap();
    // Booting (50 steps), the identity reads and 0.2 s (100): every SYNC
    // was paced and counted.
    let steps = rig.live.cycles();
    assert!(steps >= 150, "{steps}");
    assert!(
        (steps..=steps + 2).contains(&timing.syncs),
        "{steps}: {timing:?}"
    );
    assert_eq!(timing.period_us, 2000.0);
}

/// The node-settings window open on `node`'s page.
fn node_settings(node: u8) -> Rig<'static> {
    let mut rig = Rig::new();
    rig.click("Node settings");
    // A new window is measured in its first frame and shown in the next.
    rig.frame();
    rig.click(&format!("Node {node}"));
    rig
}

impl Rig<'_> {
    /// Cycles in lockstep, a frame after every five, until the window has
    /// every SDO outcome for `node`; returns the cycles run.
    fn until_sdo_done(&mut self, node: u8) -> u64 {
        let mut cycles = 0;
        while self.ui.state().node_panel().pending(node) > 0 {
            assert!(cycles < 2_000, "SDO transfers to node {node} never ended");
            self.live.run_cycles(5).unwrap();
            cycles += 5;
            self.frame();
        }
        self.frame();
        cycles
    }

    fn node_value(&self, node: u8, name: &str) -> Option<String> {
        self.ui
            .state()
            .node_panel()
            .value(node, name)
            .map(|v| v.unwrap_or_else(|e| format!("failed: {e}")))
    }

    fn rig_k3(&self, node: usize) -> f32 {
        self.live
            .sim()
            .unwrap()
            .with(|rig| rig.nodes()[node - 1].config().gains.k3_per_s)
    }
}

#[test]
fn read_all_shows_node_2s_k3_at_its_default_during_a_run_without_a_missed_sample() {
    let mut rig = node_settings(2);
    rig.click("Start");
    rig.run_s(1.0);
    assert_eq!(rig.ui.state().snapshot().state, SessionState::Running);
    let missed = rig.live.session().stats().missed_samples;
    rig.click("Read all");
    let waited = rig.until_sdo_done(2);
    let k3 = pamrig_protocol::od::by_name("pressure_loop.k3").unwrap();
    let pamrig_protocol::od::DefaultValue::Number(default) = k3.default else {
        panic!("K3 has a number as default");
    };
    let shown = format!("{default} {}", k3.unit);
    assert_eq!(rig.node_value(2, "pressure_loop.k3"), Some(shown.clone()));
    // On the screen: the value with its unit in K3's row, its field holding the number.
    let field = rig.ui.get_by_label("pressure_loop.k3");
    assert_eq!(field.value().unwrap_or_default(), format!("{default}"));
    let row = field.rect();
    assert!(
        rig.ui
            .query_all_by_label(&shown)
            .any(|n| n.rect().center().y > row.top() && n.rect().center().y < row.bottom()),
        "no {shown:?} in K3's row"
    );
    let panel = rig.ui.state().node_panel();
    for e in &pamrig_protocol::od::DICTIONARY {
        let v = rig.node_value(2, e.name).unwrap();
        assert!(!v.starts_with("failed"), "{}: {v}", e.name);
    }
    let cycles = panel.read_all_cycles(2).unwrap();
    let missed_during = rig.live.session().stats().missed_samples - missed;
    eprintln!(
        "Read all: {} entries in {cycles} loop cycles ({waited} cycles stepped), {missed_during} missed samples",
        pamrig_protocol::od::DICTIONARY.len()
    );
    assert_eq!(missed_during, 0);
    assert!(cycles <= 30, "{cycles} cycles");
    rig.ui
        .get_by_label_contains(&format!("entries in {cycles} cycles"));
    assert_eq!(rig.ui.state().snapshot().state, SessionState::Running);
}

#[test]
fn an_out_of_range_k3_is_refused_in_words_and_not_written_and_a_valid_one_is_read_back() {
    let mut rig = node_settings(2);
    rig.click("Read all");
    rig.until_sdo_done(2);
    rig.type_into("pressure_loop.k3", "500");
    rig.ui
        .get_by_label("refused: 500 is above the largest value 100 1/s");
    assert!(rig.ui.get_by_label("Write").accesskit_node().is_disabled());
    rig.click("Write");
    rig.until_sdo_done(2);
    rig.run_s(0.1);
    assert_eq!(rig.rig_k3(2), 5.0, "nothing was written");
    rig.type_into("pressure_loop.k3", "abc");
    rig.ui.get_by_label("refused: \"abc\" is not a number");
    rig.type_into("pressure_loop.k3", "7.5");
    assert!(!rig.ui.get_by_label("Write").accesskit_node().is_disabled());
    rig.click("Write");
    rig.until_sdo_done(2);
    assert_eq!(rig.rig_k3(2), 7.5);
    assert_eq!(rig.rig_k3(1), 5.0);
    assert_eq!(rig.node_value(2, "pressure_loop.k3").unwrap(), "7.5 1/s");
    rig.ui.get_by_label("pressure_loop.k3: wrote 7.5");
}

#[test]
fn a_critical_write_during_a_run_shows_the_abort_code_and_its_meaning() {
    let mut rig = node_settings(2);
    rig.click("Start");
    rig.run_s(0.5);
    rig.type_into("filter", "watchdog");
    rig.click("Read all");
    rig.until_sdo_done(2);
    rig.type_into("watchdog.cycles", "3");
    rig.click("Write");
    rig.until_sdo_done(2);
    rig.ui.get_by_label(
        "watchdog.cycles: write refused, SDO abort 0x08000022: data cannot be transferred \
         or stored because of the present device state",
    );
    assert_eq!(rig.node_value(2, "watchdog.cycles").unwrap(), "10");
    assert_eq!(rig.ui.state().snapshot().state, SessionState::Running);
}

#[test]
fn the_node_table_shows_each_nodes_firmware_and_serial_read_by_sdo() {
    let rig = Rig::new();
    // Each simulated node's serial is drawn from the plant's seed.
    let serials = pamrig_sim::rig::node_serials(PlantFile::ideal_plant().unwrap().seed);
    for (node, serial) in (1..=3).zip(serials) {
        assert_eq!(
            rig.ui.state().node_panel().plain(node, "software_version"),
            Some(env!("CARGO_PKG_VERSION"))
        );
        assert_eq!(
            rig.ui.state().node_panel().plain(node, "identity.serial"),
            Some(serial.to_string().as_str())
        );
    }
    rig.ui.get_by_label("firmware");
    rig.ui.get_by_label("serial");
    // The table writes the serial in hex, as `pamrig node list` does.
    for serial in serials {
        rig.ui.get_by_label(&format!("0x{serial:08X}"));
    }
}

#[test]
fn save_and_restore_show_what_the_node_did() {
    let mut rig = node_settings(3);
    rig.click("Save");
    rig.until_sdo_done(3);
    rig.ui
        .get_by_label("node 3: stored: a node reset keeps the present configuration");
    rig.click("Restore defaults");
    rig.until_sdo_done(3);
    rig.ui
        .get_by_label("node 3: the defaults come back at the next node reset");
}

#[test]
fn a_silent_node_times_out_in_words_and_the_rest_of_read_all_is_not_sent() {
    let mut rig = node_settings(3);
    rig.click("silence node 3");
    rig.run_s(0.01);
    rig.click("Read all");
    let waited = rig.until_sdo_done(3);
    assert!((250..400).contains(&waited), "{waited} cycles");
    let first = pamrig_protocol::od::DICTIONARY[0].name;
    let v = rig.node_value(3, first).unwrap();
    assert!(v.contains("timeout: no SDO response within 500 ms"), "{v}");
    let last = pamrig_protocol::od::DICTIONARY.last().unwrap().name;
    let v = rig.node_value(3, last).unwrap();
    assert!(v.contains("earlier transfer to the node timed out"), "{v}");
    rig.ui.get_by_label_contains("read 0 of");
    rig.ui.get_by_label(&format!(
        "Read all: {} entries not read, the first {first}: timeout: no SDO response within 500 ms",
        pamrig_protocol::od::DICTIONARY.len()
    ));
}

#[test]
#[ignore = "renders with wgpu: needs a Vulkan driver (mesa's lavapipe); .ci/run runs it"]
fn node_settings_snapshot() {
    let mut rig = node_settings(2);
    rig.click("Read all");
    rig.until_sdo_done(2);
    rig.type_into("pressure_loop.k3", "500");
    rig.type_into("pressure_loop.eps3", "1500");
    rig.settle_layout();
    rig.ui
        .snapshot_options("gui_node_settings", &snapshot_options());
}

#[test]
fn the_run_clock_stops_on_stop_estop_and_fault() {
    let mut rig = Rig::new();
    assert!(
        rig.status_line().starts_with("state: IDLE run_s=- "),
        "{}",
        rig.status_line()
    );
    rig.click("Start");
    rig.run_s(2.0);
    let running = rig.clock_s();
    assert!((1.9..=2.1).contains(&running), "{running}");
    for (stop, state, word) in [
        ("Stop", SessionState::Holding, "STOPPED"),
        ("E-STOP", SessionState::EStopped, "E-STOPPED"),
    ] {
        rig.click(stop);
        rig.run_s(0.1);
        assert_eq!(rig.ui.state().snapshot().state, state);
        let line = rig.status_line();
        assert!(line.starts_with(&format!("state: {word} ")), "{line}");
        let stopped = rig.clock_s();
        rig.run_s(3.0);
        assert_eq!(rig.clock_s(), stopped, "after {stop}");
        if state == SessionState::EStopped {
            rig.click("Acknowledge");
            rig.run_s(0.02);
        }
        // Each Start starts the clock again from 0.
        rig.click("Start");
        rig.run_s(1.0);
        assert_eq!(rig.ui.state().snapshot().state, SessionState::Running);
        let again = rig.clock_s();
        assert!(
            (0.9..=1.1).contains(&again),
            "{again} after {stop} and Start"
        );
    }
    rig.run_s(2.0);
    rig.click("silence node 2");
    rig.run_s(0.5);
    assert_eq!(rig.ui.state().snapshot().state, SessionState::Faulted);
    let stopped = rig.clock_s();
    rig.run_s(3.0);
    assert_eq!(rig.clock_s(), stopped, "after the fault");
    assert!(
        rig.status_line().contains(&format!(
            "run_s={:.2}",
            rig.ui.state().snapshot().run_clock_s.unwrap()
        )),
        "{}",
        rig.status_line()
    );
}

/// The row of node `id` in the node table: each text painted in it, with its column's header.
fn node_row(rig: &Rig, id: u8) -> Vec<(String, String, egui::Color32)> {
    let row = rig.ui.get_by_label_contains(&format!("node {id} ·")).rect();
    let headers: Vec<(String, egui::Rect)> =
        ["p, kPa", "p_d, kPa", "x, mm", "u (cmd)", "sample age"]
            .iter()
            .map(|h| ((*h).to_owned(), rig.ui.get_by_label(h).rect()))
            .collect();
    rig.painted()
        .into_iter()
        .filter(|(_, r, _)| r.center().y > row.top() && r.center().y < row.bottom())
        .filter_map(|(text, r, color)| {
            let (header, _) = headers
                .iter()
                .find(|(_, h)| (h.left() - r.left()).abs() < 3.0)?;
            Some((header.clone(), text, color))
        })
        .collect()
}

#[test]
fn values_older_than_a_cycle_are_greyed_with_their_age() {
    let mut rig = Rig::new();
    rig.click("Start");
    rig.run_s(2.0);
    let live = node_row(&rig, 1);
    assert_eq!(live.len(), 5, "{live:?}");
    let weak = rig.ui.ctx.global_style().visuals.weak_text_color();
    let colour = |row: &[(String, String, egui::Color32)], h: &str| {
        row.iter().find(|(header, _, _)| header == h).unwrap().2
    };
    for h in ["p, kPa", "p_d, kPa", "u (cmd)"] {
        assert_ne!(colour(&live, h), weak, "{h} greyed while live: {live:?}");
    }
    rig.click("E-STOP");
    rig.run_s(1.0);
    let stale = node_row(&rig, 1);
    for h in ["p, kPa", "p_d, kPa", "x, mm", "u (cmd)"] {
        assert_eq!(colour(&stale, h), weak, "{h} not greyed: {stale:?}");
    }
    // The age: the E-STOP was 1 s and a frame ago; the last sample came in the cycle before it.
    let (_, age, _) = stale.iter().find(|(h, _, _)| h == "sample age").unwrap();
    let age_s: f64 = age.strip_suffix(" s ago").unwrap().parse().unwrap();
    let expected = rig.ui.state().snapshot().nodes[0].sample_age_s.unwrap();
    assert!((1.0..1.1).contains(&expected), "{expected}");
    assert_eq!(age_s, (expected * 10.0).round() / 10.0, "{age}");
}

#[test]
fn after_an_estop_every_node_is_amber_with_the_reason() {
    let mut rig = Rig::new();
    rig.click("Start");
    rig.run_s(2.5);
    assert!(rig.node_label(1).contains("OK"), "{}", rig.node_label(1));
    rig.click("E-STOP");
    rig.run_s(0.5);
    for id in 1..=3 {
        assert!(
            rig.node_label(id).contains("WARN"),
            "{}",
            rig.node_label(id)
        );
    }
    assert_eq!(
        rig.ui.query_all_by_label("stopped by the E-STOP").count(),
        3
    );
}

#[test]
fn a_restart_after_an_estop_or_a_fault_waits_for_acknowledge() {
    let mut rig = Rig::new();
    rig.click("Start");
    rig.run_s(1.0);
    assert!(!rig.is_enabled("Acknowledge"));
    rig.click("E-STOP");
    rig.run_s(0.1);
    assert!(
        !rig.is_enabled("Start"),
        "Start is offered after the E-STOP"
    );
    // A click on it does nothing: the nodes stay in their safe state.
    rig.click("Start");
    rig.run_s(0.5);
    assert_eq!(rig.rig_nmt(), vec![NmtState::Stopped; 3]);
    let line = rig.status_line();
    assert!(
        line.starts_with("state: E-STOPPED ") && line.contains(" ack=needed "),
        "{line}"
    );
    rig.click("Acknowledge");
    rig.run_s(0.02);
    assert!(
        rig.status_line().contains(" ack=none "),
        "{}",
        rig.status_line()
    );
    assert!(rig.is_enabled("Start"));
    rig.click("Start");
    rig.run_s(2.5);
    assert_eq!(rig.rig_nmt(), vec![NmtState::Operational; 3]);
    assert!(rig.status_line().starts_with("state: RUNNING "));
    rig.click("silence node 2");
    rig.run_s(0.5);
    let line = rig.status_line();
    assert!(
        line.starts_with("state: FAULTED ") && line.contains(" ack=needed "),
        "{line}"
    );
    assert!(!rig.is_enabled("Start"), "Start is offered after the fault");
    assert!(rig.is_enabled("Acknowledge"));
}

#[test]
fn an_edit_during_a_run_is_shown_pending_until_the_next_start() {
    let mut rig = Rig::new();
    rig.click("Start");
    rig.run_s(1.0);
    assert!(
        rig.status_line().contains(" pending=none "),
        "{}",
        rig.status_line()
    );
    rig.click("DARC");
    rig.run_s(0.5);
    let run = rig.ui.state().snapshot().run.clone().unwrap();
    assert_eq!(run.kind, ControllerKind::Diarc);
    assert!(
        rig.status_line().contains(" pending=controller "),
        "{}",
        rig.status_line()
    );
    rig.ui.get_by_label(
        "pending, applies at the next Start: controller DARC; the run goes on as DIARC \
         along its own trajectory",
    );
    rig.click("step");
    rig.frame();
    assert!(
        rig.status_line()
            .contains(" pending=controller,trajectory "),
        "{}",
        rig.status_line()
    );
    rig.ui
        .get_by_label_contains("controller DARC, trajectory step");
    // Applied at the next Start: nothing is pending any more.
    rig.click("Start");
    rig.run_s(0.5);
    let run = rig.ui.state().snapshot().run.clone().unwrap();
    assert_eq!(run.kind, ControllerKind::Darc);
    assert!(matches!(run.trajectory, Trajectory::SmoothStep { .. }));
    assert!(
        rig.status_line().contains(" pending=none "),
        "{}",
        rig.status_line()
    );
    assert!(rig.ui.query_by_label_contains("pending, applies").is_none());
}

#[test]
fn an_amplitude_beyond_the_workspace_is_refused_in_the_words_of_the_cli() {
    let mut rig = Rig::new();
    rig.type_into("amplitude θx, °", "30");
    assert_eq!(rig.ui.state().settings().trajectory.amplitude_deg[0], 30.0);
    // The words `pamrig run --amp-deg 30,5` refuses it with: the workspace's check.
    let plant = PlantFile::ideal_plant().unwrap();
    let config = ControllerConfig::paper().unwrap();
    let workspace = Nominal::of(&plant, None).workspace(&config.allocation);
    let sine = Trajectory::Sine {
        amplitude_rad: [30f64.to_radians(), 5f64.to_radians()],
        period_s: 15.0,
        phase_rad: [0.0, 0.0],
        start_ramp_s: pamrig_experiment::view::DEFAULT_START_RAMP_S,
    };
    let why = workspace.check(&sine).unwrap_err().to_string();
    assert!(why.contains("30.00°"), "{why}");
    rig.ui.get_by_label(&format!("refused: {why}"));
    assert!(
        rig.status_line().contains(" refused=trajectory "),
        "{}",
        rig.status_line()
    );
    assert!(!rig.is_enabled("Start"));
    rig.type_into("amplitude θx, °", "4");
    assert!(rig.ui.query_by_label_contains("refused:").is_none());
    assert!(
        rig.status_line().contains(" refused=none "),
        "{}",
        rig.status_line()
    );
    assert!(rig.is_enabled("Start"));
}

/// Where the widgets below the Run section's message line are.
fn below_the_message(rig: &Rig) -> Vec<egui::Rect> {
    ["Controller", "Trajectory", "MCAP file", "Gains"]
        .iter()
        .map(|l| rig.ui.get_all_by_label(l).next().unwrap().rect())
        .collect()
}

#[test]
fn the_record_result_moves_nothing_below_it() {
    let dir = std::env::temp_dir().join(format!("pamrig-gui-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let mut rig = Rig::new();
    rig.type_into("MCAP file", path.to_str().unwrap());
    rig.click("Start");
    rig.run_s(0.5);
    let before = below_the_message(&rig);
    rig.click("Record");
    rig.run_s(0.5);
    rig.click("Stop recording");
    rig.run_s(0.1);
    rig.ui.get_by_label_contains("recorded ");
    assert_eq!(below_the_message(&rig), before);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nothing_in_the_connection_bar_overlaps_while_recording_with_the_frame_time_shown() {
    let dir = std::env::temp_dir().join(format!("pamrig-gui-rec-bar-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plant = PlantFile::ideal_plant().unwrap();
    // The window as small as a laptop's screen leaves it.
    let mut rig = Rig::with(BuiltinRig::new(&plant, SYNC_PERIOD_S), 1280.0, true);
    rig.type_into("MCAP file", dir.join("pamrig.mcap").to_str().unwrap());
    rig.click("Start");
    rig.click("Record");
    rig.run_s(0.5);
    rig.frame();
    let estop = rig.ui.get_by_label("E-STOP").rect();
    let bar: Vec<(String, egui::Rect)> = rig
        .painted_texts()
        .into_iter()
        .filter(|(_, r)| r.bottom() <= estop.bottom() + 1.0)
        .collect();
    let rec = bar.iter().find(|(t, _)| t.starts_with("REC ")).unwrap();
    let ui_time = bar.iter().find(|(t, _)| t.starts_with("ui ")).unwrap();
    assert!(rec.1.right() < ui_time.1.left(), "{bar:?}");
    for (i, (a, ra)) in bar.iter().enumerate() {
        for (b, rb) in &bar[i + 1..] {
            let both = ra.intersect(*rb);
            assert!(
                !(both.width() > 0.5 && both.height() > 0.5),
                "{a:?} at {ra:?} overlaps {b:?} at {rb:?}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The status line's `calibration=` value.
fn calibration_word(rig: &Rig) -> String {
    let line = rig.status_line();
    line.split(' ')
        .find_map(|w| w.strip_prefix("calibration="))
        .unwrap_or_default()
        .to_owned()
}

/// The Calibrate panel opened, Calibrate clicked.
fn calibrating() -> Rig<'static> {
    let mut rig = Rig::new();
    rig.press("Calibration");
    assert!(rig.is_enabled("Calibrate"));
    assert!(!rig.is_enabled("Stop calibration"));
    rig.press("Calibrate");
    rig
}

#[test]
fn the_calibrate_panel_shows_progress_and_time_left_and_stop_sends_every_node_to_its_safe_state() {
    let mut rig = calibrating();
    rig.run_s(2.0);
    assert!(
        rig.status_line().starts_with("state: CALIBRATING "),
        "{}",
        rig.status_line()
    );
    let first: f64 = calibration_word(&rig).parse().unwrap();
    assert!(first > 0.0, "{}", rig.status_line());
    assert_eq!(rig.rig_nmt(), vec![NmtState::Operational; 3]);
    let left = rig.ui.get_by_label_contains("time left").value().unwrap();
    rig.run_s(3.0);
    let later: f64 = calibration_word(&rig).parse().unwrap();
    assert!(later > first, "{first} then {later}");
    assert_ne!(
        rig.ui.get_by_label_contains("time left").value().unwrap(),
        left
    );
    // Start and a second Calibrate wait for this one.
    assert!(!rig.is_enabled("Start"));
    assert!(!rig.is_enabled("Calibrate"));
    rig.press("Stop calibration");
    rig.run_s(0.1);
    assert_eq!(rig.rig_nmt(), vec![NmtState::Stopped; 3]);
    assert!(
        rig.status_line().starts_with("state: E-STOPPED "),
        "{}",
        rig.status_line()
    );
    assert_eq!(calibration_word(&rig), "failed");
    rig.ui
        .get_by_label_contains("calibration stopped on request at 5.0 s of the plan");
    assert!(!rig.is_enabled("Calibrate"));
}

#[test]
fn the_estop_ends_a_calibration_too() {
    let mut rig = calibrating();
    rig.run_s(1.0);
    assert_eq!(
        calibration_word(&rig).parse::<f64>().map(|f| f > 0.0),
        Ok(true)
    );
    rig.click("E-STOP");
    rig.run_s(0.1);
    assert_eq!(rig.rig_nmt(), vec![NmtState::Stopped; 3]);
    assert_eq!(calibration_word(&rig), "failed");
    rig.ui
        .get_by_label_contains("calibration stopped by the E-STOP at 1.0 s of the plan");
}

#[test]
fn a_completed_calibration_shows_its_fit_and_save_writes_a_file_that_reads_back_and_is_used_next() {
    let dir = std::env::temp_dir().join(format!("pamrig-gui-calibrate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cal.toml");
    let _ = std::fs::remove_file(&path);
    let mut rig = calibrating();
    let mut runs = 0;
    while calibration_word(&rig) != "done" {
        assert_ne!(calibration_word(&rig), "failed", "{}", rig.status_line());
        rig.run_s(10.0);
        runs += 1;
        assert!(runs < 60, "{}", rig.status_line());
    }
    rig.settle_layout();
    let Some(CalibrationSnapshot::Done(done)) = rig.ui.state().snapshot().calibration.clone()
    else {
        panic!("not done")
    };
    assert!(
        rig.status_line().starts_with("state: STOPPED "),
        "{}",
        rig.status_line()
    );
    // Each estimate with its standard error, in the words `pamrig calibrate` prints.
    for e in &done.calibration.fit.estimates {
        rig.ui.get_by_label(&e.name);
        assert!(
            rig.ui
                .query_all_by_label(&e.std_error_text())
                .next()
                .is_some(),
            "{e:?}"
        );
    }
    rig.ui.get_by_label("not identifiable, pinned");
    let small = egui::TextStyle::Small.resolve(&rig.ui.ctx.global_style());
    for p in &done.calibration.fit.pins {
        let text = pamrig_gui::calibration_panel::drawable_text(&rig.ui.ctx, &small, &p.text());
        assert!(text.contains(" -> "), "{text}");
        rig.ui.get_by_label(&text);
    }
    rig.ui.get_by_label("plant file's nominal");
    rig.type_into("save to", &path.display().to_string());
    rig.press("Save");
    let read = NominalFile::load(&path).unwrap();
    assert_eq!(read, done.file);
    rig.run_s(0.02);
    rig.ui.get_by_label(&path.display().to_string());
    rig.ui.get_by_label_contains("wrote ");
    // Saved again: the file is there, it is not replaced unless asked.
    std::fs::write(&path, "kept").unwrap();
    rig.press("Save");
    rig.ui.get_by_label_contains("exists: not overwritten");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "kept");
    rig.press("overwrite");
    rig.press("Save");
    assert_eq!(NominalFile::load(&path).unwrap(), done.file);
    // The next Start runs on it.
    rig.click("Start");
    rig.run_s(0.5);
    let run = rig.ui.state().snapshot().run.clone().unwrap();
    assert_eq!(run.nominal, path.display().to_string());
    assert!(
        rig.status_line().contains(" pending=none "),
        "{}",
        rig.status_line()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn load_refuses_a_garbage_nominal_file_in_the_words_of_nominal_and_takes_a_good_one() {
    let dir = std::env::temp_dir().join(format!("pamrig-gui-load-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let garbage = dir.join("garbage.toml");
    std::fs::write(&garbage, "this is = not [a nominal file").unwrap();
    let mut rig = Rig::new();
    rig.click("Start");
    rig.run_s(0.5);
    rig.press("Calibration");
    // Refused during a run, in words.
    assert!(!rig.is_enabled("Calibrate"));
    rig.type_into("nominal file", &garbage.display().to_string());
    rig.press("Load");
    let why = NominalFile::load(&garbage).unwrap_err().to_string();
    assert!(why.contains("garbage.toml"), "{why}");
    rig.ui.get_by_label(&why);
    rig.ui.get_by_label("plant file's nominal");
    // A good one is the next Start's: pending while the run goes on.
    let plant = PlantFile::ideal_plant().unwrap();
    let good = dir.join("good.toml");
    let file = NominalFile::uncorrected(&plant.nominal, "test");
    std::fs::write(&good, file.to_toml().unwrap()).unwrap();
    rig.type_into("nominal file", &good.display().to_string());
    rig.press("Load");
    rig.run_s(0.1);
    rig.ui.get_by_label(&good.display().to_string());
    assert!(
        rig.status_line().contains(" pending=nominal "),
        "{}",
        rig.status_line()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
