//! The node's SDO server: CiA 301 expedited and segmented upload and
//! download of the object dictionary ([`pamrig_protocol::od`]).
//!
//! One transfer at a time. CAN frames carry no sender, so a second client
//! shows only as an initiate arriving while a segmented transfer is under
//! way: it is refused with [`AbortCode::LOCAL_CONTROL`] and the transfer
//! goes on. A transfer with no frame for [`SDO_TIMEOUT_US`] is abandoned
//! with [`AbortCode::TIMEOUT`] (the node polls it every tick).
//!
//! The work per frame is bounded: a binary search of the table, one entry
//! read or written, and at most [`MAX_VALUE_LEN`] bytes copied. An upload
//! takes a snapshot of the value at its initiate, so the segments of a
//! live value belong together.
//!
//! Block download (CiA 301) writes DOMAIN entries, the program data of
//! 0x1F50, and only those; an expedited or segmented download to one is
//! refused with [`AbortCode::UNSUPPORTED_ACCESS`]. The server asks for
//! sub-blocks of [`BLOCK_SIZE`] segments and streams each segment received
//! in order straight into the dictionary's [`ProgramSink`], updating the
//! CRC as it goes: nothing of a sub-block is buffered but the last
//! segment's seven bytes, whose padding only the end frame tells. A
//! segment out of order (one lost before it) and every one after it in
//! the sub-block are dropped; the acknowledgement then names the last
//! segment taken in order, and the client repeats from there in a new
//! sub-block. Inside a sub-block every frame is a segment, except the
//! client's abort (`0x80`): a second client's initiate cannot be told
//! from one. The entry's write check (the NMT state) is asked again at
//! every segment and at the end, so a node started mid-transfer aborts it
//! with [`AbortCode::DEVICE_STATE`].
//!
//! Aborts of a block download: a segment numbered 0,
//! [`AbortCode::INVALID_SEQUENCE`]; one numbered above the block size,
//! [`AbortCode::INVALID_BLOCK_SIZE`]; data beyond the announced size,
//! [`AbortCode::LENGTH_TOO_HIGH`], less, [`AbortCode::LENGTH_TOO_LOW`]; a CRC that does not match,
//! [`AbortCode::CRC`]; whatever the sink refuses with (an image too large:
//! [`AbortCode::OUT_OF_MEMORY`]); no frame for [`SDO_TIMEOUT_US`],
//! [`AbortCode::TIMEOUT`]. Block upload is refused.

use pamrig_protocol::od::{self, DataType, Entry, MAX_VALUE_LEN};
use pamrig_protocol::sdo::{BlockSegment, Crc16, Expedited, Initiate, SEGMENT_LEN, Segment};
use pamrig_protocol::{AbortCode, SdoRequest, SdoResponse};

use crate::program::ProgramSink;

/// Segments per sub-block the server asks for: the most CiA 301 allows.
pub const BLOCK_SIZE: u8 = pamrig_protocol::sdo::MAX_BLOCK_SIZE;

/// The client's abort frame's byte 0, the one frame inside a sub-block
/// that is not a segment.
const ABORT_BYTE: u8 = 0x80;

/// A transfer is abandoned this long after its last frame, µs.
pub const SDO_TIMEOUT_US: u64 = 500_000;

/// What the server reads and writes: the node's values behind the table.
pub trait Dictionary {
    /// Writes the value of `entry` into `out`; returns its length.
    fn read(&self, entry: &Entry, out: &mut [u8; MAX_VALUE_LEN]) -> Result<usize, AbortCode>;
    /// Whether `entry` may be written now (access and NMT state).
    fn check_write(&self, entry: &Entry) -> Result<(), AbortCode>;
    /// Writes `value` to `entry` (checking its length and range); the node
    /// uses it from its next tick.
    fn write(&mut self, entry: &Entry, value: &[u8]) -> Result<(), AbortCode>;
    /// Where a block download into a DOMAIN entry goes; `None` (the
    /// default): block downloads are refused.
    fn program(&mut self) -> Option<&mut dyn ProgramSink> {
        None
    }
}

