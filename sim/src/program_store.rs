//! A simulated node's program store: its flash and bootloader
//! ([`crate::firmware`]) behind the node's 0x1F50/0x1F51.
//!
//! A program download into 0x1F50 streams into the update slot
//! through the node firmware's own store, [`SlotStore`] (the board runs the
//! same code): the header is checked as soon as its 128 bytes are in,
//! pages go to flash as they fill, and the end of the transfer verifies the
//! signature against the trusted public key and marks the image for the
//! swap. Program control Start (0x1F51 = 1), or an NMT reset node, resets
//! the node: the bootloader runs, swaps a marked image in and boots it on
//! trial. The image marks itself booted when the node enters operational
//! (the host has started it); one that never got there is rolled back at
//! the next reset.
//!
//! With a file ([`NodeFirmware::load`], `pamrig-sim --storage DIR`) the
//! whole flash is written to it after every flash operation that changed
//! it, to a temporary file renamed over the old one: a crash between two
//! operations leaves the file of the one before, never a torn one.
//!
//! A node whose file does not exist starts from the factory image
//! ([`factory_image`]): this crate's version, signed with the simulated
//! rig's development key ([`DEV_SECRET_KEY`]). That key is public (it is
//! in this source): the simulated bootloader trusts it unless it is given
//! another public key (`pamrig-sim --trusted-key FILE.pub`).

use std::path::{Path, PathBuf};

use pamrig_node_fw::program::{ProgramCommand, ProgramSink};
use pamrig_node_fw::update::SlotStore;
use pamrig_protocol::AbortCode;
use pamrig_protocol::image::{self, Board, HEADER_LEN, ImageHeader};

use crate::firmware::{
    ACTIVE_LEN, Boot, BootFailure, Booted, MAX_PAYLOAD, NodeFlash, PAGE, UpdateError, power_on,
};

/// The simulated rig's development signing key (an ed25519 seed). It is
/// no secret: it signs the factory image, and images for a simulated
/// bootloader left to trust it.
pub const DEV_SECRET_KEY: [u8; 32] = *b"pamrig simulated rig: dev key 01";

/// The public half of [`DEV_SECRET_KEY`]: what a simulated bootloader
/// trusts by default.
pub fn dev_public_key() -> [u8; 32] {
    image::public_key(&DEV_SECRET_KEY)
}

/// The largest image a simulated node takes, bytes (header and payload).
pub const SIM_PROGRAM_CAPACITY: usize = HEADER_LEN + MAX_PAYLOAD;

/// The factory image's build identity.
pub const FACTORY_BUILD_ID: [u8; 16] = *b"pamrig-sim fctry";

/// A simulated node's firmware payload: what it runs, in words. The node
/// logic is this crate's (`pamrig-node-fw`); the image only gives it a
/// version and a build identity.
pub fn firmware_payload(version: &str) -> Vec<u8> {
    format!(
        "pamrig simulated driver node firmware {version}: the node logic of pamrig-node-fw {}\n",
        env!("CARGO_PKG_VERSION")
    )
    .into_bytes()
}

/// A signed image for a simulated node: `payload` under `version` and
/// `build_id`, signed with `secret`. `None` for a version that is not 1 to
/// 16 bytes or a payload larger than a slot.
pub fn signed_image(
    secret: &[u8; 32],
    version: &str,
    build_id: [u8; 16],
    payload: &[u8],
) -> Option<Vec<u8>> {
    if payload.len() > MAX_PAYLOAD {
        return None;
    }
    let mut header = ImageHeader {
        board: Board::Simulated,
        version: image::version_field(version)?,
        build_id,
        payload_len: u32::try_from(payload.len()).ok()?,
        signature: [0; 64],
    };
    image::sign(&mut header, payload, secret);
    let mut bytes = header.encode().to_vec();
    bytes.extend_from_slice(payload);
    Some(bytes)
}

