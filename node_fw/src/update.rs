//! A signed pamrig image streamed into the update slot of embassy-boot.
//!
//! The SDO server hands a program download's bytes over in order
//! ([`ProgramSink`]); [`ImageWriter`] turns them into the update slot's
//! contents: the 128-byte image header is collected and checked (magic,
//! format, board, length) before any flash is touched, then the slot gets
//! the header's signed first 64 bytes and the payload, a flash page at a
//! time through embassy-boot's [`BlockingFirmwareUpdater`]. At the end
//! embassy-boot hashes the slot (SHA-512), which is exactly the digest the
//! image's ed25519 signature is over ([`pamrig_protocol::image`]), checks
//! the signature against the public key the firmware carries, and marks
//! the slot to be swapped in at the next reset.
//!
//! [`SlotStore`] is the [`ProgramSink`] a node with flash uses: the board
//! over its DFU partition, the simulated node over its simulated flash.
//! Nothing here allocates; the page buffer is `PAGE` bytes.

use embassy_boot::{BlockingFirmwareUpdater, FirmwareUpdaterError, State};
use embedded_storage::nor_flash::{
    ErrorType, NorFlash, NorFlashError, NorFlashErrorKind, ReadNorFlash,
};
use pamrig_protocol::AbortCode;
use pamrig_protocol::image::{Board, HEADER_LEN, ImageError, ImageHeader, SIGNED_HEADER_LEN};

use crate::program::{ProgramCommand, ProgramSink};

/// Why an update was refused or lost.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum UpdateError {
    /// The image is malformed, for another board, or its signature does
    /// not verify.
    #[error(transparent)]
    Image(#[from] ImageError),
    /// Larger than the slot.
    #[error("a payload of {0} bytes does not fit the update slot")]
    TooLarge(u32),
    /// Shorter than the board's code offset: no code in it.
    #[error("a payload of {0} bytes holds no code for this board")]
    NoCode(u32),
    /// More bytes than the header announced.
    #[error("more bytes than the image's header announced")]
    Overrun,
    /// Fewer.
    #[error("the transfer ended {0} bytes short of the image")]
    Short(usize),
    /// The running image is on trial: it must be marked booted before it
    /// takes another.
    #[error("the running image is on trial: an update waits until it is marked booted")]
    OnTrial,
    /// A write or an erase failed.
    #[error("the flash failed")]
    Flash,
}

impl UpdateError {
    /// The CiA 301 abort code a program download is refused with.
    pub const fn abort_code(self) -> AbortCode {
        match self {
            // "Data cannot be transferred or stored to the application":
            // the image is well formed, its signature is not the key's.
            UpdateError::Image(ImageError::Signature | ImageError::Key) => AbortCode::CANNOT_STORE,
            // Not an image, or not one for this node: an invalid value.
            UpdateError::Image(_) | UpdateError::NoCode(_) => AbortCode::INVALID_VALUE,
            UpdateError::TooLarge(_) => AbortCode::OUT_OF_MEMORY,
            UpdateError::Overrun => AbortCode::LENGTH_TOO_HIGH,
            UpdateError::Short(_) => AbortCode::LENGTH_TOO_LOW,
            UpdateError::OnTrial => AbortCode::DEVICE_STATE,
            UpdateError::Flash => AbortCode::GENERAL,
        }
    }
}

impl From<FirmwareUpdaterError> for UpdateError {
    fn from(e: FirmwareUpdaterError) -> Self {
        match e {
            FirmwareUpdaterError::Signature(_) => UpdateError::Image(ImageError::Signature),
            FirmwareUpdaterError::BadState => UpdateError::OnTrial,
            FirmwareUpdaterError::Flash(_) => UpdateError::Flash,
        }
    }
}