/// Where a block download stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum BlockPhase {
    /// Receiving a sub-block: the last segment taken in order (0: none).
    SubBlock { ackseq: u8 },
    /// The last segment is acknowledged: the end frame is due.
    End,
}

/// A block download under way.
#[derive(Clone, Copy, Debug)]
struct Block {
    entry: &'static Entry,
    size: Option<u32>,
    /// Both sides compute the CRC.
    crc_on: bool,
    phase: BlockPhase,
    /// Bytes given to the sink so far.
    written: u32,
    crc: Crc16,
    /// The last segment's bytes, held until the end frame says how many
    /// are data.
    held: Option<[u8; SEGMENT_LEN]>,
}

#[derive(Clone, Copy, Debug, Default)]
enum Transfer {
    #[default]
    Idle,
    Upload {
        entry: &'static Entry,
        sent: usize,
        toggle: bool,
    },
    Download {
        entry: &'static Entry,
        size: Option<u32>,
        toggle: bool,
    },
    BlockDownload(Block),
}

/// The SDO server's state: the transfer under way and its buffer.
#[derive(Clone, Copy, Debug, Default)]
pub struct SdoServer {
    transfer: Transfer,
    buf: [u8; MAX_VALUE_LEN],
    len: usize,
    deadline_us: u64,
}

/// The dictionary entry a download writes to, or the abort the client gets
/// (no such object, or not writable now).
fn writable_entry<D: Dictionary + ?Sized>(
    index: u16,
    subindex: u8,
    dict: &D,
) -> Result<&'static Entry, SdoResponse> {
    let entry = od::find(index, subindex).map_err(|code| SdoResponse::Abort {
        index,
        subindex,
        code,
    })?;
    dict.check_write(entry).map_err(|code| abort(entry, code))?;
    Ok(entry)
}

fn abort(entry: &Entry, code: AbortCode) -> SdoResponse {
    SdoResponse::Abort {
        index: entry.index,
        subindex: entry.subindex,
        code,
    }
}

impl SdoServer {
    /// A server with no transfer under way.
    pub const fn new() -> Self {
        Self {
            transfer: Transfer::Idle,
            buf: [0; MAX_VALUE_LEN],
            len: 0,
            deadline_us: 0,
        }
    }

    /// Whether a segmented or block transfer is under way.
    pub fn busy(&self) -> bool {
        !matches!(self.transfer, Transfer::Idle)
    }

    /// Whether a block download is under way.
    pub fn block_download_active(&self) -> bool {
        matches!(self.transfer, Transfer::BlockDownload(_))
    }

