//! The node logic on a Cortex-M4: replays a recording of one node's inputs and prints what it did.
//!
//! Built for `thumbv7em-none-eabihf` and run on QEMU's `mps2-an386`
//! machine with semihosting. The recording (`node1.pni`, see
//! `pamrig_node_fw::replay`) is linked in; each pass goes through
//! `hal::service` exactly as in the host build, and the events come out on
//! the host's standard output, one per line, in the format of
//! `replay::Event`'s `Display`:
//!
//! ```text
//! C <instructions> <SysTick counts>   calibration: a delay loop of known length
//! V <µs> <fill> <exhaust>             the valve commands changed
//! F <µs> <id> <d|r> <data>            a frame was sent
//! D <µs> <7 × f32 bits, hex>          the pressure loop's results after a tick
//! I <µs> <SysTick counts>             the pass of that tick, hal::service alone
//! U <bytes> <SysTick counts> <counts>   a signed update: download, then check
//! E <passes>                          the end
//! X <error>                           the recording could not be replayed
//! ```
//!
//! SysTick runs on the processor clock. Under `-icount shift=0` QEMU
//! advances its virtual clock by 1 ns per instruction, so SysTick counts
//! instructions in units of (1 ns × the clock rate)⁻¹; the `C` line lets the
//! reader convert without knowing the board's clock.
#![no_std]
#![no_main]

use core::fmt::Write;

use cortex_m::peripheral::{SYST, syst::SystClkSource};
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hio};
use pamrig_node_fw::replay::{Recording, Replay};

mod update_cost;

/// The recorded inputs, from a closed-loop run of the simulated rig.
static RECORDING: &[u8] = include_bytes!("../node1.pni");

/// Iterations of the calibration loop, two instructions each.
const CALIBRATION_ITERATIONS: u32 = 500_000;

/// Runs exactly `2 × n` instructions (n ≥ 1): `subs` and `bne`, n times.
fn counted_loop(n: u32) {
    // SAFETY: touches one register and the flags, no memory, no stack.
    unsafe {
        core::arch::asm!(
            ".p2align 3",
            "2:",
            "subs {0}, #1",
            "bne 2b",
            inout(reg) n.max(1) => _,
            options(nomem, nostack),
        );
    }
}

/// Semihosting is slow per call: lines are collected and written in blocks.
struct Out {
    buf: [u8; 16 * 1024],
    len: usize,
    host: Option<hio::HostStream>,
}

impl Out {
    fn flush(&mut self) {
        if let Some(host) = &mut self.host {
            let _ = host.write_all(&self.buf[..self.len]);
        }
        self.len = 0;
    }
}

impl Write for Out {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let bytes = s.as_bytes();
        if self.len + bytes.len() > self.buf.len() {
            self.flush();
        }
        if bytes.len() > self.buf.len() {
            return Err(core::fmt::Error);
        }
        self.buf[self.len..self.len + bytes.len()].copy_from_slice(bytes);
        self.len += bytes.len();
        Ok(())
    }
}

/// SysTick counts between two readings of the down-counter (24 bits).
fn elapsed(start: u32, end: u32) -> u32 {
    start.wrapping_sub(end) & 0x00ff_ffff
}

#[entry]
fn main() -> ! {
    let mut syst = cortex_m::Peripherals::take().map(|p| p.SYST);
    if let Some(s) = &mut syst {
        s.set_clock_source(SystClkSource::Core);
        s.set_reload(0x00ff_ffff);
        s.clear_current();
        s.enable_counter();
    }
    let mut out = Out {
        buf: [0; 16 * 1024],
        len: 0,
        host: hio::hstdout().ok(),
    };
    let code = run(&mut out);
    out.flush();
    debug::exit(code);
    loop {
        cortex_m::asm::wfi();
    }
}

fn run(out: &mut Out) -> debug::ExitStatus {
    let start = SYST::get_current();
    counted_loop(CALIBRATION_ITERATIONS);
    let counts = elapsed(start, SYST::get_current());
    let _ = writeln!(out, "C {} {counts}", 2 * CALIBRATION_ITERATIONS);

    let recording = match Recording::parse(RECORDING) {
        Ok(r) => r,
        Err(e) => {
            let _ = writeln!(out, "X {e}");
            return debug::EXIT_FAILURE;
        }
    };
    let mut replay = Replay::new(&recording);
    let mut passes = 0u32;
    let mut span = (0, 0);
    while let Some(pass) = replay.step(&mut |begin| {
        let now = SYST::get_current();
        if begin { span.0 = now } else { span.1 = now }
    }) {
        let pass = match pass {
            Ok(p) => p,
            Err(e) => {
                let _ = writeln!(out, "X {e}");
                return debug::EXIT_FAILURE;
            }
        };
        passes += 1;
        for event in &pass.events {
            let _ = writeln!(out, "{event}");
        }
        if let Some(state) = &pass.loop_state {
            let _ = writeln!(out, "{state}");
            let _ = writeln!(out, "I {} {}", pass.now_us, elapsed(span.0, span.1));
        }
    }
    match update_cost::measure(&mut SYST::get_current, elapsed) {
        Some(c) => {
            let _ = writeln!(out, "U {} {} {}", c.bytes, c.write, c.verify);
        }
        None => {
            let _ = writeln!(out, "X the signed update was refused");
            return debug::EXIT_FAILURE;
        }
    }
    let _ = writeln!(out, "E {passes}");
    debug::EXIT_SUCCESS
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    if let Ok(mut host) = hio::hstdout() {
        let _ = writeln!(host, "X panic: {info}");
    }
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