/// The update slot as the writer needs it: embassy-boot's
/// [`BlockingFirmwareUpdater`] on a board; a simulated node's flash makes
/// one for each call.
pub trait UpdateSlot {
    /// The flash's programming unit, bytes.
    const WRITE_SIZE: usize;
    /// Writes `data` (whole programming units) at `offset`, erasing each
    /// page the first time it is written.
    fn write_firmware(&mut self, offset: usize, data: &[u8]) -> Result<(), FirmwareUpdaterError>;
    /// Checks `signature` over the SHA-512 of the slot's first `len` bytes
    /// against `public_key`, and marks the slot to be swapped in.
    fn verify_and_mark_updated(
        &mut self,
        public_key: &[u8; 32],
        signature: &[u8; 64],
        len: u32,
    ) -> Result<(), FirmwareUpdaterError>;
    /// Marks the running image good: no rollback.
    fn mark_booted(&mut self) -> Result<(), FirmwareUpdaterError>;
    /// The bootloader's state as the running image sees it.
    fn state(&mut self) -> Result<State, FirmwareUpdaterError>;
}

impl<DFU: NorFlash, STATE: NorFlash> UpdateSlot for BlockingFirmwareUpdater<'_, DFU, STATE> {
    const WRITE_SIZE: usize = DFU::WRITE_SIZE;

    fn write_firmware(&mut self, offset: usize, data: &[u8]) -> Result<(), FirmwareUpdaterError> {
        BlockingFirmwareUpdater::write_firmware(self, offset, data)
    }

    fn verify_and_mark_updated(
        &mut self,
        public_key: &[u8; 32],
        signature: &[u8; 64],
        len: u32,
    ) -> Result<(), FirmwareUpdaterError> {
        BlockingFirmwareUpdater::verify_and_mark_updated(self, public_key, signature, len)
    }

    fn mark_booted(&mut self) -> Result<(), FirmwareUpdaterError> {
        BlockingFirmwareUpdater::mark_booted(self)
    }

    fn state(&mut self) -> Result<State, FirmwareUpdaterError> {
        self.get_state()
    }
}

/// An image on its way into the update slot, `PAGE` bytes (the flash's
/// erase unit) at a time.
#[derive(Clone, Debug)]
pub struct ImageWriter<const PAGE: usize> {
    board: Board,
    slot_capacity: usize,
    header_bytes: [u8; HEADER_LEN],
    header_have: usize,
    header: Option<ImageHeader>,
    page: [u8; PAGE],
    pending: usize,
    written: usize,
}

impl<const PAGE: usize> ImageWriter<PAGE> {
    /// A writer for images of `board` into a slot of `slot_capacity` bytes.
    pub const fn new(board: Board, slot_capacity: usize) -> Self {
        Self {
            board,
            slot_capacity,
            header_bytes: [0; HEADER_LEN],
            header_have: 0,
            header: None,
            page: [0xFF; PAGE],
            pending: 0,
            written: 0,
        }
    }

    /// Forgets what an earlier transfer left.
    pub fn reset(&mut self) {
        *self = Self::new(self.board, self.slot_capacity);
    }

    /// The header, once its 128 bytes have come and passed the checks.
    pub fn header(&self) -> Option<&ImageHeader> {
        self.header.as_ref()
    }

    /// The largest payload the slot takes.
    pub const fn max_payload(&self) -> usize {
        self.slot_capacity.saturating_sub(SIGNED_HEADER_LEN)
    }

    fn slot_len(&self) -> usize {
        self.header
            .map_or(0, |h| SIGNED_HEADER_LEN + h.payload_len as usize)
    }

