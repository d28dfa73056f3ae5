//! A simulated node's program store: where a program download into 0x1F50
//! goes on the simulated rig. It keeps the image in memory, up to
//! [`SIM_PROGRAM_CAPACITY`] bytes, for as long as the rig runs; nothing
//! is verified or booted. `Start` (0x1F51 = 1) needs a complete image and
//! is only recorded, as are the other commands; `Clear` discards the image.

use pamrig_node_fw::program::{ProgramCommand, ProgramSink};
use pamrig_protocol::AbortCode;
use pamrig_protocol::sdo::Crc16;

/// The largest image a simulated node takes, bytes.
pub const SIM_PROGRAM_CAPACITY: usize = 256 * 1024;

/// A program store in memory.
#[derive(Clone, Debug, Default)]
pub struct MemoryProgramStore {
    data: Vec<u8>,
    complete: bool,
    last_command: Option<ProgramCommand>,
}

impl MemoryProgramStore {
    /// The complete image (its CRC matched), if there is one.
    pub fn image(&self) -> Option<&[u8]> {
        self.complete.then_some(self.data.as_slice())
    }

    /// The bytes written so far, complete or not.
    pub fn written(&self) -> &[u8] {
        &self.data
    }

    /// The last program control command taken.
    pub fn last_command(&self) -> Option<ProgramCommand> {
        self.last_command
    }
}

impl ProgramSink for MemoryProgramStore {
    fn begin(&mut self, size: Option<u32>) -> Result<(), AbortCode> {
        self.data.clear();
        self.complete = false;
        if size.is_some_and(|s| s as usize > SIM_PROGRAM_CAPACITY) {
            return Err(AbortCode::OUT_OF_MEMORY);
        }
        Ok(())
    }

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), AbortCode> {
        if offset as usize != self.data.len() {
            return Err(AbortCode::GENERAL);
        }
        if self.data.len() + bytes.len() > SIM_PROGRAM_CAPACITY {
            return Err(AbortCode::OUT_OF_MEMORY);
        }
        self.data.extend_from_slice(bytes);
        Ok(())
    }

    fn finish(&mut self, len: u32, crc_ok: bool) -> Result<(), AbortCode> {
        if !crc_ok || len as usize != self.data.len() {
            self.data.clear();
            return if crc_ok {
                Err(AbortCode::GENERAL)
            } else {
                Ok(())
            };
        }
        self.complete = true;
        Ok(())
    }

    fn control(&mut self, command: ProgramCommand) -> Result<(), AbortCode> {
        match command {
            ProgramCommand::Start if !self.complete => return Err(AbortCode::DEVICE_STATE),
            ProgramCommand::Clear => {
                self.data.clear();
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
