//! A simulated node's flash, bootloader and firmware update.
//!
//! Each simulated node has the flash a board's bootloader works on: an
//! active slot (the image it runs), an update slot (DFU) and the
//! bootloader's state pages. The bootloader is embassy-boot itself,
//! the library the board's bootloader is built on. It swaps page by page
//! with its progress in the state pages, boots a new image on trial, and
//! rolls it back at the next reset unless the image marked itself booted.
//! Only the flash is simulated ([`NodeFlash`]): 2 KiB pages and 8-byte
//! writes, as on the STM32G474. The flash can lose power after any
//! operation, which is how the tests cut the power at every point of a
//! transfer and of a swap.
//!
//! A simulated "firmware" is the node logic under a version and a build
//! identity: the active slot holds the first 64 bytes of a pamrig image's
//! header and its payload (see [`pamrig_protocol::image`]). The update slot
//! gets the same bytes, so embassy-boot's `verify_and_mark_updated` checks
//! the pamrig signature over the digest it computes itself. A node boots
//! whatever image the active slot holds, and reports its version.

use core::cell::RefCell;

use embassy_boot::{
    AlignedBuffer, BlockingFirmwareUpdater, BootLoader, BootLoaderConfig, FirmwareUpdaterConfig,
    FirmwareUpdaterError, State,
};
use embassy_embedded_hal::flash::partition::BlockingPartition;
use embassy_sync::blocking_mutex::Mutex;
use embassy_sync::blocking_mutex::raw::NoopRawMutex;
use embedded_storage::nor_flash::{
    ErrorType, NorFlash, NorFlashError, NorFlashErrorKind, ReadNorFlash,
};
use pamrig_protocol::image::{self, Board, HEADER_LEN, ImageError, ImageHeader, SIGNED_HEADER_LEN};

/// Flash page (erase unit), bytes: the STM32G474's.
pub const PAGE: usize = 2048;
/// Write unit, bytes: a double word.
pub const WRITE: usize = 8;
/// The active slot, bytes: the largest image (signed header part and payload).
pub const ACTIVE_LEN: usize = 64 * PAGE;
/// The update slot: one page more than the active one, as the swap needs.
pub const DFU_LEN: usize = ACTIVE_LEN + PAGE;
/// The bootloader's state: two pages, as its swap progress for 64 pages
/// needs (2 + 4 words a page).
pub const STATE_LEN: usize = 2 * PAGE;
/// The whole flash the bootloader sees.
pub const FLASH_LEN: usize = ACTIVE_LEN + DFU_LEN + STATE_LEN;
/// The largest payload an image may carry.
pub const MAX_PAYLOAD: usize = ACTIVE_LEN - SIGNED_HEADER_LEN;

/// A flash operation failed: the power is off.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PowerOff;

impl NorFlashError for PowerOff {
    fn kind(&self) -> NorFlashErrorKind {
        NorFlashErrorKind::Other
    }
}

/// The node's flash: active slot, update slot, state pages, erased to 0xFF.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeFlash {
    bytes: Vec<u8>,
    /// Operations (page erases and 8-byte writes) left before the power
    /// fails; `None`: it never does.
    ops_left: Option<u64>,
    /// Operations done since it was made or loaded.
    ops: u64,
}

impl NodeFlash {
    /// An erased flash: no image at all.
    pub fn erased() -> Self {
        Self {
            bytes: vec![0xFF; FLASH_LEN],
            ops_left: None,
            ops: 0,
        }
    }

    /// A flash as it leaves the factory: `image` (a whole pamrig image) in
    /// the active slot, the bootloader in its boot state. The signature is
    /// not checked here: the factory programs what it was given.
    pub fn factory(image_bytes: &[u8]) -> Result<Self, ImageError> {
        let (header, payload) = image::parse(image_bytes)?;
        if payload.len() > MAX_PAYLOAD {
            return Err(ImageError::PayloadLength {
                announced: header.payload_len,
                actual: MAX_PAYLOAD,
            });
        }
        let mut flash = Self::erased();
        let slot = slot_bytes(image_bytes);
        flash.bytes[..slot.len()].copy_from_slice(&slot);
        Ok(flash)
    }

    /// The flash from its raw bytes (a storage file); `None` if it is not
    /// [`FLASH_LEN`] long.
    pub fn from_bytes(bytes: Vec<u8>) -> Option<Self> {
        (bytes.len() == FLASH_LEN).then_some(Self {
            bytes,
            ops_left: None,
            ops: 0,
        })
    }

