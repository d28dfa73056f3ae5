//! Bus-off policy: recover from a bus-off, count it, and give up when it repeats.
//!
//! A CAN controller whose transmit error counter passes 255 goes bus-off and
//! takes no part in traffic until software lets it rejoin (after 128
//! occurrences of 11 recessive bits, 1.4 ms at 1 Mbit/s). One bus-off is a
//! disturbance (a connector, a burst of noise); the same node going bus-off
//! again and again is a fault on its side (transceiver, termination, bit
//! timing) that keeps disturbing the other nodes' traffic each time it
//! rejoins. So the first bus-offs in a window are recovered and counted, and
//! the one that makes `max_bus_offs` within `window_us` latches: the
//! controller stays off the bus and the board holds the valves in the
//! configured safe state until the node is reset.

/// How many bus-offs the node tolerates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BusOffConfig {
    /// Bus-offs within [`window_us`](Self::window_us) that latch the safe
    /// state (1..=[`BusOffMonitor::MAX_TRACKED`]; 0 acts as 1, larger
    /// values as the maximum).
    pub max_bus_offs: u8,
    /// The window, µs.
    pub window_us: u64,
}

impl Default for BusOffConfig {
    /// The third bus-off within 10 s latches.
    fn default() -> Self {
        Self {
            max_bus_offs: 3,
            window_us: 10_000_000,
        }
    }
}

/// What the board does about the controller's bus state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BusOffAction {
    /// Nothing to do.
    None,
    /// The controller has just gone bus-off: start its recovery.
    Recover,
    /// The controller has gone bus-off once too often: keep it off the bus
    /// and drive the safe state.
    SafeState,
}

/// Watches the controller's bus-off flag.
#[derive(Clone, Debug)]
pub struct BusOffMonitor {
    config: BusOffConfig,
    /// Times of the last bus-offs, oldest first; `len` of them are valid.
    recent_us: [u64; BusOffMonitor::MAX_TRACKED],
    len: usize,
    total: u32,
    was_off: bool,
    latched: bool,
}

impl BusOffMonitor {
    /// The most bus-offs a window can count.
    pub const MAX_TRACKED: usize = 8;

    /// A monitor that has seen no bus-off.
    pub fn new(config: BusOffConfig) -> Self {
        Self {
            config,
            recent_us: [0; Self::MAX_TRACKED],
            len: 0,
            total: 0,
            was_off: false,
            latched: false,
        }
    }

    fn limit(&self) -> usize {
        usize::from(self.config.max_bus_offs).clamp(1, Self::MAX_TRACKED)
    }

    /// Feeds the controller's bus-off flag at `now_us`; a bus-off counts once,
    /// when the flag rises.
    pub fn update(&mut self, bus_off: bool, now_us: u64) -> BusOffAction {
        let rose = bus_off && !self.was_off;
        self.was_off = bus_off;
        if !rose || self.latched {
            return BusOffAction::None;
        }
        self.total = self.total.saturating_add(1);
        // Forget the bus-offs that have left the window.
        let window = self.config.window_us;
        let keep_from = self.recent_us[..self.len]
            .iter()
            .position(|&t| now_us.saturating_sub(t) < window)
            .unwrap_or(self.len);
        self.recent_us.copy_within(keep_from..self.len, 0);
        self.len -= keep_from;
        if self.len == Self::MAX_TRACKED {
            self.recent_us.copy_within(1.., 0);
            self.len -= 1;
        }
        self.recent_us[self.len] = now_us;
        self.len += 1;
        if self.len >= self.limit() {
            self.latched = true;
            BusOffAction::SafeState
        } else {
            BusOffAction::Recover
        }
    }

    /// Bus-offs seen since power-up.
    pub fn total(&self) -> u32 {
        self.total
    }

    /// Whether the safe state is latched.
    pub fn latched(&self) -> bool {
        self.latched
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000;

    /// One bus-off at `t_us` (the flag rises, then falls after the recovery).
    fn bus_off(m: &mut BusOffMonitor, t_us: u64) -> BusOffAction {
        let action = m.update(true, t_us);
        assert_eq!(m.update(true, t_us + 500), BusOffAction::None);
        assert_eq!(m.update(false, t_us + 2_000), BusOffAction::None);
        action
    }

    #[test]
    fn the_third_bus_off_within_the_window_latches_the_safe_state() {
        let mut m = BusOffMonitor::new(BusOffConfig::default());
        assert_eq!(bus_off(&mut m, S), BusOffAction::Recover);
        assert_eq!(bus_off(&mut m, 4 * S), BusOffAction::Recover);
        assert!(!m.latched());
        assert_eq!(bus_off(&mut m, 9 * S), BusOffAction::SafeState);
        assert!(m.latched());
        // Latched: later bus-offs are counted but change nothing.
        assert_eq!(bus_off(&mut m, 30 * S), BusOffAction::None);
        assert_eq!(m.total(), 3);
    }

    #[test]
    fn bus_offs_further_apart_than_the_window_are_recovered_for_ever() {
        let mut m = BusOffMonitor::new(BusOffConfig::default());
        for i in 0..100 {
            assert_eq!(bus_off(&mut m, i * 6 * S), BusOffAction::Recover, "{i}");
        }
        assert_eq!(m.total(), 100);
        assert!(!m.latched());
    }

    #[test]
    fn a_flag_that_stays_up_counts_once() {
        let mut m = BusOffMonitor::new(BusOffConfig::default());
        assert_eq!(m.update(true, 0), BusOffAction::Recover);
        for t in 1..1000 {
            assert_eq!(m.update(true, t * 1000), BusOffAction::None);
        }
        assert_eq!(m.total(), 1);
    }

    #[test]
    fn limits_outside_the_tracked_range_are_clamped() {
        let mut once = BusOffMonitor::new(BusOffConfig {
            max_bus_offs: 0,
            window_us: S,
        });
        assert_eq!(bus_off(&mut once, 0), BusOffAction::SafeState);
        let mut many = BusOffMonitor::new(BusOffConfig {
            max_bus_offs: 200,
            window_us: u64::MAX,
        });
        for i in 0..7 {
            assert_eq!(bus_off(&mut many, i * S), BusOffAction::Recover, "{i}");
        }
        assert_eq!(bus_off(&mut many, 7 * S), BusOffAction::SafeState);
    }

    #[test]
    fn time_going_backwards_does_not_panic() {
        let mut m = BusOffMonitor::new(BusOffConfig::default());
        assert_eq!(bus_off(&mut m, 100 * S), BusOffAction::Recover);
        assert_eq!(bus_off(&mut m, 0), BusOffAction::Recover);
    }
}
