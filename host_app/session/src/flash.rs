//! Firmware update of one node over the bus (`pamrig node flash`): the
//! host's checks, the program download into 0x1F50 by block transfer, the
//! reset into the new image and the check of what the node then runs.
//!
//! The steps, each refused in words when it fails:
//! 1. the file is a pamrig image, and its signature verifies against the
//!    given public key (before a byte is sent);
//! 2. the node is heard, and it is not operational (a flash during a run
//!    is refused: stop the run first);
//! 3. the node's board (its hardware version, 0x1009) is the image's;
//! 4. the node is put in pre-operational and the image downloaded by block
//!    transfer with CRC; the node checks the signature again itself and
//!    refuses a bad one with an SDO abort and an EMCY;
//! 5. the flash status (0x1F57) says no error;
//! 6. program control Start (0x1F51 = 1): the node resets, its bootloader
//!    swaps the image in and boots it on trial;
//! 7. its boot-up is awaited, and 0x100A (firmware version) and 0x1F56
//!    (software identification, the build id's first four bytes) must be
//!    the image's;
//! 8. unless told not to, the node is started (NMT start), which is when an
//!    image on trial marks itself booted, and put back in pre-operational.
//!    An image left on trial is rolled back at the node's next reset.

use pamrig_protocol::image::{self, Board, ImageError, ImageHeader};
use pamrig_protocol::{NmtCommandSpecifier, NmtState, NodeId};

use crate::sdo_client::{SdoError, block_download, download, upload};
use crate::{Session, SessionError};

/// How long the host waits to hear a node, and for its boot-up after the
/// reset, s (of the link's clock and of the wall clock both).
pub const WAIT_S: f64 = 3.0;

/// Why a flash was refused or failed.
#[derive(Debug, thiserror::Error)]
pub enum FlashError {
    /// The file is no usable pamrig image.
    #[error("not a pamrig firmware image: {0}")]
    NotAnImage(ImageError),
    /// Its signature does not verify against the key given.
    #[error("the image is refused before sending a byte: {0}")]
    Signature(ImageError),
    /// The node was not heard.
    #[error("node {node}: not heard on the bus within {waited_s} s")]
    NotHeard {
        /// The node.
        node: NodeId,
        /// How long the host listened.
        waited_s: f64,
    },
    /// The node is operational: an experiment may be running.
    #[error(
        "node {0} is operational (an experiment is running on it): a flash during a run is refused; stop the run first (the node then goes back to pre-operational)"
    )]
    Operational(NodeId),
    /// The node's hardware version is no pamrig board's.
    #[error(
        "node {node} reports hardware version {hardware:?}, no pamrig board's: no image is sent"
    )]
    UnknownBoard {
        /// The node.
        node: NodeId,
        /// Its 0x1009.
        hardware: String,
    },
    /// The image is for another board.
    #[error("the image is for the {image} board, node {node} is a {board} node: no image is sent")]
    WrongBoard {
        /// The node.
        node: NodeId,
        /// The image's board.
        image: &'static str,
        /// The node's.
        board: &'static str,
    },
    /// An SDO transfer failed (the node's refusal among them).
    #[error(transparent)]
    Sdo(#[from] SdoError),
    /// The link failed.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// The flash status says the download did not complete.
    #[error("node {node}: flash status 0x{status:08X} after the download (error code {}), the image is not kept", status >> 1)]
    FlashStatus {
        /// The node.
        node: NodeId,
        /// Its 0x1F57.
        status: u32,
    },
    /// No boot-up came after the reset.
    #[error("node {node}: no boot-up within {waited_s} s of the reset into the new image")]
    NoBootUp {
        /// The node.
        node: NodeId,
        /// How long the host waited.
        waited_s: f64,
    },
    /// The node runs another image than the one sent.
    #[error(
        "node {node} runs firmware {found:?} (software id 0x{found_id:08X}) after the reset, not {expected:?} (0x{expected_id:08X})"
    )]
    Version {
        /// The node.
        node: NodeId,
        /// The image's version.
        expected: String,
        /// The image's software id.
        expected_id: u32,
        /// What the node reports in 0x100A.
        found: String,
        /// What it reports in 0x1F56.
        found_id: u32,
    },
}

/// What a flash did.
#[derive(Clone, Debug, PartialEq)]
pub struct Flashed {
    /// The image's header.
    pub header: ImageHeader,
    /// The firmware version the node ran before.
    pub previous_version: String,
    /// The version it runs now (0x100A).
    pub version: String,
    /// Its software identification (0x1F56).
    pub software_id: u32,
    /// Whether the node was started so that the image marked itself booted.
    pub confirmed: bool,
    /// Bytes downloaded.
    pub bytes: usize,
    /// The download's time on the link's clock, s.
    pub transfer_s: f64,
}