    /// Its raw bytes, as a storage file keeps them.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// The power fails after `ops` more operations (`None`: never).
    pub fn power_fails_after(&mut self, ops: Option<u64>) {
        self.ops_left = ops;
    }

    /// Whether the power has failed.
    pub fn powered_off(&self) -> bool {
        self.ops_left == Some(0)
    }

    /// Operations done since it was made or loaded (or the power came back).
    pub fn ops(&self) -> u64 {
        self.ops
    }

    /// The power comes back: operations work again; the bytes are what the
    /// last operation left.
    pub fn power_on(&mut self) {
        self.ops_left = None;
        self.ops = 0;
    }

    fn spend(&mut self) -> Result<(), PowerOff> {
        match &mut self.ops_left {
            Some(0) => Err(PowerOff),
            Some(n) => {
                *n -= 1;
                self.ops += 1;
                Ok(())
            }
            None => {
                self.ops += 1;
                Ok(())
            }
        }
    }

    /// The active slot's bytes.
    pub fn active(&self) -> &[u8] {
        &self.bytes[..ACTIVE_LEN]
    }
}

impl ErrorType for NodeFlash {
    type Error = PowerOff;
}

impl ReadNorFlash for NodeFlash {
    const READ_SIZE: usize = 1;

    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), PowerOff> {
        let from = offset as usize;
        let src = self.bytes.get(from..from + bytes.len()).ok_or(PowerOff)?;
        bytes.copy_from_slice(src);
        Ok(())
    }

    fn capacity(&self) -> usize {
        FLASH_LEN
    }
}

impl NorFlash for NodeFlash {
    const WRITE_SIZE: usize = WRITE;
    const ERASE_SIZE: usize = PAGE;

    /// Page by page: a cut leaves the pages before it erased.
    fn erase(&mut self, from: u32, to: u32) -> Result<(), PowerOff> {
        let (from, to) = (from as usize, to as usize);
        if !from.is_multiple_of(PAGE) || !to.is_multiple_of(PAGE) || to > FLASH_LEN || from > to {
            return Err(PowerOff);
        }
        for page in (from..to).step_by(PAGE) {
            self.spend()?;
            self.bytes[page..page + PAGE].fill(0xFF);
        }
        Ok(())
    }

    /// Word by word, as NOR flash programs (bits only go from 1 to 0): a
    /// cut leaves the words before it written.
    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), PowerOff> {
        let offset = offset as usize;
        if !offset.is_multiple_of(WRITE)
            || !bytes.len().is_multiple_of(WRITE)
            || offset + bytes.len() > FLASH_LEN
        {
            return Err(PowerOff);
        }
        for (i, word) in bytes.chunks(WRITE).enumerate() {
            self.spend()?;
            let at = offset + i * WRITE;
            for (dst, src) in self.bytes[at..at + WRITE].iter_mut().zip(word) {
                *dst &= *src;
            }
        }
        Ok(())
    }
}

/// What goes into a slot for an image: the signed part of its header, then
/// its payload.
pub fn slot_bytes(image_bytes: &[u8]) -> Vec<u8> {
    let mut v = Vec::with_capacity(image_bytes.len() - (HEADER_LEN - SIGNED_HEADER_LEN));
    v.extend_from_slice(image_bytes.get(..SIGNED_HEADER_LEN).unwrap_or_default());
    v.extend_from_slice(image_bytes.get(HEADER_LEN..).unwrap_or_default());
    v
}

/// The image header a slot holds, if it holds one.
fn slot_header(slot: &[u8]) -> Option<ImageHeader> {
    let mut h = [0u8; HEADER_LEN];
    h[..SIGNED_HEADER_LEN].copy_from_slice(slot.get(..SIGNED_HEADER_LEN)?);
    let header = ImageHeader::decode(&h).ok()?;
    (header.payload_len as usize <= MAX_PAYLOAD).then_some(header)
}

type Part<'a> = BlockingPartition<'a, NoopRawMutex, NodeFlash>;