/// The image a simulated node leaves the factory with: this crate's
/// version, signed with the development key (made once per process).
pub fn factory_image() -> &'static [u8] {
    static IMAGE: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    IMAGE.get_or_init(|| {
        let version = env!("CARGO_PKG_VERSION");
        signed_image(
            &DEV_SECRET_KEY,
            version,
            FACTORY_BUILD_ID,
            &firmware_payload(version),
        )
        .unwrap_or_default()
    })
}

/// A node's flash file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum FirmwareFileError {
    /// Reading or writing it failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// It is not a simulated node's flash.
    #[error(
        "{path}: {len} bytes, not a simulated node's flash ({expected} bytes); move it away to start from the factory image"
    )]
    Length {
        /// The file.
        path: PathBuf,
        /// Its length.
        len: usize,
        /// A flash's.
        expected: usize,
    },
    /// Its active slot holds no image the node can boot.
    #[error("{path}: {source}; move it away to start from the factory image")]
    Boot {
        /// The file.
        path: PathBuf,
        /// Why.
        source: BootFailure,
    },
}

/// One simulated node's flash, bootloader and running image. Its program
/// store is the node firmware's own ([`SlotStore`], as on the board), over
/// the simulated flash; around it, the bootloader runs at each reset and
/// the flash is kept in a file.
pub struct NodeFirmware {
    store: SlotStore<NodeFlash, PAGE>,
    /// What the bootloader booted; `Err`: the node does not run.
    running: Result<Booted, BootFailure>,
    file: Option<PathBuf>,
    storage_error: Option<String>,
}

impl core::fmt::Debug for NodeFirmware {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("NodeFirmware")
            .field("running", &self.running)
            .field("staged", &self.store.staged())
            .field("file", &self.file)
            .finish_non_exhaustive()
    }
}

impl NodeFirmware {
    /// A node fresh from the factory, trusting `trusted_key`, kept in memory.
    pub fn factory(trusted_key: [u8; 32]) -> Self {
        let flash = NodeFlash::factory(factory_image()).unwrap_or_else(|_| NodeFlash::erased());
        Self::on_flash(flash, trusted_key, None)
    }

    /// A node on `flash` as it is (a test's flash, cut power and all),
    /// powered on; in memory.
    pub fn from_flash(flash: NodeFlash, trusted_key: [u8; 32]) -> Self {
        Self::on_flash(flash, trusted_key, None)
    }

    fn on_flash(flash: NodeFlash, trusted_key: [u8; 32], file: Option<PathBuf>) -> Self {
        let (flash, running) = power_on(flash);
        let header = running.as_ref().ok().map(|b| b.header);
        Self {
            store: SlotStore::new(flash, Board::Simulated, ACTIVE_LEN, trusted_key, header),
            running,
            file,
            storage_error: None,
        }
    }

    /// The node whose flash is kept in `path`: read from it (a missing file
    /// is a factory-fresh node, written there at once), powered on.
    pub fn load(path: &Path, trusted_key: [u8; 32]) -> Result<Self, FirmwareFileError> {
        let io = |source| FirmwareFileError::Io {
            path: path.to_owned(),
            source,
        };
        let flash = match std::fs::read(path) {
            Ok(bytes) => {
                let len = bytes.len();
                NodeFlash::from_bytes(bytes).ok_or_else(|| FirmwareFileError::Length {
                    path: path.to_owned(),
                    len,
                    expected: crate::firmware::FLASH_LEN,
                })?
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                NodeFlash::factory(factory_image()).unwrap_or_else(|_| NodeFlash::erased())
            }
            Err(e) => return Err(io(e)),
        };
        let fw = Self::on_flash(flash, trusted_key, Some(path.to_owned()));
        if let Err(source) = fw.running {
            return Err(FirmwareFileError::Boot {
                path: path.to_owned(),
                source,
            });
        }
        write_atomically(path, fw.store.slot().bytes()).map_err(io)?;
        Ok(fw)
    }

    /// The flash.
    pub fn flash(&self) -> &NodeFlash {
        self.store.slot()
    }

    /// The flash, to cut its power.
    pub fn flash_mut(&mut self) -> &mut NodeFlash {
        self.store.slot_mut()
    }

