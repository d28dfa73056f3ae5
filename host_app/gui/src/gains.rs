//! The gains editor: the controller's gains as text fields, checked by `ControllerConfig`'s own validation before they are applied.

use egui::{Color32, RichText};

use pamrig_experiment::view::{ControllerConfig, FrictionVelocity};

/// The fields the editor shows: label and the configuration key.
pub const GAIN_FIELDS: [(&str, &str); 15] = [
    ("K_c θx, 1/s", "gains.kc[0]"),
    ("K_c θy, 1/s", "gains.kc[1]"),
    ("K2 θx, N·m·s/rad", "gains.k2[0]"),
    ("K2 θy, N·m·s/rad", "gains.k2[1]"),
    ("K2s θx, N·m", "gains.k2s[0]"),
    ("K2s θy, N·m", "gains.k2s[1]"),
    ("ε2, rad/s", "gains.eps2"),
    ("γ d_c1 θx", "gains.gamma_dc1[0]"),
    ("γ d_c1 θy", "gains.gamma_dc1[1]"),
    ("|d_c1| max (fixed bound), N·m", "gains.dc1_max_n_m"),
    ("p0 null space, Pa", "allocation.null_space_pa"),
    ("supply margin, Pa", "allocation.supply_margin_pa"),
    (
        "p_dot_dc filter (filtered), rad/s",
        "allocation.p_dot_filter_rad_s",
    ),
    ("DARC γ area level, m⁴/(N·m·rad)", "darc.gamma_si[0]"),
    ("DARC γ residual level, N/(m·rad)", "darc.gamma_si[2]"),
];

/// The value of `key` in `config`.
fn slot<'a>(config: &'a mut ControllerConfig, key: &str) -> Option<&'a mut f64> {
    let g = &mut config.gains;
    let a = &mut config.allocation;
    Some(match key {
        "gains.kc[0]" => &mut g.kc[0],
        "gains.kc[1]" => &mut g.kc[1],
        "gains.k2[0]" => &mut g.k2[0],
        "gains.k2[1]" => &mut g.k2[1],
        "gains.k2s[0]" => &mut g.k2s[0],
        "gains.k2s[1]" => &mut g.k2s[1],
        "gains.eps2" => &mut g.eps2,
        "gains.gamma_dc1[0]" => &mut g.gamma_dc1[0],
        "gains.gamma_dc1[1]" => &mut g.gamma_dc1[1],
        "gains.dc1_max_n_m" => &mut g.dc1_max_n_m,
        "allocation.null_space_pa" => &mut a.null_space_pa,
        "allocation.supply_margin_pa" => &mut a.supply_margin_pa,
        "allocation.p_dot_filter_rad_s" => &mut a.p_dot_filter_rad_s,
        "darc.gamma_si[0]" => &mut config.darc.gamma_si[0],
        "darc.gamma_si[2]" => &mut config.darc.gamma_si[2],
        _ => return None,
    })
}

/// Checks a configuration with the same validation a `--config` file gets.
pub fn validate(config: &ControllerConfig) -> Result<ControllerConfig, String> {
    let text = toml::to_string(config).map_err(|e| e.to_string())?;
    ControllerConfig::from_toml(&text, "gains").map_err(|e| e.to_string())
}

/// Text fields over a configuration, and what the last Apply said.
#[derive(Debug)]
pub struct GainsEditor {
    base: ControllerConfig,
    texts: Vec<String>,
    /// `gains.friction_velocity` is `desired`.
    desired_friction: bool,
    /// Why the last Apply was refused.
    pub error: Option<String>,
    applied: bool,
}

impl GainsEditor {
    /// An editor showing `config`.
    pub fn new(config: &ControllerConfig) -> Self {
        let mut e = Self {
            base: config.clone(),
            texts: Vec::new(),
            desired_friction: false,
            error: None,
            applied: false,
        };
        e.show(config);
        e
    }

    fn show(&mut self, config: &ControllerConfig) {
        let mut c = config.clone();
        self.texts = GAIN_FIELDS
            .iter()
            .map(|(_, key)| slot(&mut c, key).map_or(String::new(), |v| format!("{v}")))
            .collect();
        self.desired_friction = config.gains.friction_velocity == FrictionVelocity::Desired;
        self.base = config.clone();
    }

