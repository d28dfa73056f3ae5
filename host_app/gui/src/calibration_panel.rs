//! The Calibrate panel: runs `pamrig calibrate`'s plan in the live loop, shows its progress and then its fit, saves and loads nominal-model files.
//!
//! The calibration itself is the loop's ([`Command::Calibrate`]); the panel
//! reads its [`CalibrationSnapshot`] and, once it is done, writes the
//! nominal-model file the fit gives on the rules of `pamrig calibrate
//! --out` (the directory must exist, the file must pass the check `--nominal`
//! makes) and one more: an existing file is not overwritten unless asked.
//! A saved or loaded file becomes the controller's nominal model from the
//! next Start ([`Command::SetNominal`]).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use egui::RichText;
use pamrig_experiment::live::{CalibrationSnapshot, Command, LiveHandle, Snapshot};
use pamrig_experiment::view::{NominalFile, PlanSettings, SessionState};

/// The panel's fields and its last answer.
#[derive(Debug)]
pub struct CalibrationPanel {
    /// The plan a Calibrate runs.
    pub plan: PlanSettings,
    /// Where Save writes the fit's nominal-model file.
    pub save_path: String,
    /// Replace an existing file on Save.
    pub overwrite: bool,
    /// The nominal-model file Load reads.
    pub load_path: String,
    /// What the last Save or Load did, or why it refused.
    pub message: Option<Result<String, String>>,
}

impl Default for CalibrationPanel {
    fn default() -> Self {
        Self {
            plan: PlanSettings::default(),
            save_path: "nominal.toml".to_owned(),
            overwrite: false,
            load_path: "nominal.toml".to_owned(),
            message: None,
        }
    }
}

/// Writes `file` to `path` on `pamrig calibrate --out`'s rules, and does
/// not replace an existing file unless `overwrite`; why not, in words.
pub fn save_nominal(file: &NominalFile, path: &Path, overwrite: bool) -> Result<(), String> {
    let shown = path.display().to_string();
    if shown.trim().is_empty() {
        return Err("no file name given".to_owned());
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(format!("{shown}: no directory {}", dir.display()));
    }
    if path.exists() && !overwrite {
        return Err(format!(
            "{shown} exists: not overwritten (tick \"overwrite\" to replace it)"
        ));
    }
    // A fit `--nominal` would refuse is not written: the controller would never see it.
    file.check(&shown).map_err(|e| {
        format!("the calibration's fit is not a usable nominal model; nothing written: {e}")
    })?;
    let text = file.to_toml().map_err(|e| e.to_string())?;
    let written = if overwrite {
        std::fs::write(path, text)
    } else {
        // Not created between the check above and here either.
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .and_then(|mut f| f.write_all(text.as_bytes()))
    };
    written.map_err(|e| format!("writing {shown}: {e}"))
}

/// Reads a nominal-model file as `--nominal FILE` does, its refusal in the same words.
pub fn load_nominal(path: &Path) -> Result<NominalFile, String> {
    NominalFile::load(path).map_err(|e| e.to_string())
}

/// `text` with each character the fonts of `font` cannot draw written
/// out (`→` as `->`, `≈` as `~`, `ᵀ` as `^T`, others as `?`): the fit's
/// words are made for a terminal.
pub fn drawable_text(ctx: &egui::Context, font: &egui::FontId, text: &str) -> String {
    ctx.fonts_mut(|fonts| {
        if fonts.has_glyphs(font, text) {
            return text.to_owned();
        }
        let mut out = String::with_capacity(text.len());
        for c in text.chars() {
            if fonts.has_glyph(font, c) || c.is_control() {
                out.push(c);
            } else {
                out.push_str(match c {
                    '→' => "->",
                    '≈' => "~",
                    'ᵀ' => "^T",
                    '−' => "-",
                    _ => "?",
                });
            }
        }
        out
    })
}

/// Plan time left, in words: `9 min 54 s`, `12 s`.
pub fn time_left_words(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    if s >= 60 {
        format!("{} min {:02} s", s / 60, s % 60)
    } else {
        format!("{s} s")
    }
}