    /// The public key images must be signed for.
    pub fn set_trusted_key(&mut self, key: [u8; 32]) {
        self.store.set_public_key(key);
    }

    /// What the node runs: its image and how it booted; `Err` if the
    /// bootloader could not boot it (the power failed during a swap, or no
    /// image).
    pub fn running(&self) -> Result<&Booted, BootFailure> {
        self.running.as_ref().map_err(|e| *e)
    }

    /// Whether the node runs (its bootloader booted an image).
    pub fn runs(&self) -> bool {
        self.running.is_ok()
    }

    /// The image verified and waiting for the reset, if any.
    pub fn staged(&self) -> Option<&ImageHeader> {
        self.store.staged()
    }

    /// The last update the node refused, and why.
    pub fn refused(&self) -> Option<&UpdateError> {
        self.store.refused()
    }

    /// The last program control command taken.
    pub fn last_command(&self) -> Option<ProgramCommand> {
        self.store.last_command()
    }

    /// The last failure to write the flash file, taken.
    pub fn take_storage_error(&mut self) -> Option<String> {
        self.storage_error.take()
    }

    /// Whether program control asked for a reset since the last call.
    pub fn take_reset_request(&mut self) -> bool {
        self.store.take_reset()
    }

    /// A reset or power-on: the bootloader runs (finishes or rolls back a
    /// swap), then the node boots the active slot's image. The power comes
    /// back first if it had failed and `power_back` is set.
    pub fn reboot(&mut self, power_back: bool) -> Result<&Booted, BootFailure> {
        let flash = self.store.slot_mut();
        if power_back {
            flash.power_on();
        }
        let (flash, running) = power_on(std::mem::replace(flash, NodeFlash::erased()));
        *self.store.slot_mut() = flash;
        self.store.rebooted(running.as_ref().ok().map(|b| b.header));
        self.running = running;
        self.save();
        self.running()
    }

    /// The node entered `state`: operational means the host started it, so
    /// an image on trial marks itself booted.
    pub fn on_nmt_state(&mut self, state: pamrig_protocol::NmtState) {
        if state != pamrig_protocol::NmtState::Operational {
            return;
        }
        if let Ok(b) = &mut self.running
            && b.boot == Boot::Trial
            && self.store.mark_booted().is_ok()
        {
            b.boot = Boot::Normal;
            self.save();
        }
    }

    /// Runs a flash operation and writes the file if it changed the flash.
    fn flash_op<R>(&mut self, op: impl FnOnce(&mut SlotStore<NodeFlash, PAGE>) -> R) -> R {
        let before = self.store.slot().ops();
        let r = op(&mut self.store);
        if self.store.slot().ops() != before {
            self.save();
        }
        r
    }

    fn save(&mut self) {
        if let Some(path) = &self.file
            && let Err(e) = write_atomically(path, self.store.slot().bytes())
        {
            self.storage_error = Some(format!("{}: {e}", path.display()));
        }
    }
}

/// Writes `bytes` to `path` by a temporary file beside it, synced and
/// renamed over it.
fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write as _;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let mut file = std::fs::File::create(&tmp)?;
    file.write_all(bytes)?;
    file.sync_all()?;
    std::fs::rename(&tmp, path)
}

impl ProgramSink for NodeFirmware {
    fn begin(&mut self, size: Option<u32>) -> Result<(), AbortCode> {
        self.flash_op(|s| s.begin(size))
    }

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), AbortCode> {
        self.flash_op(|s| s.write(offset, bytes))
    }

    fn finish(&mut self, len: u32, crc_ok: bool) -> Result<(), AbortCode> {
        self.flash_op(|s| s.finish(len, crc_ok))
    }

    fn control(&mut self, command: ProgramCommand) -> Result<(), AbortCode> {
        self.flash_op(|s| s.control(command))
    }

    fn software_id(&self) -> u32 {
        self.store.software_id()
    }

    fn software_version(&self) -> Option<&str> {
        self.store.software_version()
    }

    fn hardware_version(&self) -> Option<&str> {
        self.store.hardware_version()
    }
}
