//! Opening the window: the control thread started beside it (under its real-time settings), the window run until closed, repainted within a budget.
//!
//! The control thread never touches the window: it does not wake the
//! renderer or take egui's locks. The window repaints on its own clock
//! ([`FrameBudget`]), and a small thread of normal priority hears a close
//! request (a signal) while the window is not being drawn.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use pamrig_experiment::live::{LiveLoop, LiveOptions, SpawnError};
use pamrig_experiment::view::{RtApplied, RtOptions, SyncTimingReport};

use crate::app::{AppOptions, PamrigApp};
use crate::frame_budget::{FrameBudget, FrameStats, frame_cost_s};

/// Why the GUI could not run.
#[derive(Debug, thiserror::Error)]
pub enum GuiError {
    /// The nodes' link could not be opened.
    #[error("opening the nodes' link: {0}")]
    Link(#[from] pamrig_experiment::view::SessionError),
    /// The control thread could not start, or its real-time settings were
    /// refused (before any window opened).
    #[error(transparent)]
    Control(#[from] SpawnError),
    /// The window could not be opened or failed.
    #[error("the window failed: {0}")]
    Window(String),
}

/// How the control thread runs beside the window.
#[derive(Clone, Copy, Debug, Default)]
pub struct ControlOptions {
    /// Its scheduling (only its own: the window keeps the normal one).
    pub rt: RtOptions,
    /// The pacer busy-waits this long before each SYNC.
    pub spin: Duration,
}

/// What the window saw, once closed.
#[derive(Clone, Debug, Default)]
pub struct WindowReport {
    /// The control thread's real-time settings in force.
    pub rt: RtApplied,
    /// The control loop's SYNC timing as last shown.
    pub sync_timing: Option<SyncTimingReport>,
    /// The frames drawn.
    pub frames: FrameStats,
}

/// Opens the source of `live` (an interface that cannot be opened is an
/// error before any window opens), starts the control thread under
/// `control` (a refused priority too) and runs the window until it is closed.
pub fn run(
    live: &LiveOptions,
    options: AppOptions,
    control: ControlOptions,
) -> Result<WindowReport, GuiError> {
    run_over(live, options, control, |app| app)
}

/// [`run`], the app made by `prepare` from the one `run` would show (a
/// history to start from, older than the loop's first row, whose clock
/// starts at zero; a plot window).
pub fn run_over(
    live: &LiveOptions,
    options: AppOptions,
    control: ControlOptions,
    prepare: impl FnOnce(PamrigApp) -> PamrigApp + 'static,
) -> Result<WindowReport, GuiError> {
    let (loop_, handle) = LiveLoop::open_spinning(live, control.spin)?;
    let (thread, rt) = pamrig_experiment::live::spawn_rt(loop_, &handle, control.rt, || {})?;
    let native = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("pamrig")
            .with_inner_size([1480.0, 920.0]),
        ..eframe::NativeOptions::default()
    };
    let report = Arc::new(Mutex::new(WindowReport {
        rt,
        ..WindowReport::default()
    }));
    let closed = Arc::new(AtomicBool::new(false));
    let result = {
        let report = report.clone();
        let closed = closed.clone();
        eframe::run_native(
            "pamrig",
            native,
            Box::new(move |cc| {
                if let Some(flag) = options.close_on.clone() {
                    watch_close(cc.egui_ctx.clone(), flag, closed)?;
                }
                let app = prepare(PamrigApp::new(handle, Some(thread), options, cc.storage));
                Ok(Box::new(Windowed {
                    app,
                    budget: FrameBudget::default(),
                    last_start: None,
                    last_delay: Duration::ZERO,
                    report,
                }))
            }),
        )
    };
    closed.store(true, Ordering::Relaxed);
    result.map_err(|e| GuiError::Window(without_source_paths(&e.to_string())))?;
    let report = report.lock().unwrap_or_else(PoisonError::into_inner);
    Ok(report.clone())
}

/// Closes the window once `flag` is raised, heard on a thread of its own
/// (so a window that is not being drawn still closes), until `done`.
fn watch_close(
    ctx: egui::Context,
    flag: Arc<AtomicBool>,
    done: Arc<AtomicBool>,
) -> std::io::Result<()> {
    std::thread::Builder::new()
        .name("pamrig-close".to_owned())
        .spawn(move || {
            while !done.load(Ordering::Relaxed) {
                if flag.load(Ordering::Relaxed) {
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                    ctx.request_repaint();
                    return;
                }
                std::thread::sleep(Duration::from_millis(50));
            }
        })
        .map(|_| ())
}

/// The app in a window: repainted within its [`FrameBudget`], its frames
/// counted, its last SYNC timing kept for the report.
struct Windowed {
    app: PamrigApp,
    budget: FrameBudget,
    last_start: Option<Instant>,
    /// The pause asked for after the last frame.
    last_delay: Duration,
    report: Arc<Mutex<WindowReport>>,
}

impl eframe::App for Windowed {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let now = Instant::now();
        // The previous frame's cost: building, tessellating, painting.
        let interval_s = self.last_start.map(|t| now.duration_since(t).as_secs_f64());
        self.last_start = Some(now);
        let cpu_s = frame.info().cpu_usage.map(f64::from);
        let cost_s = frame_cost_s(cpu_s, interval_s, self.last_delay.as_secs_f64());
        self.report
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .frames
            .push(cost_s.map(|c| c * 1e3), interval_s.map(|i| i * 1e3));
        self.app.ui(ui, frame);
        self.last_delay = self.budget.next_delay(cost_s);
        ui.ctx().request_repaint_after(self.last_delay);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        self.app.save(storage);
    }

    fn on_exit(&mut self) {
        self.report
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .sync_timing = self.app.snapshot().sync_timing;
        self.app.on_exit();
    }
}

/// A window system's message without the source locations some of them
/// carry (`os error at /…/winit-0.30/src/…/mod.rs:765: neither DISPLAY …`):
/// what the operator needs is the reason after them.
fn without_source_paths(message: &str) -> String {
    let mut out = String::new();
    let mut rest = message;
    while let Some(at) = rest.find(" at /") {
        let after = &rest[at + 4..];
        // A path ends at ":LINE:" followed by the reason.
        let end = after.find(".rs:").and_then(|rs| {
            let tail = &after[rs + 4..];
            let digits = tail.find(|c: char| !c.is_ascii_digit())?;
            (digits > 0 && tail[digits..].starts_with(':')).then_some(rs + 4 + digits + 1)
        });
        match end {
            Some(end) => {
                out.push_str(&rest[..at]);
                rest = &after[end - 1..];
            }
            None => break,
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::without_source_paths;

    #[test]
    fn a_window_error_keeps_its_reason_and_drops_the_source_path() {
        let raw = "winit EventLoopError: os error at /home/u/.cargo/registry/src/index.crates.io-x/\
                   winit-0.30.13/src/platform_impl/linux/mod.rs:765: neither WAYLAND_DISPLAY \
                   nor WAYLAND_SOCKET nor DISPLAY is set.";
        assert_eq!(
            without_source_paths(raw),
            "winit EventLoopError: os error: neither WAYLAND_DISPLAY nor WAYLAND_SOCKET nor \
             DISPLAY is set."
        );
        assert_eq!(without_source_paths("no path here"), "no path here");
        assert_eq!(without_source_paths("at /a/b c"), "at /a/b c");
    }
}