    /// The next bytes of the image.
    pub fn write<U: UpdateSlot>(
        &mut self,
        updater: &mut U,
        mut bytes: &[u8],
    ) -> Result<(), UpdateError> {
        if self.header.is_none() {
            let take = (HEADER_LEN - self.header_have).min(bytes.len());
            let (head, rest) = bytes.split_at(take);
            self.header_bytes[self.header_have..self.header_have + take].copy_from_slice(head);
            self.header_have += take;
            bytes = rest;
            if self.header_have < HEADER_LEN {
                return Ok(());
            }
            let header = self.check_header()?;
            self.header = Some(header);
            let signed = self.header_bytes;
            self.push(updater, &signed[..SIGNED_HEADER_LEN])?;
        }
        if self.written + self.pending + bytes.len() > self.slot_len() {
            return Err(UpdateError::Overrun);
        }
        self.push(updater, bytes)
    }

    fn check_header(&self) -> Result<ImageHeader, UpdateError> {
        let header = ImageHeader::decode(&self.header_bytes)?;
        if header.board != self.board {
            return Err(ImageError::WrongBoard {
                image: header.board.name(),
                node: self.board.name(),
            }
            .into());
        }
        if header.payload_len as usize > self.max_payload() {
            return Err(UpdateError::TooLarge(header.payload_len));
        }
        if (header.payload_len as usize) < self.board.payload_pad() {
            return Err(UpdateError::NoCode(header.payload_len));
        }
        Ok(header)
    }

    /// Buffers `bytes`, writing each page as it fills.
    fn push<U: UpdateSlot>(
        &mut self,
        updater: &mut U,
        mut bytes: &[u8],
    ) -> Result<(), UpdateError> {
        while !bytes.is_empty() {
            let take = (PAGE - self.pending).min(bytes.len());
            let (head, rest) = bytes.split_at(take);
            self.page[self.pending..self.pending + take].copy_from_slice(head);
            self.pending += take;
            bytes = rest;
            if self.pending == PAGE {
                self.flush(updater)?;
            }
        }
        Ok(())
    }

    /// Writes the buffered bytes, padded with 0xFF to whole flash words.
    fn flush<U: UpdateSlot>(&mut self, updater: &mut U) -> Result<(), UpdateError> {
        if self.pending == 0 {
            return Ok(());
        }
        let words = self.pending.div_ceil(U::WRITE_SIZE) * U::WRITE_SIZE;
        let chunk = self.page.get(..words.min(PAGE)).ok_or(UpdateError::Flash)?;
        updater.write_firmware(self.written, chunk)?;
        self.written += self.pending;
        self.pending = 0;
        self.page.fill(0xFF);
        Ok(())
    }

    /// The transfer is over: the last bytes go to flash, embassy-boot
    /// checks the signature over the slot against `public_key` and marks
    /// the image to be swapped in at the next reset. The image's header
    /// on success; on an error the slot is not marked and the running
    /// image stays.
    pub fn finish<U: UpdateSlot>(
        &mut self,
        updater: &mut U,
        public_key: &[u8; 32],
    ) -> Result<ImageHeader, UpdateError> {
        let Some(header) = self.header else {
            return Err(UpdateError::Short(HEADER_LEN - self.header_have));
        };
        let slot_len = self.slot_len();
        let have = self.written + self.pending;
        if have < slot_len {
            return Err(UpdateError::Short(slot_len - have));
        }
        self.flush(updater)?;
        // The checks above keep the length within the slot, which
        // embassy-boot asserts.
        if slot_len > self.slot_capacity {
            return Err(UpdateError::TooLarge(header.payload_len));
        }
        updater.verify_and_mark_updated(public_key, &header.signature, slot_len as u32)?;
        Ok(header)
    }
}

/// A program store over embassy-boot's update slot: a program download
/// goes to the slot through an [`ImageWriter`] and is verified at its end
/// (the image is then *staged*: marked to be swapped in at the next reset).
///
/// - A download while the running image is on trial is refused: it must
///   be marked booted first.
/// - A new download, or `Clear` (0x1F51 = 3), un-marks a staged image.
/// - `Start` and `Reset` (0x1F51 = 1, 2) ask for the reset that runs the
///   bootloader ([`SlotStore::take_reset`]): it swaps a staged image in,
///   or boots the running one again.
/// - 0x1F56, 0x100A and 0x1009 are the running image's, read from the
///   header in front of it.
pub struct SlotStore<U: UpdateSlot, const PAGE: usize> {
    slot: U,
    writer: ImageWriter<PAGE>,
    board: Board,
    public_key: [u8; 32],
    running: Option<ImageHeader>,
    staged: Option<ImageHeader>,
    refused: Option<UpdateError>,
    last_command: Option<ProgramCommand>,
    reset_asked: bool,
}

