//! The GUI driven through its real widgets (egui_kittest), the control loop stepped in lockstep beside it.
//!
//! The behaviour is read from egui's widget tree and the painted shapes, so
//! these tests need no GPU. The `*_snapshot` tests render with wgpu and are
//! ignored: they need a Vulkan driver (mesa's lavapipe), and `.ci/run` runs
//! them with `--ignored`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use egui::{Key, Modifiers};
use egui_kittest::kittest::Queryable;
use egui_kittest::{Harness, SnapshotOptions};
use pamrig::control::config::ControllerConfig;
use pamrig::gui::{AppOptions, PamrigApp};
use pamrig::live::{LiveLoop, LiveOptions, SYNC_PERIOD_S, Source};
use pamrig::session::{BuiltinRig, SessionState};
use pamrig_protocol::NmtState;
use pamrig_sim::PlantFile;

struct Rig<'a> {
    live: LiveLoop,
    ui: Harness<'a, PamrigApp>,
}

impl Rig<'_> {
    /// The GUI on the default built-in rig, nodes booted.
    fn new() -> Self {
        let plant = PlantFile::default_plant().unwrap();
        let options = LiveOptions {
            source: Source::Builtin,
            plant: plant.clone(),
            nominal: None,
            config: ControllerConfig::paper().unwrap(),
        };
        let link = BuiltinRig::new(&plant, SYNC_PERIOD_S);
        let (mut live, handle) = LiveLoop::on_link(Box::new(link), &options);
        live.run_cycles(50).unwrap();
        let app_options = AppOptions {
            geometry: plant.nominal.geometry.clone(),
            start_at_once: false,
            screenshot: None,
            config_from_file: true,
            show_frame_time: false,
        };
        let ui = Harness::builder()
            .with_size(egui::vec2(1480.0, 920.0))
            .build_eframe(move |_cc| PamrigApp::new(handle, None, app_options, None));
        let mut rig = Rig { live, ui };
        rig.frame();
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

    fn rig_nmt(&self) -> Vec<NmtState> {
        let rig = self.live.session().link().rig().unwrap();
        rig.rig().nodes().iter().map(|n| n.nmt_state()).collect()
    }

    fn node_label(&self, id: u8) -> String {
        let prefix = format!("node {id} ·");
        let node = self.ui.get_by_label_contains(&prefix);
        node.value().unwrap_or_default()
    }

    /// Every text painted in the last frame, and where, in points.
    fn painted_texts(&self) -> Vec<(String, egui::Rect)> {
        fn walk(shape: &egui::Shape, out: &mut Vec<(String, egui::Rect)>) {
            match shape {
                egui::Shape::Text(t) => {
                    out.push((t.galley.text().to_owned(), t.visual_bounding_rect()));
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

    /// Replaces the text of the field labelled `label`.
    fn type_into(&mut self, label: &str, text: &str) {
        self.ui.get_by_label(label).focus();
        self.frame();
        self.ui.key_press_modifiers(Modifiers::COMMAND, Key::A);
        self.frame();
        self.ui.get_by_label(label).type_text(text);
        self.frame();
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
    assert!(rig.node_label(1).contains("OK"), "{}", rig.node_label(1));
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
        let c = rig.live.session().controller().unwrap().config();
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
        let bus = rig.live.session().link().rig().unwrap().bus();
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
