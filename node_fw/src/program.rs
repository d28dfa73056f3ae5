//! The node's program store: where a CiA 302-3 program download (a block
//! download into 0x1F50 sub 1) goes, and what the program control commands
//! of 0x1F51 act on.
//!
//! The SDO server never holds an image: it streams each segment's bytes
//! into a [`ProgramSink`] as they arrive in order, computes the CRC on the
//! way and tells the sink at the end whether it matched. What a sink does
//! with the bytes is its own business: [`RamProgramStore`] keeps them in a
//! buffer (the tests' and the simulated nodes' store), a board's flash slot
//! writer erases and programs pages. [`NoProgramStore`] refuses every
//! download: a node without a store (the board until it has a slot
//! writer) answers a download with "out of memory".
//!
//! An image is valid only once [`ProgramSink::finish`] has been called
//! with `crc_ok`; a sink discards whatever an earlier, unfinished download
//! left when the next [`ProgramSink::begin`] comes. Nothing here checks a
//! signature or boots an image: [`ProgramSink::control`] is where a store
//! that can do so does it.

use pamrig_protocol::AbortCode;
use pamrig_protocol::sdo::Crc16;

/// A CiA 302-3 program control command (a write to 0x1F51 sub 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ProgramCommand {
    /// 0: stop the program.
    Stop,
    /// 1: start the program.
    Start,
    /// 2: reset the program.
    Reset,
    /// 3: clear the program store.
    Clear,
}

impl ProgramCommand {
    /// The command of a written value; `None` outside 0..=3.
    pub const fn from_u8(value: u8) -> Option<Self> {
        Some(match value {
            0 => ProgramCommand::Stop,
            1 => ProgramCommand::Start,
            2 => ProgramCommand::Reset,
            3 => ProgramCommand::Clear,
            _ => return None,
        })
    }

    /// Its value in 0x1F51.
    pub const fn code(self) -> u8 {
        match self {
            ProgramCommand::Stop => 0,
            ProgramCommand::Start => 1,
            ProgramCommand::Reset => 2,
            ProgramCommand::Clear => 3,
        }
    }
}

/// Where a program download goes. Every method answers in bounded time
/// (a board's writer erases a page at most per call) and refuses with the
/// CiA 301 abort code the client is sent.
pub trait ProgramSink {
    /// A download starts; `size` is the image's length if the client
    /// announced it. Discards what an unfinished download left.
    /// [`AbortCode::OUT_OF_MEMORY`] for an image that cannot fit.
    fn begin(&mut self, size: Option<u32>) -> Result<(), AbortCode>;
    /// The image's bytes at `offset`; offsets follow each other without
    /// gaps or repeats (the server writes only data received in order).
    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), AbortCode>;
    /// The download is over: `len` bytes in all, `crc_ok` whether the
    /// CRC matched (or the client computed none). With `crc_ok` false the
    /// image must be discarded.
    fn finish(&mut self, len: u32, crc_ok: bool) -> Result<(), AbortCode>;
    /// A program control command, taken in pre-operational only.
    fn control(&mut self, command: ProgramCommand) -> Result<(), AbortCode>;
    /// The identification of the stored program (0x1F56), 0 for none.
    fn software_id(&self) -> u32;
    /// The running image's firmware version (0x100A), if the store knows
    /// it (a bootloader's store does); `None`: the dictionary's own.
    fn software_version(&self) -> Option<&str> {
        None
    }
    /// The hardware version (0x1009) the running image is built for, if
    /// the store knows it; `None`: the dictionary's own.
    fn hardware_version(&self) -> Option<&str> {
        None
    }
}

/// No program store: every download is refused with
/// [`AbortCode::OUT_OF_MEMORY`] and every control command with
/// [`AbortCode::CANNOT_STORE`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoProgramStore;

impl ProgramSink for NoProgramStore {
    fn begin(&mut self, _size: Option<u32>) -> Result<(), AbortCode> {
        Err(AbortCode::OUT_OF_MEMORY)
    }

    fn write(&mut self, _offset: u32, _bytes: &[u8]) -> Result<(), AbortCode> {
        Err(AbortCode::OUT_OF_MEMORY)
    }

    fn finish(&mut self, _len: u32, _crc_ok: bool) -> Result<(), AbortCode> {
        Err(AbortCode::OUT_OF_MEMORY)
    }

    fn control(&mut self, _command: ProgramCommand) -> Result<(), AbortCode> {
        Err(AbortCode::CANNOT_STORE)
    }

    fn software_id(&self) -> u32 {
        0
    }
}

/// A program store in RAM, of `N` bytes: it keeps the image and records
/// the commands. Its identification (0x1F56) is the CRC-16 of the last
/// complete image. `Start` needs a complete image and only records that
/// it was asked (nothing is verified or booted); `Clear` discards the image.
#[derive(Clone, Debug)]
pub struct RamProgramStore<const N: usize> {
    buf: [u8; N],
    len: usize,
    complete: bool,
    last_command: Option<ProgramCommand>,
}

impl<const N: usize> Default for RamProgramStore<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> RamProgramStore<N> {
    /// An empty store.
    pub const fn new() -> Self {
        Self {
            buf: [0; N],
            len: 0,
            complete: false,
            last_command: None,
        }
    }

    /// The complete image, if there is one.
    pub fn image(&self) -> Option<&[u8]> {
        self.complete.then(|| self.buf.get(..self.len)).flatten()
    }

    /// The bytes written so far, complete or not.
    pub fn written(&self) -> &[u8] {
        self.buf.get(..self.len).unwrap_or_default()
    }

    /// The last control command taken.
    pub fn last_command(&self) -> Option<ProgramCommand> {
        self.last_command
    }
}

impl<const N: usize> ProgramSink for RamProgramStore<N> {
    fn begin(&mut self, size: Option<u32>) -> Result<(), AbortCode> {
        self.len = 0;
        self.complete = false;
        if size.is_some_and(|s| s as usize > N) {
            return Err(AbortCode::OUT_OF_MEMORY);
        }
        Ok(())
    }

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), AbortCode> {
        if offset as usize != self.len {
            return Err(AbortCode::GENERAL);
        }
        let end = self.len + bytes.len();
        let slot = self
            .buf
            .get_mut(self.len..end)
            .ok_or(AbortCode::OUT_OF_MEMORY)?;
        slot.copy_from_slice(bytes);
        self.len = end;
        Ok(())
    }

    fn finish(&mut self, len: u32, crc_ok: bool) -> Result<(), AbortCode> {
        if !crc_ok {
            self.len = 0;
            return Ok(());
        }
        if len as usize != self.len {
            self.len = 0;
            return Err(AbortCode::GENERAL);
        }
        self.complete = true;
        Ok(())
    }

    fn control(&mut self, command: ProgramCommand) -> Result<(), AbortCode> {
        match command {
            ProgramCommand::Start if !self.complete => return Err(AbortCode::DEVICE_STATE),
            ProgramCommand::Clear => {
                self.len = 0;
                self.complete = false;
            }
            _ => {}
        }
        self.last_command = Some(command);
        Ok(())
    }

    fn software_id(&self) -> u32 {
        self.image().map_or(0, |i| u32::from(Crc16::of(i)))
    }
}