impl CalibrationPanel {
    /// The panel: Calibrate or Stop, the progress, the fit, Save and Load.
    pub fn ui(&mut self, ui: &mut egui::Ui, snapshot: &Snapshot, live: &LiveHandle) {
        ui.horizontal(|ui| {
            ui.label("nominal model");
            ui.label(RichText::new(&snapshot.nominal).strong())
                .on_hover_text("The model the controller is given at the next Start");
        });
        let calibrating = matches!(snapshot.calibration, Some(CalibrationSnapshot::Running(_)));
        ui.horizontal(|ui| {
            let why_not = if snapshot.state == SessionState::Booting {
                Some("the nodes have not all booted yet")
            } else if snapshot.ack_needed {
                Some("the nodes were sent to their safe state: Acknowledge first")
            } else if calibrating {
                Some("a calibration is going")
            } else if snapshot.running {
                Some("a run is going: Stop it first")
            } else {
                None
            };
            if ui
                .add_enabled(why_not.is_none(), egui::Button::new("Calibrate"))
                .on_hover_text(
                    "Drive the rig through pamrig calibrate's plan and fit the nominal model",
                )
                .on_disabled_hover_text(why_not.unwrap_or_default())
                .clicked()
            {
                self.message = None;
                live.send(Command::Calibrate(Box::new(self.plan.clone())));
            }
            if ui
                .add_enabled(calibrating, egui::Button::new("Stop calibration"))
                .on_hover_text("End the calibration: every node to its safe state (NMT Stop)")
                .clicked()
            {
                live.send(Command::Stop);
            }
        });
        match &snapshot.calibration {
            None => {}
            Some(CalibrationSnapshot::Running(p)) => {
                ui.add(egui::ProgressBar::new(p.fraction as f32).text(format!(
                    "{} {:.0} %",
                    p.phase,
                    p.fraction * 100.0
                )));
                ui.label(format!(
                    "plan {:.0} / {:.0} s, time left {}",
                    p.plan_s,
                    p.plan_total_s,
                    time_left_words(p.plan_total_s - p.plan_s)
                ));
            }
            Some(CalibrationSnapshot::Failed(why)) => {
                let font = egui::TextStyle::Body.resolve(ui.style());
                let why = drawable_text(ui.ctx(), &font, why);
                ui.label(RichText::new(why).color(ui.visuals().warn_fg_color));
            }
            Some(CalibrationSnapshot::Done(done)) => {
                let c = &done.calibration;
                let fit = &c.fit;
                ui.label(format!(
                    "done: {:.0} s of plan, {} missed samples, {} observations, torque residual RMS {:.4} N·m",
                    c.duration_s, c.missed_samples, fit.observations, fit.residual_rms_n_m
                ));
                ui.label(RichText::new("fitted (estimate ± standard error)").strong());
                egui::Grid::new("calibration_fit")
                    .num_columns(3)
                    .striped(true)
                    .show(ui, |ui| {
                        for e in &fit.estimates {
                            ui.label(RichText::new(&e.name).monospace());
                            ui.label(RichText::new(e.value_text()).monospace());
                            ui.label(RichText::new(e.std_error_text()).monospace());
                            ui.end_row();
                        }
                    });
                ui.label(RichText::new("not identifiable, pinned").strong());
                let small = egui::TextStyle::Small.resolve(ui.style());
                for p in &fit.pins {
                    let text = drawable_text(ui.ctx(), &small, &p.text());
                    let evidence = drawable_text(ui.ctx(), &small, &p.evidence);
                    ui.label(RichText::new(text).small())
                        .on_hover_text(evidence);
                }
                ui.horizontal(|ui| {
                    let label = ui.label("save to");
                    ui.add(
                        egui::TextEdit::singleline(&mut self.save_path).desired_width(150.0),
                    )
                    .labelled_by(label.id);
                    ui.checkbox(&mut self.overwrite, "overwrite");
                    if ui
                        .button("Save")
                        .on_hover_text(
                            "Write the fit's nominal-model file and give it to the controller from the next Start",
                        )
                        .clicked()
                    {
                        let path = PathBuf::from(self.save_path.trim());
                        self.message = Some(match save_nominal(&done.file, &path, self.overwrite) {
                            Ok(()) => {
                                live.send(Command::SetNominal {
                                    file: Box::new(done.file.clone()),
                                    name: path.display().to_string(),
                                });
                                Ok(format!(
                                    "wrote {}: the controller's nominal model from the next Start",
                                    path.display()
                                ))
                            }
                            Err(e) => Err(e),
                        });
                    }
                });
            }
        }
        ui.horizontal(|ui| {
            let label = ui.label("nominal file");
            ui.add(egui::TextEdit::singleline(&mut self.load_path).desired_width(150.0))
                .labelled_by(label.id);
            if ui
                .button("Load")
                .on_hover_text(
                    "Read a nominal-model file (pamrig calibrate) for the controller, from the next Start",
                )
                .clicked()
            {
                let path = PathBuf::from(self.load_path.trim());
                self.message = Some(match load_nominal(&path) {
                    Ok(file) => {
                        live.send(Command::SetNominal {
                            file: Box::new(file),
                            name: path.display().to_string(),
                        });
                        Ok(format!(
                            "loaded {}: the controller's nominal model from the next Start",
                            path.display()
                        ))
                    }
                    Err(e) => Err(e),
                });
            }
        });
        match &self.message {
            Some(Ok(m)) => {
                ui.label(m.as_str());
            }
            Some(Err(e)) => {
                ui.label(RichText::new(e).color(ui.visuals().warn_fg_color));
            }
            None => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_left_is_in_minutes_and_seconds() {
        assert_eq!(time_left_words(594.2), "9 min 54 s");
        assert_eq!(time_left_words(12.4), "12 s");
        assert_eq!(time_left_words(-1.0), "0 s");
    }
}