/// The three partitions of `flash`.
fn partitions(flash: &Mutex<NoopRawMutex, RefCell<NodeFlash>>) -> (Part<'_>, Part<'_>, Part<'_>) {
    (
        BlockingPartition::new(flash, 0, ACTIVE_LEN as u32),
        BlockingPartition::new(flash, ACTIVE_LEN as u32, DFU_LEN as u32),
        BlockingPartition::new(flash, (ACTIVE_LEN + DFU_LEN) as u32, STATE_LEN as u32),
    )
}

/// How a node came up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Boot {
    /// Its image as before.
    Normal,
    /// A new image, on trial: rolled back at the next reset unless marked booted.
    Trial,
    /// The trial image did not mark itself booted: the one before it is back.
    RolledBack,
}

/// What a node boots.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Booted {
    /// The image in the active slot.
    pub header: ImageHeader,
    /// How it came to be there.
    pub boot: Boot,
}

/// Why a node did not boot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum BootFailure {
    /// The power failed while the bootloader worked; at the next power-on
    /// it goes on where it stopped.
    #[error("the power failed while the bootloader was swapping images")]
    PowerOff,
    /// The active slot holds no image (an erased or damaged flash).
    #[error("the active slot holds no pamrig image: the node cannot boot")]
    NoImage,
}

/// Runs the bootloader on `flash` (a power-on or reset): it finishes or
/// rolls back an update, then the node boots the active slot's image.
pub fn power_on(flash: NodeFlash) -> (NodeFlash, Result<Booted, BootFailure>) {
    let shared = Mutex::<NoopRawMutex, _>::new(RefCell::new(flash));
    let outcome = {
        let (active, dfu, state) = partitions(&shared);
        let mut boot = BootLoader::new(BootLoaderConfig { active, dfu, state });
        let mut page = AlignedBuffer([0u8; PAGE]);
        // prepare_boot answers the state it found: Swap both when it swapped
        // the new image in and when it rolled a trial back. The state it
        // left tells which.
        boot.prepare_boot(&mut page.0).and_then(|found| {
            let left = boot.read_state(&mut page.0)?;
            Ok(match (found, left) {
                (State::Swap, State::Revert) => Boot::RolledBack,
                (State::Swap, _) => Boot::Trial,
                _ => Boot::Normal,
            })
        })
    };
    let flash = shared.into_inner().into_inner();
    let booted = match outcome {
        Err(_) => Err(BootFailure::PowerOff),
        Ok(boot) => match slot_header(flash.active()) {
            None => Err(BootFailure::NoImage),
            Some(header) => Ok(Booted { header, boot }),
        },
    };
    (flash, booted)
}

pub use pamrig_node_fw::update::UpdateError;
use pamrig_node_fw::update::{ImageWriter, UpdateSlot};

/// An image arriving in a simulated node's update slot: the node
/// firmware's own writer ([`pamrig_node_fw::update::ImageWriter`]), the
/// same code the board runs, over the simulated flash.
pub type Update = ImageWriter<PAGE>;

/// A writer for an image into a simulated node's update slot.
pub fn new_update() -> Update {
    ImageWriter::new(Board::Simulated, ACTIVE_LEN)
}

/// The simulated flash as the writer's update slot: embassy-boot's
/// updater over its partitions, made for each call.
impl UpdateSlot for NodeFlash {
    const WRITE_SIZE: usize = WRITE;

    fn write_firmware(&mut self, offset: usize, data: &[u8]) -> Result<(), FirmwareUpdaterError> {
        with_updater(self, |u| u.write_firmware(offset, data))
    }

    fn verify_and_mark_updated(
        &mut self,
        public_key: &[u8; 32],
        signature: &[u8; 64],
        len: u32,
    ) -> Result<(), FirmwareUpdaterError> {
        with_updater(self, |u| {
            u.verify_and_mark_updated(public_key, signature, len)
        })
    }

    fn mark_booted(&mut self) -> Result<(), FirmwareUpdaterError> {
        with_updater(self, |u| u.mark_booted())
    }

    fn state(&mut self) -> Result<State, FirmwareUpdaterError> {
        with_updater(self, |u| u.get_state())
    }
}

fn with_updater<R>(
    flash: &mut NodeFlash,
    f: impl FnOnce(
        &mut BlockingFirmwareUpdater<'_, Part<'_>, Part<'_>>,
    ) -> Result<R, FirmwareUpdaterError>,
) -> Result<R, FirmwareUpdaterError> {
    let shared =
        Mutex::<NoopRawMutex, _>::new(RefCell::new(std::mem::replace(flash, NodeFlash::erased())));
    let result = {
        let (_, dfu, state) = partitions(&shared);
        let mut word = AlignedBuffer([0u8; WRITE]);
        let mut updater =
            BlockingFirmwareUpdater::new(FirmwareUpdaterConfig { dfu, state }, &mut word.0);
        f(&mut updater)
    };
    *flash = shared.into_inner().into_inner();
    result
}