    /// Shows `text` (a configuration in TOML) once it checks.
    pub fn load_toml(&mut self, text: &str) -> Result<ControllerConfig, String> {
        let config = ControllerConfig::from_toml(text, "settings").map_err(|e| e.to_string())?;
        self.show(&config);
        Ok(config)
    }

    /// The configuration the fields say, checked.
    pub fn parse(&self) -> Result<ControllerConfig, String> {
        let mut c = self.base.clone();
        for ((label, key), text) in GAIN_FIELDS.iter().zip(&self.texts) {
            let v: f64 = text
                .trim()
                .parse()
                .map_err(|_| format!("{label}: {:?} is not a number", text.trim()))?;
            if let Some(s) = slot(&mut c, key) {
                *s = v;
            }
        }
        c.gains.friction_velocity = if self.desired_friction {
            FrictionVelocity::Desired
        } else {
            FrictionVelocity::Measured
        };
        validate(&c)
    }

    /// The editor; returns the new configuration when Apply accepted it.
    pub fn ui(&mut self, ui: &mut egui::Ui) -> Option<ControllerConfig> {
        egui::Grid::new("gains_editor")
            .num_columns(2)
            .show(ui, |ui| {
                for ((label, _), text) in GAIN_FIELDS.iter().zip(&mut self.texts) {
                    let l = ui.label(*label);
                    let r = ui
                        .add(egui::TextEdit::singleline(text).desired_width(90.0))
                        .labelled_by(l.id);
                    if r.changed() {
                        self.applied = false;
                    }
                    ui.end_row();
                }
            });
        if ui
            .checkbox(
                &mut self.desired_friction,
                "model friction at the desired velocity",
            )
            .on_hover_text(
                "The model compensation's friction at the desired velocity instead of the \
                 measured one (gains.friction_velocity = \"desired\")",
            )
            .changed()
        {
            self.applied = false;
        }
        let mut accepted = None;
        ui.horizontal(|ui| {
            if ui
                .button("Apply gains")
                .on_hover_text("Checked, then applied between two cycles")
                .clicked()
            {
                match self.parse() {
                    Ok(c) => {
                        self.error = None;
                        self.applied = true;
                        self.base = c.clone();
                        accepted = Some(c);
                    }
                    Err(e) => {
                        self.applied = false;
                        self.error = Some(e);
                    }
                }
            }
            if ui.button("Paper defaults").clicked()
                && let Ok(c) = ControllerConfig::paper()
            {
                self.show(&c);
                self.error = None;
            }
        });
        if let Some(e) = &self.error {
            ui.label(RichText::new(format!("refused: {e}")).color(Color32::from_rgb(230, 60, 60)));
        } else if self.applied {
            ui.label(RichText::new("applied").color(Color32::from_rgb(60, 190, 90)));
        }
        accepted
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_field_has_a_slot() {
        let mut c = ControllerConfig::paper().unwrap();
        for (_, key) in GAIN_FIELDS {
            assert!(slot(&mut c, key).is_some(), "{key}");
        }
    }

    #[test]
    fn the_paper_gains_pass_and_a_negative_gain_is_refused_with_its_key() {
        let mut e = GainsEditor::new(&ControllerConfig::paper().unwrap());
        assert_eq!(e.parse().unwrap(), ControllerConfig::paper().unwrap());
        e.texts[2] = "-3".to_owned();
        let err = e.parse().unwrap_err();
        assert!(err.contains("gains.k2[0]"), "{err}");
        e.texts[2] = "abc".to_owned();
        assert!(e.parse().unwrap_err().contains("not a number"));
        e.texts[2] = "NaN".to_owned();
        assert!(e.parse().is_err());
    }

    #[test]
    fn the_friction_box_sets_the_friction_velocity_both_ways() {
        let paper = ControllerConfig::paper().unwrap();
        let mut e = GainsEditor::new(&paper);
        assert!(e.desired_friction);
        e.desired_friction = false;
        let measured = e.parse().unwrap();
        assert_eq!(measured.gains.friction_velocity, FrictionVelocity::Measured);
        let mut shown = GainsEditor::new(&measured);
        assert!(!shown.desired_friction);
        shown.desired_friction = true;
        assert_eq!(shown.parse().unwrap(), paper);
    }
}