    /// The entry of the transfer under way.
    fn current_entry(&self) -> Option<&'static Entry> {
        match self.transfer {
            Transfer::Idle => None,
            Transfer::Upload { entry, .. } | Transfer::Download { entry, .. } => Some(entry),
            Transfer::BlockDownload(b) => Some(b.entry),
        }
    }

    /// The abort to send when the transfer under way has timed out at
    /// `now_us`; the server is then idle.
    pub fn poll(&mut self, now_us: u64) -> Option<SdoResponse> {
        let entry = self.current_entry()?;
        if now_us < self.deadline_us {
            return None;
        }
        self.transfer = Transfer::Idle;
        Some(abort(entry, AbortCode::TIMEOUT))
    }

    /// Handles one request frame; returns the response to send, if any
    /// (a client's abort gets none).
    pub fn on_request<D: Dictionary + ?Sized>(
        &mut self,
        bytes: &[u8; 8],
        now_us: u64,
        dict: &mut D,
    ) -> Option<SdoResponse> {
        if self.busy() && now_us >= self.deadline_us {
            self.transfer = Transfer::Idle;
        }
        if let Transfer::BlockDownload(block) = self.transfer
            && let BlockPhase::SubBlock { ackseq } = block.phase
            && bytes[0] != ABORT_BYTE
        {
            self.deadline_us = now_us.saturating_add(SDO_TIMEOUT_US);
            return self.block_segment(block, ackseq, bytes, dict);
        }
        let Ok(request) = SdoRequest::from_bytes(bytes) else {
            let (index, subindex) = (u16::from_le_bytes([bytes[1], bytes[2]]), bytes[3]);
            self.transfer = Transfer::Idle;
            return Some(SdoResponse::Abort {
                index,
                subindex,
                code: AbortCode::COMMAND_INVALID,
            });
        };
        self.deadline_us = now_us.saturating_add(SDO_TIMEOUT_US);
        match request {
            SdoRequest::Abort { .. } => {
                self.transfer = Transfer::Idle;
                None
            }
            SdoRequest::InitiateUpload { index, subindex } => {
                if self.busy() {
                    return Some(refused(index, subindex));
                }
                Some(self.initiate_upload(index, subindex, dict))
            }
            SdoRequest::InitiateDownload {
                index,
                subindex,
                data,
            } => {
                if self.busy() {
                    return Some(refused(index, subindex));
                }
                Some(self.initiate_download(index, subindex, data, dict))
            }
            SdoRequest::UploadSegment { toggle } => Some(self.upload_segment(toggle)),
            SdoRequest::DownloadSegment(segment) => Some(self.download_segment(segment, dict)),
            SdoRequest::InitiateBlockDownload {
                index,
                subindex,
                crc,
                size,
            } => {
                if self.busy() {
                    return Some(refused(index, subindex));
                }
                Some(self.initiate_block(index, subindex, crc, size, dict))
            }
            SdoRequest::EndBlockDownload { unused, crc } => Some(self.end_block(unused, crc, dict)),
        }
    }

    fn initiate_block<D: Dictionary + ?Sized>(
        &mut self,
        index: u16,
        subindex: u8,
        crc: bool,
        size: Option<u32>,
        dict: &mut D,
    ) -> SdoResponse {
        let entry = match writable_entry(index, subindex, dict) {
            Ok(e) => e,
            Err(response) => return response,
        };
        if entry.data_type != DataType::Domain {
            return abort(entry, AbortCode::UNSUPPORTED_ACCESS);
        }
        let Some(sink) = dict.program() else {
            return abort(entry, AbortCode::UNSUPPORTED_ACCESS);
        };
        if let Err(code) = sink.begin(size) {
            return abort(entry, code);
        }
        self.transfer = Transfer::BlockDownload(Block {
            entry,
            size,
            crc_on: crc,
            phase: BlockPhase::SubBlock { ackseq: 0 },
            written: 0,
            crc: Crc16::new(),
            held: None,
        });
        SdoResponse::InitiateBlockDownload {
            index,
            subindex,
            crc: true,
            blksize: BLOCK_SIZE,
        }
    }

    /// Ends the block download with `code`.
    fn block_abort(&mut self, entry: &Entry, code: AbortCode) -> Option<SdoResponse> {
        self.transfer = Transfer::Idle;
        Some(abort(entry, code))
    }

    /// One frame inside a sub-block: a segment. Answers only at the end
    /// of the sub-block (its last number, or the last segment of all).
    fn block_segment<D: Dictionary + ?Sized>(
        &mut self,
        mut block: Block,
        ackseq: u8,
        bytes: &[u8; 8],
        dict: &mut D,
    ) -> Option<SdoResponse> {
        let entry = block.entry;
        let segment = match BlockSegment::from_bytes(bytes) {
            Ok(s) => s,
            Err(_) => return self.block_abort(entry, AbortCode::INVALID_SEQUENCE),
        };
        if segment.seqno > BLOCK_SIZE {
            return self.block_abort(entry, AbortCode::INVALID_BLOCK_SIZE);
        }
        if let Err(code) = dict.check_write(entry) {
            return self.block_abort(entry, code);
        }
        let in_order = segment.seqno == ackseq.wrapping_add(1);
        let mut taken = ackseq;
        if in_order {
            taken = segment.seqno;
            if segment.last {
                block.held = Some(segment.bytes);
            } else {
                let end = block.written.saturating_add(SEGMENT_LEN as u32);
                if block.size.is_some_and(|s| end > s) {
                    return self.block_abort(entry, AbortCode::LENGTH_TOO_HIGH);
                }
                let Some(sink) = dict.program() else {
                    return self.block_abort(entry, AbortCode::GENERAL);
                };
                if let Err(code) = sink.write(block.written, &segment.bytes) {
                    return self.block_abort(entry, code);
                }
                block.crc.update(&segment.bytes);
                block.written = end;
            }
        }
        let sub_block_over = segment.seqno == BLOCK_SIZE || segment.last;
        block.phase = if in_order && segment.last {
            BlockPhase::End
        } else if sub_block_over {
            // A new sub-block follows, from the segment after `taken`.
            BlockPhase::SubBlock { ackseq: 0 }
        } else {
            BlockPhase::SubBlock { ackseq: taken }
        };
        self.transfer = Transfer::BlockDownload(block);
        sub_block_over.then_some(SdoResponse::BlockAck {
            ackseq: taken,
            blksize: BLOCK_SIZE,
        })
    }

    fn end_block<D: Dictionary + ?Sized>(
        &mut self,
        unused: u8,
        crc: u16,
        dict: &mut D,
    ) -> SdoResponse {
        let Transfer::BlockDownload(mut block) = self.transfer else {
            return self.out_of_sequence();
        };
        self.transfer = Transfer::Idle;
        let entry = block.entry;
        let (BlockPhase::End, Some(held)) = (block.phase, block.held) else {
            return abort(entry, AbortCode::COMMAND_INVALID);
        };
        if let Err(code) = dict.check_write(entry) {
            return abort(entry, code);
        }
        let data = held
            .get(..SEGMENT_LEN.saturating_sub(usize::from(unused)))
            .unwrap_or_default();
        let total = block.written.saturating_add(data.len() as u32);
        if block.size.is_some_and(|s| s < total) {
            return abort(entry, AbortCode::LENGTH_TOO_HIGH);
        }
        if block.size.is_some_and(|s| s > total) {
            return abort(entry, AbortCode::LENGTH_TOO_LOW);
        }
        let Some(sink) = dict.program() else {
            return abort(entry, AbortCode::GENERAL);
        };
        if let Err(code) = sink.write(block.written, data) {
            return abort(entry, code);
        }
        block.crc.update(data);
        let crc_ok = !block.crc_on || block.crc.value() == crc;
        if let Err(code) = sink.finish(total, crc_ok) {
            return abort(entry, code);
        }
        if !crc_ok {
            return abort(entry, AbortCode::CRC);
        }
        SdoResponse::EndBlockDownload
    }

    fn initiate_upload<D: Dictionary + ?Sized>(
        &mut self,
        index: u16,
        subindex: u8,
        dict: &D,
    ) -> SdoResponse {
        let entry = match od::find(index, subindex) {
            Ok(e) => e,
            Err(code) => {
                return SdoResponse::Abort {
                    index,
                    subindex,
                    code,
                };
            }
        };
        let len = match dict.read(entry, &mut self.buf) {
            Ok(len) => len.min(MAX_VALUE_LEN),
            Err(code) => return abort(entry, code),
        };
        self.len = len;
        let value = self.buf.get(..len).unwrap_or_default();
        if let Some(e) = Expedited::new(value) {
            return SdoResponse::InitiateUpload {
                index,
                subindex,
                data: Initiate::Expedited(e),
            };
        }
        self.transfer = Transfer::Upload {
            entry,
            sent: 0,
            toggle: false,
        };
        SdoResponse::InitiateUpload {
            index,
            subindex,
            data: Initiate::Segmented(Some(len as u32)),
        }
    }

    fn upload_segment(&mut self, toggle: bool) -> SdoResponse {
        let Transfer::Upload {
            entry,
            sent,
            toggle: expected,
        } = self.transfer
        else {
            return self.out_of_sequence();
        };
        if toggle != expected {
            self.transfer = Transfer::Idle;
            return abort(entry, AbortCode::TOGGLE);
        }
        let end = (sent + SEGMENT_LEN).min(self.len);
        let last = end >= self.len;
        let data = self.buf.get(sent..end).unwrap_or_default();
        let segment = Segment::new(data, toggle, last).unwrap_or(Segment::empty(toggle));
        self.transfer = if last {
            Transfer::Idle
        } else {
            Transfer::Upload {
                entry,
                sent: end,
                toggle: !toggle,
            }
        };
        SdoResponse::UploadSegment(segment)
    }

    fn initiate_download<D: Dictionary + ?Sized>(
        &mut self,
        index: u16,
        subindex: u8,
        data: Initiate,
        dict: &mut D,
    ) -> SdoResponse {
        let entry = match writable_entry(index, subindex, dict) {
            Ok(e) => e,
            Err(response) => return response,
        };
        if entry.data_type == DataType::Domain {
            return abort(entry, AbortCode::UNSUPPORTED_ACCESS);
        }
        match data {
            Initiate::Expedited(e) => match dict.write(entry, e.as_bytes()) {
                Ok(()) => SdoResponse::InitiateDownload { index, subindex },
                Err(code) => abort(entry, code),
            },
            Initiate::Segmented(size) => {
                if let Some(size) = size {
                    let expected = entry.data_type.size();
                    let too_high =
                        expected.map_or(size as usize > MAX_VALUE_LEN, |n| size as usize > n);
                    if too_high {
                        return abort(entry, AbortCode::LENGTH_TOO_HIGH);
                    }
                    if expected.is_some_and(|n| (size as usize) < n) {
                        return abort(entry, AbortCode::LENGTH_TOO_LOW);
                    }
                }
                self.len = 0;
                self.transfer = Transfer::Download {
                    entry,
                    size,
                    toggle: false,
                };
                SdoResponse::InitiateDownload { index, subindex }
            }
        }
    }

    fn download_segment<D: Dictionary + ?Sized>(
        &mut self,
        segment: Segment,
        dict: &mut D,
    ) -> SdoResponse {
        let Transfer::Download {
            entry,
            size,
            toggle,
        } = self.transfer
        else {
            return self.out_of_sequence();
        };
        if segment.toggle != toggle {
            self.transfer = Transfer::Idle;
            return abort(entry, AbortCode::TOGGLE);
        }
        let data = segment.as_bytes();
        let end = self.len + data.len();
        let Some(slot) = self.buf.get_mut(self.len..end) else {
            self.transfer = Transfer::Idle;
            return abort(entry, AbortCode::LENGTH_TOO_HIGH);
        };
        slot.copy_from_slice(data);
        self.len = end;
        if !segment.last {
            self.transfer = Transfer::Download {
                entry,
                size,
                toggle: !toggle,
            };
            return SdoResponse::DownloadSegment { toggle };
        }
        self.transfer = Transfer::Idle;
        if size.is_some_and(|s| s as usize != self.len) {
            return abort(entry, AbortCode::LENGTH_MISMATCH);
        }
        let value = self.buf.get(..self.len).unwrap_or_default();
        match dict.write(entry, value) {
            Ok(()) => SdoResponse::DownloadSegment { toggle },
            Err(code) => abort(entry, code),
        }
    }

    /// A segment request with no matching transfer: the transfer under way
    /// (if any) ends.
    fn out_of_sequence(&mut self) -> SdoResponse {
        let (index, subindex) = self
            .current_entry()
            .map_or((0, 0), |e| (e.index, e.subindex));
        self.transfer = Transfer::Idle;
        SdoResponse::Abort {
            index,
            subindex,
            code: AbortCode::COMMAND_INVALID,
        }
    }
}

/// An initiate while another transfer is under way: a second client.
fn refused(index: u16, subindex: u8) -> SdoResponse {
    SdoResponse::Abort {
        index,
        subindex,
        code: AbortCode::LOCAL_CONTROL,
    }
}
