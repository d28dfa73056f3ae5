//! The real-time options of every command that runs the control loop on the
//! wall clock (`run`, `gui`, `calibrate`): one set of flags, flattened into each.

use std::time::Duration;

use pamrig_timing::rt::RtOptions;

/// `--rt-priority`, `--cpu`, `--spin-us`: how the control thread keeps the
/// wall clock. They apply to the control thread alone; a window's renderer
/// and a recording's writer keep the normal scheduling.
#[derive(clap::Args, Debug, Default, Clone, Copy)]
pub(crate) struct RtArgs {
    /// Busy-wait the last US microseconds before each SYNC instead of
    /// sleeping through them (costs a core; 0: off).
    #[arg(long, default_value_t = 0, value_name = "US")]
    pub(crate) spin_us: u64,
    /// Run the control thread under SCHED_FIFO at this priority (1-99)
    /// with the process's memory locked (needs CAP_SYS_NICE and
    /// CAP_IPC_LOCK, or rtprio and memlock limits).
    #[arg(long, value_name = "N",
          value_parser = clap::value_parser!(u8).range(1..=99))]
    pub(crate) rt_priority: Option<u8>,
    /// Pin the control thread to this CPU.
    #[arg(long, value_name = "K")]
    pub(crate) cpu: Option<usize>,
}

impl RtArgs {
    /// Whether any of them was given.
    pub(crate) fn any(&self) -> bool {
        self.spin_us > 0 || self.rt_priority.is_some() || self.cpu.is_some()
    }

    /// Refuses them, naming the first one given, where the loop does not
    /// keep the wall clock (`why`: what it needs instead).
    pub(crate) fn refuse_unless(&self, wall_clock: bool, why: &str) -> anyhow::Result<()> {
        if wall_clock || !self.any() {
            return Ok(());
        }
        let flag = if self.rt_priority.is_some() {
            "--rt-priority"
        } else if self.cpu.is_some() {
            "--cpu"
        } else {
            "--spin-us"
        };
        anyhow::bail!("{flag} needs {why}: without it SYNC does not keep the wall clock")
    }

    /// The scheduling to put the control thread under.
    pub(crate) fn options(&self) -> RtOptions {
        RtOptions {
            priority: self.rt_priority,
            cpu: self.cpu,
        }
    }

    /// The pacer's busy-wait before each SYNC.
    pub(crate) fn spin(&self) -> Duration {
        Duration::from_micros(self.spin_us)
    }
}
