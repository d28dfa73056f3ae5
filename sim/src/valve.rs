//! Valves: ISO 6358 flow through a fast switching valve, and its switching delays.

/// ANR reference density, kg/m³ (ISO 8778: 20 °C, 100 kPa, 65 % RH).
pub const RHO_ANR_KG_M3: f64 = 1.185;
/// ANR reference temperature, K.
pub const T_ANR_K: f64 = 293.15;

/// Below `1 − LAMINAR_BAND` the ISO 6358 subsonic formula holds; above it
/// the flow falls linearly to zero at ratio 1, which removes the formula's
/// infinite slope there (ISO 6358-3 has a laminar region for the same reason).
const LAMINAR_BAND: f64 = 1e-3;

/// ISO 6358 flow characteristic of an open valve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iso6358 {
    /// Sonic conductance C, m³/(s·Pa).
    pub conductance_m3_s_pa: f64,
    /// Critical pressure ratio b.
    pub critical_ratio: f64,
}

impl Iso6358 {
    /// Flow factor of the downstream/upstream pressure ratio: 1 while
    /// choked, `[1 − ((r − b)/(1 − b))²]^m` above (ISO 6358-1:2013; m = 0.5
    /// is the ellipse of ISO 6358:1989 and is taken by a square root).
    fn factor(&self, ratio: f64, m: f64) -> f64 {
        let b = self.critical_ratio;
        let subsonic = |r: f64| {
            let u = (r - b) / (1.0 - b);
            let base = (1.0 - u * u).max(0.0);
            if m == 0.5 { base.sqrt() } else { base.powf(m) }
        };
        if ratio <= b {
            1.0
        } else if ratio < 1.0 - LAMINAR_BAND {
            subsonic(ratio)
        } else {
            subsonic(1.0 - LAMINAR_BAND) * ((1.0 - ratio) / LAMINAR_BAND).clamp(0.0, 1.0)
        }
    }

    /// Mass flow from `a` to `b` (negative when it runs from `b` to `a`), kg/s;
    /// absolute pressures in Pa, both sides at `temperature_k`.
    pub fn mass_flow(&self, p_a_pa: f64, p_b_pa: f64, temperature_k: f64) -> f64 {
        self.mass_flow_with_exponent(p_a_pa, p_b_pa, temperature_k, 0.5)
    }

    /// [`mass_flow`](Self::mass_flow) with the subsonic exponent `m` of
    /// ISO 6358-1:2013 (the form ISO 6358-3:2014 computes systems with);
    /// `m = 0.5` gives exactly [`mass_flow`](Self::mass_flow).
    pub fn mass_flow_with_exponent(
        &self,
        p_a_pa: f64,
        p_b_pa: f64,
        temperature_k: f64,
        m: f64,
    ) -> f64 {
        let (up, down, sign) = if p_a_pa >= p_b_pa {
            (p_a_pa, p_b_pa, 1.0)
        } else {
            (p_b_pa, p_a_pa, -1.0)
        };
        if up <= 0.0 {
            return 0.0;
        }
        sign * self.conductance_m3_s_pa
            * RHO_ANR_KG_M3
            * up
            * (T_ANR_K / temperature_k).sqrt()
            * self.factor(down / up, m)
    }
}

/// A valve's actual state following its command after the switching delays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SwitchingValve {
    on_delay_s: f64,
    off_delay_s: f64,
    commanded: bool,
    open: bool,
    /// When the actual state will follow the command.
    switch_at_s: Option<f64>,
}

impl SwitchingValve {
    /// A closed valve.
    pub fn new(on_delay_s: f64, off_delay_s: f64) -> Self {
        Self {
            on_delay_s,
            off_delay_s,
            commanded: false,
            open: false,
            switch_at_s: None,
        }
    }

    /// Commands the valve at `t_s`. A command reverted before the valve has
    /// moved cancels the pending switch (a pulse shorter than the delay is lost).
    pub fn command(&mut self, open: bool, t_s: f64) {
        if open == self.commanded {
            return;
        }
        self.commanded = open;
        self.switch_at_s = if open == self.open {
            None
        } else {
            Some(
                t_s + if open {
                    self.on_delay_s
                } else {
                    self.off_delay_s
                },
            )
        };
    }