/// The software identification (0x1F56) a node reports for an image: its
/// build identity's first four bytes, big-endian.
pub fn software_id(header: &ImageHeader) -> u32 {
    header.software_id()
}

/// The host's check of an image file: a pamrig image, and with
/// `public_key` its signature verifies (for the board it names; the
/// node's board is checked once it is heard).
pub fn check_image(bytes: &[u8], public_key: Option<&[u8; 32]>) -> Result<ImageHeader, FlashError> {
    let (header, _) = image::parse(bytes).map_err(FlashError::NotAnImage)?;
    if let Some(key) = public_key {
        image::verify(bytes, header.board, key).map_err(FlashError::Signature)?;
    }
    Ok(header)
}

/// What [`flash`] is to do.
#[derive(Clone, Copy, Debug)]
pub struct FlashSpec<'a> {
    /// The node.
    pub node: NodeId,
    /// The image file's bytes.
    pub image: &'a [u8],
    /// The key the host checks the signature against; `None` skips the
    /// host's check (the node still checks).
    pub public_key: Option<&'a [u8; 32]>,
    /// Start the node after the check so the image marks itself booted.
    pub confirm: bool,
}

/// Runs SYNC cycles until `done` holds, for at most [`WAIT_S`]; whether it
/// came. (SYNC is harmless to nodes that are not operational, and moves a
/// lockstep rig's clock.)
fn wait_for(
    session: &mut Session,
    mut done: impl FnMut(&Session) -> bool,
) -> Result<bool, SessionError> {
    let wall = std::time::Instant::now();
    let t0 = session.time_s();
    loop {
        if done(session) {
            return Ok(true);
        }
        let waited = (session.time_s() - t0).min(wall.elapsed().as_secs_f64());
        if waited > WAIT_S {
            return Ok(false);
        }
        session.cycle()?;
    }
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn u32_of(bytes: &[u8]) -> u32 {
    let mut w = [0u8; 4];
    for (o, b) in w.iter_mut().zip(bytes) {
        *o = *b;
    }
    u32::from_le_bytes(w)
}

/// Flashes `spec.image` into `spec.node` (see the module's steps);
/// `progress(sent, total)` follows the download.
pub fn flash(
    session: &mut Session,
    spec: FlashSpec<'_>,
    progress: impl FnMut(usize, usize),
) -> Result<Flashed, FlashError> {
    let node = spec.node;
    let header = check_image(spec.image, spec.public_key)?;
    let id = node.get();
    if !wait_for(session, |s| s.heard().contains_key(&id))? {
        return Err(FlashError::NotHeard {
            node,
            waited_s: WAIT_S,
        });
    }
    if session
        .heard()
        .get(&id)
        .is_some_and(|h| h.nmt == NmtState::Operational)
    {
        return Err(FlashError::Operational(node));
    }
    let hardware = text(&upload(session, node, 0x1009, 0)?);
    let board =
        Board::from_hardware_version(&hardware).ok_or_else(|| FlashError::UnknownBoard {
            node,
            hardware: hardware.clone(),
        })?;
    if board != header.board {
        return Err(FlashError::WrongBoard {
            node,
            image: header.board.name(),
            board: board.name(),
        });
    }
    let previous_version = text(&upload(session, node, 0x100A, 0)?);
    session.nmt_node(NmtCommandSpecifier::EnterPreOperational, node)?;
    let t0 = session.time_s();
    block_download(session, node, 0x1F50, 1, spec.image, progress)?;
    let transfer_s = session.time_s() - t0;
    let status = u32_of(&upload(session, node, 0x1F57, 1)?);
    if status != 0 {
        return Err(FlashError::FlashStatus { node, status });
    }
    let boot_ups = session.heard().get(&id).map_or(0, |h| h.boot_ups);
    download(session, node, 0x1F51, 1, &[1], false)?;
    let booted = wait_for(session, |s| {
        s.heard().get(&id).is_some_and(|h| h.boot_ups > boot_ups)
    })?;
    if !booted {
        return Err(FlashError::NoBootUp {
            node,
            waited_s: WAIT_S,
        });
    }
    let version = text(&upload(session, node, 0x100A, 0)?);
    let found_id = u32_of(&upload(session, node, 0x1F56, 1)?);
    let expected_id = software_id(&header);
    if version != header.version_str() || found_id != expected_id {
        return Err(FlashError::Version {
            node,
            expected: header.version_str().to_owned(),
            expected_id,
            found: version,
            found_id,
        });
    }
    if spec.confirm {
        session.nmt_node(NmtCommandSpecifier::Start, node)?;
        session.nmt_node(NmtCommandSpecifier::EnterPreOperational, node)?;
    }
    Ok(Flashed {
        header,
        previous_version,
        version,
        software_id: found_id,
        confirmed: spec.confirm,
        bytes: spec.image.len(),
        transfer_s,
    })
}
