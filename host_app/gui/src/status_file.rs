//! The status line written to a file for a script that drives the window: the line, the recording, and where the main buttons are.
//!
//! `pamrig gui --status-file FILE` writes one JSON object whenever it
//! changes, through a temporary file renamed over FILE (a reader never sees
//! half of it):
//!
//! ```json
//! {"status": "state: RUNNING run_s=3.10 ack=none pending=none refused=none calibration=none",
//!  "recording": null, "run": {"t_s": 1.2, "settling": false},
//!  "buttons": {"start": {"x": 12, "y": 80, "w": 44, "h": 20, "enabled": false,
//!                        "pointer": false}, …}}
//! ```
//!
//! A button's rectangle is in physical pixels from the top left of the
//! window's inner area (what `xdotool mousemove --window` takes); a button
//! not drawn in the last frame is absent.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::status::RunStatus;

/// The buttons a script clicks, by their name in the file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Button {
    /// Start.
    Start,
    /// E-STOP.
    EStop,
    /// Acknowledge.
    Acknowledge,
    /// Record, or Stop recording while one is under way.
    Record,
}

impl Button {
    /// Its name in the file.
    pub fn name(self) -> &'static str {
        match self {
            Self::Start => "start",
            Self::EStop => "estop",
            Self::Acknowledge => "acknowledge",
            Self::Record => "record",
        }
    }
}

/// A button as drawn in the last frame.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Drawn {
    /// Where, in points.
    rect: egui::Rect,
    /// It takes clicks.
    enabled: bool,
    /// The pointer is over it.
    pointer: bool,
}

/// Where the buttons were drawn in the last frame, whether each took
/// clicks, and whether the pointer was over it (so a script clicks only
/// once the window has seen the pointer arrive).
#[derive(Clone, Debug, Default)]
pub struct ButtonRects(BTreeMap<Button, Drawn>);

impl ButtonRects {
    /// Notes where `button` was drawn, from its response.
    pub fn note(&mut self, button: Button, response: &egui::Response) {
        self.0.insert(
            button,
            Drawn {
                rect: response.rect,
                enabled: response.enabled(),
                pointer: response.contains_pointer(),
            },
        );
    }
}

/// Where the run is along its trajectory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunProgress {
    /// The trajectory's time, s (negative while the first posture's
    /// shortest hold counts down).
    pub t_s: f64,
    /// The first posture is held until the platform settles.
    pub settling: bool,
}

/// The file's text: `status`, the file being recorded, the run's progress,
/// and `buttons` in physical pixels at `pixels_per_point`.
pub fn contents(
    status: &RunStatus,
    recording: Option<&Path>,
    run: Option<RunProgress>,
    buttons: &ButtonRects,
    pixels_per_point: f32,
) -> String {
    let px = |v: f32| (v * pixels_per_point).round();
    let buttons: serde_json::Map<String, serde_json::Value> = buttons
        .0
        .iter()
        .map(|(button, d)| {
            (
                button.name().to_owned(),
                serde_json::json!({
                    "x": px(d.rect.min.x),
                    "y": px(d.rect.min.y),
                    "w": px(d.rect.width()),
                    "h": px(d.rect.height()),
                    "enabled": d.enabled,
                    "pointer": d.pointer,
                }),
            )
        })
        .collect();
    let object = serde_json::json!({
        "status": status.line(),
        "recording": recording.map(|p| p.display().to_string()),
        "run": run.map(|r| serde_json::json!({"t_s": r.t_s, "settling": r.settling})),
        "buttons": buttons,
    });
    object.to_string() + "\n"
}

/// The file, rewritten when its text changes.
#[derive(Debug)]
pub struct StatusFile {
    path: PathBuf,
    written: Option<String>,
    /// The last write failed (said once, until one succeeds).
    failing: bool,
}

impl StatusFile {
    /// The file at `path` (written at the first [`update`](Self::update)).
    pub fn new(path: PathBuf) -> Self {
        Self {
            path,
            written: None,
            failing: false,
        }
    }

    /// Writes `text` if it differs from what was last written. A failure is
    /// returned once, in words, until a write succeeds again (the window
    /// goes on either way).
    pub fn update(&mut self, text: String) -> Option<String> {
        if self.written.as_ref() == Some(&text) {
            return None;
        }
        match write_atomically(&self.path, &text) {
            Ok(()) => {
                self.written = Some(text);
                self.failing = false;
                None
            }
            Err(e) if !self.failing => {
                self.failing = true;
                Some(format!("--status-file {}: {e}", self.path.display()))
            }
            Err(_) => None,
        }
    }
}

/// Writes `text` to a temporary file beside `path` and renames it over `path`.
fn write_atomically(path: &Path, text: &str) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, path)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::status::RunWord;

    fn status() -> RunStatus {
        RunStatus {
            word: RunWord::EStopped,
            run_clock_s: Some(4.5),
            ack_needed: true,
            pending: Vec::new(),
            refused: None,
            calibration: "none".to_owned(),
        }
    }

    #[test]
    fn the_file_gives_the_line_and_each_button_in_physical_pixels() {
        let mut buttons = ButtonRects::default();
        buttons.0.insert(
            Button::Start,
            Drawn {
                rect: egui::Rect::from_min_size(egui::pos2(10.0, 20.0), egui::vec2(30.0, 15.0)),
                enabled: false,
                pointer: true,
            },
        );
        let run = RunProgress {
            t_s: -1.5,
            settling: true,
        };
        let text = contents(
            &status(),
            Some(Path::new("a.mcap")),
            Some(run),
            &buttons,
            2.0,
        );
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(
            v["status"],
            "state: E-STOPPED run_s=4.50 ack=needed pending=none refused=none calibration=none"
        );
        assert_eq!(v["recording"], "a.mcap");
        assert_eq!(
            (&v["run"]["t_s"], &v["run"]["settling"]),
            (&(-1.5).into(), &true.into())
        );
        let start = &v["buttons"]["start"];
        assert_eq!(
            [&start["x"], &start["y"], &start["w"], &start["h"]].map(|n| n.as_f64().unwrap()),
            [20.0, 40.0, 60.0, 30.0]
        );
        assert_eq!(start["enabled"], false);
        assert_eq!(start["pointer"], true);
        assert!(v["buttons"].get("estop").is_none());
    }

    #[test]
    fn the_file_is_rewritten_on_a_change_and_a_failure_is_said_once() {
        let dir = std::env::temp_dir().join(format!("pamrig-status-file-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("status.json");
        let mut file = StatusFile::new(path.clone());
        assert_eq!(file.update("one\n".to_owned()), None);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "one\n");
        std::fs::remove_file(&path).unwrap();
        // The same text is not written again.
        assert_eq!(file.update("one\n".to_owned()), None);
        assert!(!path.exists());
        assert_eq!(file.update("two\n".to_owned()), None);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "two\n");

        let mut nowhere = StatusFile::new(dir.join("no-such-folder").join("status.json"));
        let said = nowhere.update("x".to_owned()).unwrap();
        assert!(said.starts_with("--status-file "), "{said}");
        assert_eq!(nowhere.update("y".to_owned()), None);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