impl<U: UpdateSlot, const PAGE: usize> SlotStore<U, PAGE> {
    /// A store writing images of `board` into `slot` (`slot_capacity`
    /// bytes), checking them against `public_key`; `running` is the
    /// header of the image that runs, if it was booted from one.
    pub fn new(
        slot: U,
        board: Board,
        slot_capacity: usize,
        public_key: [u8; 32],
        running: Option<ImageHeader>,
    ) -> Self {
        Self {
            slot,
            writer: ImageWriter::new(board, slot_capacity),
            board,
            public_key,
            running,
            staged: None,
            refused: None,
            last_command: None,
            reset_asked: false,
        }
    }

    /// The update slot (a simulated node's flash).
    pub fn slot(&self) -> &U {
        &self.slot
    }

    /// The update slot, mutably.
    pub fn slot_mut(&mut self) -> &mut U {
        &mut self.slot
    }

    /// The key images must be signed for.
    pub fn set_public_key(&mut self, key: [u8; 32]) {
        self.public_key = key;
    }

    /// The node booted again: `running` runs, and nothing is under way.
    pub fn rebooted(&mut self, running: Option<ImageHeader>) {
        self.running = running;
        self.staged = None;
        self.writer.reset();
    }

    /// The running image marks itself good (the host started the node):
    /// no rollback at the next reset. Harmless when it already is.
    pub fn mark_booted(&mut self) -> Result<(), UpdateError> {
        if !self.on_trial()? {
            return Ok(());
        }
        self.slot.mark_booted().map_err(UpdateError::from)
    }

    /// Whether the running image is on trial (not yet marked booted).
    pub fn on_trial(&mut self) -> Result<bool, UpdateError> {
        // embassy-boot leaves "swap" after swapping an image in until it is
        // marked booted ("revert" after a rollback, "boot" once marked). A
        // staged image also leaves "swap"; that is not the running one's trial.
        Ok(self.staged.is_none() && matches!(self.slot.state()?, State::Swap))
    }

    /// The image verified and waiting for the reset, if any.
    pub fn staged(&self) -> Option<&ImageHeader> {
        self.staged.as_ref()
    }

    /// The last download refused, and why.
    pub fn refused(&self) -> Option<&UpdateError> {
        self.refused.as_ref()
    }

    /// The last program control command taken.
    pub fn last_command(&self) -> Option<ProgramCommand> {
        self.last_command
    }

    /// Whether program control asked for a reset since the last call; the
    /// node resets once the SDO answer is out.
    pub fn take_reset(&mut self) -> bool {
        core::mem::take(&mut self.reset_asked)
    }

    fn refuse(&mut self, e: UpdateError) -> AbortCode {
        self.writer.reset();
        self.refused = Some(e);
        e.abort_code()
    }

    /// Un-marks a staged image: the running one stays after a reset.
    fn unstage(&mut self) -> Result<(), UpdateError> {
        if self.staged.take().is_some() {
            self.slot.mark_booted()?;
        }
        Ok(())
    }
}

