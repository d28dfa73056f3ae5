//! The two valve outputs, with the board's own safe state that can override the node.
//!
//! Each valve is a GPIO driving the gate of a low-side MOSFET that switches
//! the 24 V coil. A pull-down on each gate keeps the MOSFET off while the
//! pin is not driven: in reset, while the MCU boots, and after a panic
//! until the independent watchdog has reset it (the STM32G4's pins come out
//! of reset as analog inputs). So a valve is closed unless the firmware
//! drives its pin high.

use embassy_stm32::gpio::{Level, Output};
use pamrig_node_fw::config::SafeState;
use pamrig_node_fw::hal::Valve;

/// The valve openings of a safe state: (fill, exhaust).
pub(crate) const fn safe_openings(state: SafeState) -> (bool, bool) {
    match state {
        SafeState::Hold => (false, false),
        SafeState::Vent => (false, true),
    }
}

/// One valve output; while forced, it ignores what the node commands.
pub(crate) struct ValveOutput {
    pin: Output<'static>,
    forced: Option<bool>,
}

impl ValveOutput {
    /// A valve on `pin`, already driven to `forced` (and held there until
    /// [`ValveOutput::release`]).
    pub(crate) fn forced(pin: Output<'static>, forced: bool) -> Self {
        let mut valve = Self { pin, forced: None };
        valve.force(forced);
        valve
    }

    /// Drives the valve open or closed, whatever the node says, from now on.
    pub(crate) fn force(&mut self, open: bool) {
        self.forced = Some(open);
        self.pin.set_level(Level::from(open));
    }

    /// Hands the valve back to the node (it drives it at the next pass).
    pub(crate) fn release(&mut self) {
        self.forced = None;
    }
}

impl Valve for ValveOutput {
    fn set_open(&mut self, open: bool) {
        let open = self.forced.unwrap_or(open);
        self.pin.set_level(Level::from(open));
    }
}