    /// Whether the valve is open at `t_s` (advances the pending switch).
    pub fn update(&mut self, t_s: f64) -> bool {
        if let Some(at) = self.switch_at_s
            && t_s >= at
        {
            self.open = self.commanded;
            self.switch_at_s = None;
        }
        self.open
    }

    /// When the valve switches next (`None`: it stays as it is until commanded).
    pub fn switch_at_s(&self) -> Option<f64> {
        self.switch_at_s
    }

    /// Whether the valve is open now.
    pub fn is_open(&self) -> bool {
        self.open
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MHE2: Iso6358 = Iso6358 {
        conductance_m3_s_pa: 3.7e-9,
        critical_ratio: 0.4,
    };

    #[test]
    fn choked_flow_is_proportional_to_upstream_pressure() {
        let a = MHE2.mass_flow(6e5, 1e5, T_ANR_K);
        let b = MHE2.mass_flow(3e5, 1e5, T_ANR_K);
        assert!((a - 2.0 * b).abs() < 1e-15);
        assert!((a - 3.7e-9 * RHO_ANR_KG_M3 * 6e5).abs() < 1e-15);
    }

    #[test]
    fn flow_falls_to_zero_at_equal_pressures_and_reverses() {
        assert_eq!(MHE2.mass_flow(3e5, 3e5, 293.0), 0.0);
        let forward = MHE2.mass_flow(3.1e5, 3e5, 293.0);
        let reverse = MHE2.mass_flow(3e5, 3.1e5, 293.0);
        assert!(forward > 0.0 && (forward + reverse).abs() < 1e-18);
        // Continuous across the critical ratio.
        let at_b = MHE2.mass_flow(1e5 / 0.4, 1e5, 293.0);
        let above = MHE2.mass_flow(1e5 / 0.400001, 1e5, 293.0);
        assert!((at_b - above).abs() / at_b < 1e-5);
    }

    #[test]
    fn the_subsonic_exponent_bends_the_elliptic_curve_as_iso_6358_3_writes_it() {
        let (p1, t) = (6.0e5, 293.0);
        let choked = MHE2.mass_flow(p1, 1.0e5, t);
        for k in 0..=100 {
            let r = 0.3 + 0.7 * f64::from(k) / 100.0;
            let elliptic = MHE2.mass_flow(p1, r * p1, t);
            // m = 0.5 is the elliptic law, to the bit.
            assert_eq!(MHE2.mass_flow_with_exponent(p1, r * p1, t, 0.5), elliptic);
            let bent = MHE2.mass_flow_with_exponent(p1, r * p1, t, 0.6);
            if r <= 0.4 {
                assert_eq!(bent, choked, "choked at r = {r}");
            } else if r < 1.0 - LAMINAR_BAND {
                // [1 − u²]^0.6 = (elliptic/choked)^1.2 of the same u.
                let expect = choked * (elliptic / choked).powf(1.2);
                assert!((bent - expect).abs() <= 1e-12 * choked, "r = {r}");
                assert!(bent < elliptic, "r = {r}: below the ellipse");
            }
        }
        // The curves part by 5.1 % of the choked flow at r = 0.84 (by 6.7 %
        // at most, near r = 0.95).
        let r = 0.84;
        let gap = (MHE2.mass_flow(p1, r * p1, t)
            - MHE2.mass_flow_with_exponent(p1, r * p1, t, 0.6))
            / choked;
        assert!(gap > 0.03 && gap < 0.1, "{gap}");
        // Both fall to zero at equal pressures.
        assert_eq!(MHE2.mass_flow_with_exponent(p1, p1, t, 0.6), 0.0);
    }

    #[test]
    fn valve_follows_its_command_after_the_delays() {
        let mut v = SwitchingValve::new(0.002, 0.0025);
        v.command(true, 0.0);
        assert!(!v.update(0.0019));
        assert!(v.update(0.002));
        v.command(false, 0.010);
        assert!(v.update(0.0124));
        assert!(!v.update(0.0125));
        // A pulse shorter than the on delay never opens the valve.
        v.command(true, 0.020);
        v.command(false, 0.021);
        assert!(!v.update(0.030));
    }
}