/// The running image marks itself good: no rollback at the next reset.
pub fn mark_booted(flash: &mut NodeFlash) -> Result<(), UpdateError> {
    UpdateSlot::mark_booted(flash).map_err(UpdateError::from)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ed25519_dalek::{Signer as _, SigningKey};

    fn image(key: &SigningKey, version: &str, payload_len: usize, fill: u8) -> Vec<u8> {
        let payload: Vec<u8> = (0..payload_len).map(|i| fill ^ (i as u8)).collect();
        let mut header = ImageHeader {
            board: Board::Simulated,
            version: image::version_field(version).unwrap_or_default(),
            build_id: [fill; 16],
            payload_len: payload_len as u32,
            signature: [0; 64],
        };
        header.signature = key
            .sign(&image::signed_digest(&header, &payload))
            .to_bytes();
        let mut v = header.encode().to_vec();
        v.extend_from_slice(&payload);
        v
    }

    fn key(n: u8) -> SigningKey {
        SigningKey::from_bytes(&[n; 32])
    }

    fn public(n: u8) -> [u8; 32] {
        key(n).verifying_key().to_bytes()
    }

    fn version(flash: NodeFlash) -> (NodeFlash, Result<(String, Boot), BootFailure>) {
        let (flash, booted) = power_on(flash);
        (
            flash,
            booted.map(|b| (b.header.version_str().to_owned(), b.boot)),
        )
    }

    fn download(
        flash: &mut NodeFlash,
        bytes: &[u8],
        key: &[u8; 32],
    ) -> Result<ImageHeader, UpdateError> {
        let mut u = new_update();
        for chunk in bytes.chunks(889) {
            u.write(flash, chunk)?;
        }
        u.finish(flash, key)
    }

    #[test]
    fn an_update_is_swapped_in_on_trial_and_kept_once_marked_booted() {
        let old = image(&key(1), "0.1.0", 20_000, 0x11);
        let new = image(&key(1), "0.2.0", 30_000, 0x22);
        let flash = NodeFlash::factory(&old).unwrap_or_else(|_| NodeFlash::erased());
        let (mut flash, v) = version(flash);
        assert_eq!(v, Ok(("0.1.0".to_owned(), Boot::Normal)));
        let header = download(&mut flash, &new, &public(1));
        assert_eq!(
            header.map(|h| h.version_str().to_owned()),
            Ok("0.2.0".to_owned())
        );
        let (mut flash, v) = version(flash);
        assert_eq!(v, Ok(("0.2.0".to_owned(), Boot::Trial)));
        assert_eq!(
            &flash.active()[..slot_bytes(&new).len()],
            slot_bytes(&new).as_slice()
        );
        assert_eq!(mark_booted(&mut flash), Ok(()));
        let (_, v) = version(flash);
        assert_eq!(v, Ok(("0.2.0".to_owned(), Boot::Normal)));
    }

    #[test]
    fn an_image_that_never_marks_itself_booted_is_rolled_back() {
        let old = image(&key(1), "0.1.0", 5_000, 0x11);
        let new = image(&key(1), "0.2.0", 7_000, 0x22);
        let mut flash = NodeFlash::factory(&old).unwrap_or_else(|_| NodeFlash::erased());
        assert!(download(&mut flash, &new, &public(1)).is_ok());
        let (flash, v) = version(flash);
        assert_eq!(v, Ok(("0.2.0".to_owned(), Boot::Trial)));
        // Reset before it heard the host.
        let (flash, v) = version(flash);
        assert_eq!(v, Ok(("0.1.0".to_owned(), Boot::RolledBack)));
        assert_eq!(
            &flash.active()[..slot_bytes(&old).len()],
            slot_bytes(&old).as_slice()
        );
        let (_, v) = version(flash);
        assert_eq!(v, Ok(("0.1.0".to_owned(), Boot::Normal)));
    }

    #[test]
    fn a_wrongly_signed_or_malformed_image_is_refused_and_nothing_changes() {
        let old = image(&key(1), "0.1.0", 5_000, 0x11);
        let mut flash = NodeFlash::factory(&old).unwrap_or_else(|_| NodeFlash::erased());
        let other = image(&key(2), "6.6.6", 5_000, 0x66);
        assert_eq!(
            download(&mut flash, &other, &public(1)),
            Err(UpdateError::Image(ImageError::Signature))
        );
        let mut tampered = image(&key(1), "0.2.0", 5_000, 0x22);
        let last = tampered.len() - 1;
        tampered[last] ^= 0x80;
        assert_eq!(
            download(&mut flash, &tampered, &public(1)),
            Err(UpdateError::Image(ImageError::Signature))
        );
        let mut u = new_update();
        assert_eq!(
            u.write(&mut flash, &[0u8; 200]),
            Err(UpdateError::Image(ImageError::NotAnImage))
        );
        let short = image(&key(1), "0.2.0", 5_000, 0x22);
        let mut u = new_update();
        assert_eq!(u.write(&mut flash, &short[..3000]), Ok(()));
        assert_eq!(
            u.finish(&mut flash, &public(1)),
            Err(UpdateError::Short(2128))
        );
        let (_, v) = version(flash);
        assert_eq!(v, Ok(("0.1.0".to_owned(), Boot::Normal)));
    }

    /// Every outcome a power cut may leave: the old image or the new one.
    fn boots_old_or_new(flash: NodeFlash, old: &[u8], new: &[u8]) -> (NodeFlash, String) {
        // The power back on: a swap the cut stopped goes on where it stopped.
        let mut flash = flash;
        flash.power_on();
        let (flash, booted) = power_on(flash);
        match booted {
            Ok(b) => {
                let v = b.header.version_str().to_owned();
                let expected = if v == "0.1.0" { old } else { new };
                let slot = slot_bytes(expected);
                assert_eq!(&flash.active()[..slot.len()], slot.as_slice(), "{v}");
                (flash, v)
            }
            Err(BootFailure::PowerOff) => unreachable!("no cut was set"),
            Err(BootFailure::NoImage) => unreachable!("the node lost every image"),
        }
    }

    #[test]
    fn a_power_cut_at_every_sixteenth_of_the_transfer_and_of_the_swap_leaves_a_bootable_node() {
        let old = image(&key(1), "0.1.0", 40_000, 0x11);
        let new = image(&key(1), "0.2.0", 50_000, 0x22);
        let factory = NodeFlash::factory(&old).unwrap_or_else(|_| NodeFlash::erased());

        // How many flash operations the transfer and the swap take.
        let mut counted = factory.clone();
        assert!(download(&mut counted, &new, &public(1)).is_ok());
        let transfer_ops = counted.ops();
        counted.power_on();
        let (swapped, _) = power_on(counted);
        let swap_ops = swapped.ops();
        assert!(
            transfer_ops > 16 && swap_ops > 16,
            "{transfer_ops} {swap_ops}"
        );

        for k in 0..16u64 {
            // Cut during the transfer: the old image boots.
            let mut flash = factory.clone();
            flash.power_fails_after(Some(transfer_ops * k / 16));
            assert!(download(&mut flash, &new, &public(1)).is_err());
            let (_, v) = boots_old_or_new(flash, &old, &new);
            assert_eq!(v, "0.1.0", "cut at {k}/16 of the transfer");

            // Cut during the swap: at the next power-on the bootloader goes
            // on, and the new image boots on trial.
            let mut flash = factory.clone();
            assert!(download(&mut flash, &new, &public(1)).is_ok());
            flash.power_on();
            flash.power_fails_after(Some(swap_ops * k / 16));
            let (flash, booted) = power_on(flash);
            assert!(
                booted.is_err(),
                "the swap ran to its end before the cut at {k}/16"
            );
            let (flash, v) = boots_old_or_new(flash, &old, &new);
            assert_eq!(v, "0.2.0", "cut at {k}/16 of the swap");
            // Never marked booted: the next reset brings the old one back,
            // and a cut during that revert is survived too.
            let mut flash = flash;
            flash.power_fails_after(Some(swap_ops * k / 16));
            let (flash, _) = power_on(flash);
            let (_, v) = boots_old_or_new(flash, &old, &new);
            assert_eq!(v, "0.1.0", "cut at {k}/16 of the revert");
        }
    }
}