impl<U: UpdateSlot, const PAGE: usize> ProgramSink for SlotStore<U, PAGE> {
    fn begin(&mut self, size: Option<u32>) -> Result<(), AbortCode> {
        self.writer.reset();
        if let Some(size) = size
            && size as usize > self.writer.max_payload() + HEADER_LEN
        {
            return Err(self.refuse(UpdateError::TooLarge(size)));
        }
        match self.on_trial() {
            Ok(false) => {}
            Ok(true) => return Err(self.refuse(UpdateError::OnTrial)),
            Err(e) => return Err(self.refuse(e)),
        }
        // A new download replaces an image that waits for its reset.
        if let Err(e) = self.unstage() {
            return Err(self.refuse(e));
        }
        self.refused = None;
        Ok(())
    }

    fn write(&mut self, _offset: u32, bytes: &[u8]) -> Result<(), AbortCode> {
        self.writer
            .write(&mut self.slot, bytes)
            .map_err(|e| self.refuse(e))
    }

    fn finish(&mut self, _len: u32, crc_ok: bool) -> Result<(), AbortCode> {
        if !crc_ok {
            self.writer.reset();
            return Ok(());
        }
        let result = self.writer.finish(&mut self.slot, &self.public_key);
        self.writer.reset();
        match result {
            Ok(header) => {
                self.staged = Some(header);
                Ok(())
            }
            Err(e) => Err(self.refuse(e)),
        }
    }

    fn control(&mut self, command: ProgramCommand) -> Result<(), AbortCode> {
        match command {
            ProgramCommand::Start | ProgramCommand::Reset => self.reset_asked = true,
            ProgramCommand::Stop => {}
            ProgramCommand::Clear => {
                self.writer.reset();
                self.unstage().map_err(UpdateError::abort_code)?;
            }
        }
        self.last_command = Some(command);
        Ok(())
    }

    /// The running image's build identity's first four bytes, big-endian.
    fn software_id(&self) -> u32 {
        self.running.as_ref().map_or(0, ImageHeader::software_id)
    }

    fn software_version(&self) -> Option<&str> {
        self.running.as_ref().map(ImageHeader::version_str)
    }

    fn hardware_version(&self) -> Option<&str> {
        Some(self.board.hardware_version())
    }
}

/// A flash in RAM: `PAGE`-byte pages, 8-byte writes that only clear bits
/// (as NOR flash programs), erases to 0xFF. The tests' flash, and the
/// emulated core's when it measures what an update costs.
pub struct RamFlash<'a, const PAGE: usize>(pub &'a mut [u8]);

/// An access outside a [`RamFlash`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OutOfBounds;

impl NorFlashError for OutOfBounds {
    fn kind(&self) -> NorFlashErrorKind {
        NorFlashErrorKind::OutOfBounds
    }
}

impl<const PAGE: usize> ErrorType for RamFlash<'_, PAGE> {
    type Error = OutOfBounds;
}

impl<const PAGE: usize> ReadNorFlash for RamFlash<'_, PAGE> {
    const READ_SIZE: usize = 1;

    fn read(&mut self, offset: u32, bytes: &mut [u8]) -> Result<(), OutOfBounds> {
        let at = offset as usize;
        let src = self.0.get(at..at + bytes.len()).ok_or(OutOfBounds)?;
        bytes.copy_from_slice(src);
        Ok(())
    }

    fn capacity(&self) -> usize {
        self.0.len()
    }
}

impl<const PAGE: usize> NorFlash for RamFlash<'_, PAGE> {
    const WRITE_SIZE: usize = 8;
    const ERASE_SIZE: usize = PAGE;

    fn erase(&mut self, from: u32, to: u32) -> Result<(), OutOfBounds> {
        self.0
            .get_mut(from as usize..to as usize)
            .ok_or(OutOfBounds)?
            .fill(0xFF);
        Ok(())
    }

    fn write(&mut self, offset: u32, bytes: &[u8]) -> Result<(), OutOfBounds> {
        let at = offset as usize;
        let dst = self.0.get_mut(at..at + bytes.len()).ok_or(OutOfBounds)?;
        for (d, s) in dst.iter_mut().zip(bytes) {
            *d &= *s;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use core::cell::RefCell;

    use ed25519_dalek::{Signer as _, SigningKey};
    use embassy_boot::{
        AlignedBuffer, BlockingFirmwareUpdater, BootLoader, BootLoaderConfig, FirmwareUpdaterConfig,
    };
    use embassy_embedded_hal::flash::partition::BlockingPartition;
    use embassy_sync::blocking_mutex::Mutex;
    use embassy_sync::blocking_mutex::raw::NoopRawMutex;
    use pamrig_protocol::image::{self, Board, ImageHeader};

    use super::*;

    const PAGE: usize = 256;
    const ACTIVE: usize = 16 * PAGE;
    const DFU: usize = ACTIVE + PAGE;
    // embassy-boot keeps 4 words of progress per active page, plus 2.
    const STATE: usize = 4 * PAGE;

    type Ram<'m> = RamFlash<'m, PAGE>;
    type Shared<'m> = Mutex<NoopRawMutex, RefCell<Ram<'m>>>;
    type Part<'a, 'm> = BlockingPartition<'a, NoopRawMutex, Ram<'m>>;

    fn parts<'a, 'm>(flash: &'a Shared<'m>) -> (Part<'a, 'm>, Part<'a, 'm>, Part<'a, 'm>) {
        (
            BlockingPartition::new(flash, 0, ACTIVE as u32),
            BlockingPartition::new(flash, ACTIVE as u32, DFU as u32),
            BlockingPartition::new(flash, (ACTIVE + DFU) as u32, STATE as u32),
        )
    }

    fn signed(key: &SigningKey, board: Board, version: &str, payload: &[u8]) -> Vec<u8> {
        let mut header = ImageHeader {
            board,
            version: image::version_field(version).unwrap_or_default(),
            build_id: [3; 16],
            payload_len: payload.len() as u32,
            signature: [0; 64],
        };
        header.signature = key.sign(&image::signed_digest(&header, payload)).to_bytes();
        let mut v = header.encode().to_vec();
        v.extend_from_slice(payload);
        v
    }

    /// Downloads `image` in `chunk`-byte pieces through a `SlotStore`,
    /// then resets (the bootloader runs); the active slot afterwards and
    /// the download's outcome.
    fn download(
        image: &[u8],
        chunk: usize,
        trusted: &SigningKey,
    ) -> (Vec<u8>, Result<(), AbortCode>) {
        download_to(Board::Simulated, image, chunk, trusted)
    }

    fn download_to(
        board: Board,
        image: &[u8],
        chunk: usize,
        trusted: &SigningKey,
    ) -> (Vec<u8>, Result<(), AbortCode>) {
        let mut memory = vec![0xFF; ACTIVE + DFU + STATE];
        let flash = Shared::new(RefCell::new(RamFlash(&mut memory)));
        // A booted image: the state page says so.
        let outcome = {
            let (_, dfu, state) = parts(&flash);
            let mut word = AlignedBuffer([0u8; 8]);
            let mut updater =
                BlockingFirmwareUpdater::new(FirmwareUpdaterConfig { dfu, state }, &mut word.0);
            let _ = updater.mark_booted();
            let mut store: SlotStore<_, PAGE> = SlotStore::new(
                updater,
                board,
                ACTIVE,
                trusted.verifying_key().to_bytes(),
                None,
            );
            let mut run = || -> Result<(), AbortCode> {
                store.begin(Some(image.len() as u32))?;
                let mut offset = 0u32;
                for piece in image.chunks(chunk) {
                    store.write(offset, piece)?;
                    offset += piece.len() as u32;
                }
                store.finish(offset, true)?;
                store.control(ProgramCommand::Start)
            };
            let r = run();
            assert_eq!(r.is_ok(), store.take_reset());
            assert_eq!(r.is_ok(), store.staged().is_some());
            r
        };
        {
            let (active, dfu, state) = parts(&flash);
            let mut boot = BootLoader::new(BootLoaderConfig { active, dfu, state });
            let mut page = AlignedBuffer([0u8; PAGE]);
            assert!(boot.prepare_boot(&mut page.0).is_ok());
        }
        let _ = flash.into_inner();
        let bytes = memory;
        (bytes[..ACTIVE].to_vec(), outcome)
    }

    #[test]
    fn a_signed_image_is_swapped_in_at_the_next_reset() {
        let key = SigningKey::from_bytes(&[5; 32]);
        let payload: Vec<u8> = (0..3000u32).map(|i| (i * 7) as u8).collect();
        let image = signed(&key, Board::Simulated, "0.3.0", &payload);
        for chunk in [1, 7, 889, 5000] {
            let (active, outcome) = download(&image, chunk, &key);
            assert_eq!(outcome, Ok(()), "chunk {chunk}");
            assert_eq!(&active[..64], &image[..64]);
            assert_eq!(&active[64..64 + payload.len()], &payload[..]);
        }
    }

    #[test]
    fn another_key_another_board_or_a_short_image_is_refused_and_nothing_swaps() {
        let key = SigningKey::from_bytes(&[5; 32]);
        let other = SigningKey::from_bytes(&[6; 32]);
        let payload = vec![0x42u8; 1000];
        let erased = vec![0xFFu8; ACTIVE];

        let (active, outcome) = download(&signed(&other, Board::Simulated, "1", &payload), 7, &key);
        assert_eq!(outcome, Err(AbortCode::CANNOT_STORE));
        assert_eq!(active, erased);

        let (active, outcome) = download(&signed(&key, Board::NucleoG474, "1", &payload), 7, &key);
        assert_eq!(outcome, Err(AbortCode::INVALID_VALUE));
        assert_eq!(active, erased);

        let mut tampered = signed(&key, Board::Simulated, "1", &payload);
        if let Some(b) = tampered.last_mut() {
            *b ^= 1;
        }
        let (active, outcome) = download(&tampered, 100, &key);
        assert_eq!(outcome, Err(AbortCode::CANNOT_STORE));
        assert_eq!(active, erased);

        let (active, outcome) = download(&[0u8; 300], 7, &key);
        assert_eq!(outcome, Err(AbortCode::INVALID_VALUE));
        assert_eq!(active, erased);

        let mut long = signed(&key, Board::Simulated, "1", &payload);
        long.push(0);
        let (_, outcome) = download(&long, 7, &key);
        assert_eq!(outcome, Err(AbortCode::LENGTH_TOO_HIGH));
    }

    #[test]
    fn a_payload_larger_than_the_slot_is_refused_at_the_header() {
        let key = SigningKey::from_bytes(&[5; 32]);
        let payload = vec![1u8; ACTIVE];
        let image = signed(&key, Board::Simulated, "1", &payload);
        let (_, outcome) = download(&image, 4096, &key);
        assert_eq!(outcome, Err(AbortCode::OUT_OF_MEMORY));
    }

    #[test]
    fn a_board_image_carries_its_vector_table_offset() {
        let key = SigningKey::from_bytes(&[5; 32]);
        let pad = Board::NucleoG474.payload_pad();
        let (_, outcome) = download_to(
            Board::NucleoG474,
            &signed(&key, Board::NucleoG474, "1", &vec![0xFF; pad - 1]),
            64,
            &key,
        );
        assert_eq!(outcome, Err(AbortCode::INVALID_VALUE));
        let mut payload = vec![0xFF; pad];
        payload.extend_from_slice(&[0x20, 0x00, 0x01, 0x20]);
        let image = signed(&key, Board::NucleoG474, "1", &payload);
        let (active, outcome) = download_to(Board::NucleoG474, &image, 64, &key);
        assert_eq!(outcome, Ok(()));
        assert_eq!(
            &active[Board::NucleoG474.code_offset()..][..4],
            &[0x20, 0x00, 0x01, 0x20]
        );
    }
}
