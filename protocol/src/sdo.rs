//! SDO (CiA 301 service data objects): the frames of expedited and segmented
//! upload and download, and the abort codes with their meanings.
//!
//! A node is an SDO server on the default identifiers: requests from the
//! client (the host, or any CANopen tool) arrive on `0x600 + n` and the
//! server answers on `0x580 + n`. Every SDO frame carries 8 bytes; byte 0
//! is the command specifier:
//!
//! | request (client → server) | byte 0 | response (server → client) | byte 0 |
//! |---|---|---|---|
//! | initiate download | `001x nnes` | initiate download ack | `0110 0000` |
//! | download segment | `000t nnnc` | download segment ack | `001t 0000` |
//! | initiate upload | `0100 0000` | initiate upload | `010x nnes` |
//! | upload segment | `011t 0000` | upload segment | `000t nnnc` |
//! | abort | `1000 0000` | abort | `1000 0000` |
//! | initiate block download | `1100 0cs0` | initiate block download ack | `1010 0c00` |
//! | sub-block segment | `cqqq qqqq` | sub-block ack (ackseq, blksize) | `1010 0010` |
//! | end block download | `110n nn01` | end block download ack | `1010 0001` |
//!
//! `e` expedited (data in bytes 4–7), `s` size indicated, `n` the number of
//! bytes of the data field that carry no data, `t` the toggle bit, `c` the
//! last segment (in an initiate block frame: CRC supported), `q` the
//! sequence number 1..=127 of a segment in its sub-block.
//!
//! Block download (CiA 301 §7.2.4.3.9–.12): the client announces the size
//! and whether it computes the CRC; the server answers with the number of
//! segments per sub-block (`blksize`); the client sends that many segments
//! without waiting, and the server acknowledges the sub-block with the
//! sequence number of the last segment it received in order (`ackseq`)
//! and the next `blksize`. The client goes on after `ackseq`, repeating
//! what was lost. The last segment carries `c`; the end frame says how
//! many of its bytes are padding and carries the CRC ([`Crc16`]) of the
//! whole data. A segment's byte 0 is a sequence number, not a command
//! specifier: only the server, which knows it is inside a sub-block, can
//! read it as one ([`BlockSegment::from_bytes`]).
//!
//! Block upload is not supported: its command specifier (and the reserved
//! one, 7) decodes to [`SdoDecodeError::UnsupportedCommand`], which the
//! server answers with [`AbortCode::COMMAND_INVALID`].

use core::fmt;

use crc::{CRC_16_XMODEM, Crc};

use crate::signal::{Signal, raw_field as field};

/// Bytes of data in one segment.
pub const SEGMENT_LEN: usize = 7;

/// The most segments a sub-block of a block transfer may hold.
pub const MAX_BLOCK_SIZE: u8 = 127;

/// The CRC of a block transfer's data (CiA 301 §7.2.4.3.16): CRC-16 with
/// the CCITT polynomial x¹⁶ + x¹² + x⁵ + 1 (0x1021), initial value 0, no
/// reflection and no final XOR, which catalogues name CRC-16/XMODEM. It
/// is computed piece by piece as the data arrives.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Crc16(u16);

static CRC16: Crc<u16> = Crc::<u16>::new(&CRC_16_XMODEM);

impl Crc16 {
    /// The CRC of no data.
    pub const fn new() -> Self {
        Self(0)
    }

    /// Takes in the next `bytes` of the data.
    pub fn update(&mut self, bytes: &[u8]) {
        let mut digest = CRC16.digest_with_initial(self.0);
        digest.update(bytes);
        self.0 = digest.finalize();
    }

    /// The CRC of the data so far.
    pub const fn value(self) -> u16 {
        self.0
    }

    /// The CRC of `bytes`.
    pub fn of(bytes: &[u8]) -> u16 {
        CRC16.checksum(bytes)
    }
}

/// One segment of a sub-block: its sequence number, whether it is the
/// last of the transfer, and seven bytes (the end frame says how many of
/// the last segment's bytes are data).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct BlockSegment {
    /// Sequence number in the sub-block, 1..=127.
    pub seqno: u8,
    /// Whether no data follows this segment.
    pub last: bool,
    /// The data bytes (padding after the data in the last segment).
    pub bytes: [u8; SEGMENT_LEN],
}

impl BlockSegment {
    /// Segment `seqno` (1..=127) carrying `data` (at most seven bytes,
    /// padded with zeros); `None` otherwise.
    pub fn new(seqno: u8, last: bool, data: &[u8]) -> Option<Self> {
        if seqno == 0 || seqno > MAX_BLOCK_SIZE || data.len() > SEGMENT_LEN {
            return None;
        }
        let mut bytes = [0u8; SEGMENT_LEN];
        for (b, d) in bytes.iter_mut().zip(data) {
            *b = *d;
        }
        Some(Self { seqno, last, bytes })
    }

    /// The segment's 8 bytes.
    pub fn to_bytes(&self) -> [u8; 8] {
        let mut out = [0u8; 8];
        out[0] = u8::from(self.last) << 7 | self.seqno & 0x7F;
        out[1..].copy_from_slice(&self.bytes);
        out
    }

    /// Reads a segment; sequence number 0 is refused (its one legal use,
    /// `0x80`, is the abort frame, which a server checks for first).
    pub fn from_bytes(b: &[u8; 8]) -> Result<Self, SdoDecodeError> {
        let seqno = b[0] & 0x7F;
        if seqno == 0 {
            return Err(SdoDecodeError::SequenceNumber(seqno));
        }
        let mut bytes = [0u8; SEGMENT_LEN];
        bytes.copy_from_slice(&b[1..]);
        Ok(Self {
            seqno,
            last: b[0] & 0x80 != 0,
            bytes,
        })
    }
}

/// Data bytes of an expedited transfer, at most four.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Expedited {
    bytes: [u8; 4],
    len: u8,
}

impl Expedited {
    /// The first 1..=4 bytes of `data`; `None` for an empty slice or one
    /// longer than four bytes.
    pub fn new(data: &[u8]) -> Option<Self> {
        if data.is_empty() || data.len() > 4 {
            return None;
        }
        let mut bytes = [0u8; 4];
        for (b, d) in bytes.iter_mut().zip(data) {
            *b = *d;
        }
        Some(Self {
            bytes,
            len: data.len() as u8,
        })
    }

    /// The data bytes.
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes
            .get(..usize::from(self.len))
            .unwrap_or(&self.bytes)
    }
}

/// The data bytes of one segment, at most seven (zero in an empty last segment).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Segment {
    bytes: [u8; SEGMENT_LEN],
    len: u8,
    /// The toggle bit: 0 in the first segment, alternating after.
    pub toggle: bool,
    /// Whether this is the last segment.
    pub last: bool,
}

impl Segment {
    /// The first 0..=7 bytes of `data`; `None` for a slice longer than seven bytes.
    pub fn new(data: &[u8], toggle: bool, last: bool) -> Option<Self> {
        if data.len() > SEGMENT_LEN {
            return None;
        }
        let mut bytes = [0u8; SEGMENT_LEN];
        for (b, d) in bytes.iter_mut().zip(data) {
            *b = *d;
        }
        Some(Self {
            bytes,
            len: data.len() as u8,
            toggle,
            last,
        })
    }

    /// A last segment without data.
    pub const fn empty(toggle: bool) -> Self {
        Self {
            bytes: [0; SEGMENT_LEN],
            len: 0,
            toggle,
            last: true,
        }
    }

    /// The data bytes.
    pub fn as_bytes(&self) -> &[u8] {
        self.bytes
            .get(..usize::from(self.len))
            .unwrap_or(&self.bytes)
    }

    fn encode(&self, out: &mut [u8; 8]) {
        let unused = (SEGMENT_LEN as u8).saturating_sub(self.len);
        out[0] = u8::from(self.toggle) << 4 | unused << 1 | u8::from(self.last);
        for (o, b) in out[1..].iter_mut().zip(self.as_bytes()) {
            *o = *b;
        }
    }

    fn decode(b: &[u8; 8]) -> Self {
        let unused = usize::from(b[0] >> 1 & 0x07);
        let len = SEGMENT_LEN - unused;
        let mut bytes = [0u8; SEGMENT_LEN];
        for (o, d) in bytes.iter_mut().zip(&b[1..]).take(len) {
            *o = *d;
        }
        Self {
            bytes,
            len: len as u8,
            toggle: b[0] & 0x10 != 0,
            last: b[0] & 0x01 != 0,
        }
    }
}

/// What an initiate frame says about the data that follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Initiate {
    /// Expedited: the data is in the frame.
    Expedited(Expedited),
    /// Segmented: segments follow, of this many bytes in all if indicated.
    Segmented(Option<u32>),
}

impl Initiate {
    fn encode(&self, specifier: u8, out: &mut [u8; 8]) {
        match self {
            Initiate::Expedited(e) => {
                let unused = 4u8.saturating_sub(e.len);
                out[0] = specifier << 5 | unused << 2 | 0b11;
                for (o, b) in out[4..].iter_mut().zip(e.as_bytes()) {
                    *o = *b;
                }
            }
            Initiate::Segmented(Some(size)) => {
                out[0] = specifier << 5 | 0b01;
                out[4..].copy_from_slice(&size.to_le_bytes());
            }
            Initiate::Segmented(None) => out[0] = specifier << 5,
        }
    }

    fn decode(b: &[u8; 8]) -> Self {
        let expedited = b[0] & 0b10 != 0;
        let size_indicated = b[0] & 0b01 != 0;
        let data = [b[4], b[5], b[6], b[7]];
        if expedited {
            // Without the size indicated, all four bytes are data.
            let len = if size_indicated {
                4 - usize::from(b[0] >> 2 & 0x03)
            } else {
                4
            };
            let mut bytes = [0u8; 4];
            bytes[..len].copy_from_slice(&data[..len]);
            Initiate::Expedited(Expedited {
                bytes,
                len: len as u8,
            })
        } else if size_indicated {
            Initiate::Segmented(Some(u32::from_le_bytes(data)))
        } else {
            Initiate::Segmented(None)
        }
    }
}

/// An SDO request, client to server (`0x600 + n`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SdoRequest {
    /// Start writing an entry.
    InitiateDownload {
        /// Object index.
        index: u16,
        /// Subindex.
        subindex: u8,
        /// The data, or what follows.
        data: Initiate,
    },
    /// One segment of a download.
    DownloadSegment(Segment),
    /// Start reading an entry.
    InitiateUpload {
        /// Object index.
        index: u16,
        /// Subindex.
        subindex: u8,
    },
    /// Ask for the next segment of an upload.
    UploadSegment {
        /// The toggle bit.
        toggle: bool,
    },
    /// The client abandons the transfer.
    Abort {
        /// Object index of the transfer.
        index: u16,
        /// Subindex of the transfer.
        subindex: u8,
        /// Why.
        code: AbortCode,
    },
    /// Start a block download.
    InitiateBlockDownload {
        /// Object index.
        index: u16,
        /// Subindex.
        subindex: u8,
        /// The client computes the CRC.
        crc: bool,
        /// The number of bytes that follow, if indicated.
        size: Option<u32>,
    },
    /// The end of a block download, after the last sub-block.
    EndBlockDownload {
        /// Bytes of the last segment that carry no data, 0..=7.
        unused: u8,
        /// The CRC of the data ([`Crc16`]; meaningless unless both sides
        /// support it).
        crc: u16,
    },
}

/// An SDO response, server to client (`0x580 + n`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SdoResponse {
    /// The download may proceed (or, expedited, is done).
    InitiateDownload {
        /// Object index.
        index: u16,
        /// Subindex.
        subindex: u8,
    },
    /// A download segment was taken.
    DownloadSegment {
        /// The toggle bit of the segment acknowledged.
        toggle: bool,
    },
    /// The entry's value (expedited), or its size (segments follow).
    InitiateUpload {
        /// Object index.
        index: u16,
        /// Subindex.
        subindex: u8,
        /// The data, or what follows.
        data: Initiate,
    },
    /// One segment of an upload.
    UploadSegment(Segment),
    /// The server refuses or abandons the transfer.
    Abort {
        /// Object index of the transfer.
        index: u16,
        /// Subindex of the transfer.
        subindex: u8,
        /// Why.
        code: AbortCode,
    },
    /// The block download may proceed.
    InitiateBlockDownload {
        /// Object index.
        index: u16,
        /// Subindex.
        subindex: u8,
        /// The server checks the CRC.
        crc: bool,
        /// Segments in the first sub-block, 1..=127.
        blksize: u8,
    },
    /// A sub-block was received up to segment `ackseq`.
    BlockAck {
        /// The last segment received in order, 0..=127 (0: none).
        ackseq: u8,
        /// Segments in the next sub-block, 1..=127.
        blksize: u8,
    },
    /// The block download is complete and the data taken.
    EndBlockDownload,
}

/// Why 8 bytes are not a valid SDO frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SdoDecodeError {
    /// A command specifier this implementation does not know or support
    /// (block transfers among them).
    #[error("SDO command specifier {0} not supported")]
    UnsupportedCommand(u8),
    /// A block frame's subcommand that CiA 301 does not define.
    #[error("SDO block subcommand {0} not defined")]
    UnsupportedSubcommand(u8),
    /// A sub-block segment numbered 0, or an acknowledged sequence number
    /// above 127.
    #[error("SDO block sequence number {0} out of range")]
    SequenceNumber(u8),
    /// A block size outside 1..=127.
    #[error("SDO block size {0} out of range 1..=127")]
    BlockSize(u8),
}

const CCS_DOWNLOAD_SEGMENT: u8 = 0;
const CCS_INITIATE_DOWNLOAD: u8 = 1;
const CCS_INITIATE_UPLOAD: u8 = 2;
const CCS_UPLOAD_SEGMENT: u8 = 3;
const CS_ABORT: u8 = 4;
const CCS_BLOCK_UPLOAD: u8 = 5;
const CCS_BLOCK_DOWNLOAD: u8 = 6;

const SCS_UPLOAD_SEGMENT: u8 = 0;
const SCS_DOWNLOAD_SEGMENT: u8 = 1;
const SCS_INITIATE_UPLOAD: u8 = 2;
const SCS_INITIATE_DOWNLOAD: u8 = 3;
const SCS_BLOCK_DOWNLOAD: u8 = 5;

/// Subcommands of the block download frames (bits 1..0 of a response,
/// bit 0 of a request).
const SS_INITIATE: u8 = 0;
const SS_END: u8 = 1;
const SS_ACK: u8 = 2;

fn block_size(b: u8) -> Result<u8, SdoDecodeError> {
    if b == 0 || b > MAX_BLOCK_SIZE {
        return Err(SdoDecodeError::BlockSize(b));
    }
    Ok(b)
}

fn multiplexer(out: &mut [u8; 8], index: u16, subindex: u8) {
    out[1..3].copy_from_slice(&index.to_le_bytes());
    out[3] = subindex;
}

fn index_of(b: &[u8; 8]) -> (u16, u8) {
    (u16::from_le_bytes([b[1], b[2]]), b[3])
}

fn abort_frame(index: u16, subindex: u8, code: AbortCode) -> [u8; 8] {
    let mut out = [0u8; 8];
    out[0] = CS_ABORT << 5;
    multiplexer(&mut out, index, subindex);
    out[4..].copy_from_slice(&code.0.to_le_bytes());
    out
}

impl SdoRequest {
    /// The request's 8 bytes.
    pub fn to_bytes(&self) -> [u8; 8] {
        let mut out = [0u8; 8];
        match self {
            SdoRequest::InitiateDownload {
                index,
                subindex,
                data,
            } => {
                data.encode(CCS_INITIATE_DOWNLOAD, &mut out);
                multiplexer(&mut out, *index, *subindex);
            }
            SdoRequest::DownloadSegment(s) => s.encode(&mut out),
            SdoRequest::InitiateUpload { index, subindex } => {
                out[0] = CCS_INITIATE_UPLOAD << 5;
                multiplexer(&mut out, *index, *subindex);
            }
            SdoRequest::UploadSegment { toggle } => {
                out[0] = CCS_UPLOAD_SEGMENT << 5 | u8::from(*toggle) << 4;
            }
            SdoRequest::Abort {
                index,
                subindex,
                code,
            } => out = abort_frame(*index, *subindex, *code),
            SdoRequest::InitiateBlockDownload {
                index,
                subindex,
                crc,
                size,
            } => {
                out[0] =
                    CCS_BLOCK_DOWNLOAD << 5 | u8::from(*crc) << 2 | u8::from(size.is_some()) << 1;
                multiplexer(&mut out, *index, *subindex);
                out[4..].copy_from_slice(&size.unwrap_or(0).to_le_bytes());
            }
            SdoRequest::EndBlockDownload { unused, crc } => {
                out[0] = CCS_BLOCK_DOWNLOAD << 5 | (unused & 0x07) << 2 | SS_END;
                out[1..3].copy_from_slice(&crc.to_le_bytes());
            }
        }
        out
    }

    /// Reads a request; never panics.
    pub fn from_bytes(b: &[u8; 8]) -> Result<Self, SdoDecodeError> {
        let (index, subindex) = index_of(b);
        Ok(match b[0] >> 5 {
            CCS_DOWNLOAD_SEGMENT => SdoRequest::DownloadSegment(Segment::decode(b)),
            CCS_INITIATE_DOWNLOAD => SdoRequest::InitiateDownload {
                index,
                subindex,
                data: Initiate::decode(b),
            },
            CCS_INITIATE_UPLOAD => SdoRequest::InitiateUpload { index, subindex },
            CCS_UPLOAD_SEGMENT => SdoRequest::UploadSegment {
                toggle: b[0] & 0x10 != 0,
            },
            CS_ABORT => SdoRequest::Abort {
                index,
                subindex,
                code: AbortCode(u32::from_le_bytes([b[4], b[5], b[6], b[7]])),
            },
            CCS_BLOCK_DOWNLOAD if b[0] & 0x01 == SS_INITIATE => SdoRequest::InitiateBlockDownload {
                index,
                subindex,
                crc: b[0] & 0x04 != 0,
                size: (b[0] & 0x02 != 0).then(|| u32::from_le_bytes([b[4], b[5], b[6], b[7]])),
            },
            CCS_BLOCK_DOWNLOAD => SdoRequest::EndBlockDownload {
                unused: b[0] >> 2 & 0x07,
                crc: u16::from_le_bytes([b[1], b[2]]),
            },
            other @ (CCS_BLOCK_UPLOAD | 7..) => {
                return Err(SdoDecodeError::UnsupportedCommand(other));
            }
        })
    }

    /// The index and subindex the request names, if it names one.
    pub fn multiplexer(&self) -> Option<(u16, u8)> {
        match *self {
            SdoRequest::InitiateDownload {
                index, subindex, ..
            }
            | SdoRequest::InitiateUpload { index, subindex }
            | SdoRequest::InitiateBlockDownload {
                index, subindex, ..
            }
            | SdoRequest::Abort {
                index, subindex, ..
            } => Some((index, subindex)),
            SdoRequest::DownloadSegment(_)
            | SdoRequest::UploadSegment { .. }
            | SdoRequest::EndBlockDownload { .. } => None,
        }
    }
}

impl SdoResponse {
    /// The response's 8 bytes.
    pub fn to_bytes(&self) -> [u8; 8] {
        let mut out = [0u8; 8];
        match self {
            SdoResponse::InitiateDownload { index, subindex } => {
                out[0] = SCS_INITIATE_DOWNLOAD << 5;
                multiplexer(&mut out, *index, *subindex);
            }
            SdoResponse::DownloadSegment { toggle } => {
                out[0] = SCS_DOWNLOAD_SEGMENT << 5 | u8::from(*toggle) << 4;
            }
            SdoResponse::InitiateUpload {
                index,
                subindex,
                data,
            } => {
                data.encode(SCS_INITIATE_UPLOAD, &mut out);
                multiplexer(&mut out, *index, *subindex);
            }
            SdoResponse::UploadSegment(s) => s.encode(&mut out),
            SdoResponse::Abort {
                index,
                subindex,
                code,
            } => out = abort_frame(*index, *subindex, *code),
            SdoResponse::InitiateBlockDownload {
                index,
                subindex,
                crc,
                blksize,
            } => {
                out[0] = SCS_BLOCK_DOWNLOAD << 5 | u8::from(*crc) << 2 | SS_INITIATE;
                multiplexer(&mut out, *index, *subindex);
                out[4] = *blksize;
            }
            SdoResponse::BlockAck { ackseq, blksize } => {
                out[0] = SCS_BLOCK_DOWNLOAD << 5 | SS_ACK;
                out[1] = *ackseq;
                out[2] = *blksize;
            }
            SdoResponse::EndBlockDownload => out[0] = SCS_BLOCK_DOWNLOAD << 5 | SS_END,
        }
        out
    }

    /// Reads a response; never panics.
    pub fn from_bytes(b: &[u8; 8]) -> Result<Self, SdoDecodeError> {
        let (index, subindex) = index_of(b);
        Ok(match b[0] >> 5 {
            SCS_UPLOAD_SEGMENT => SdoResponse::UploadSegment(Segment::decode(b)),
            SCS_DOWNLOAD_SEGMENT => SdoResponse::DownloadSegment {
                toggle: b[0] & 0x10 != 0,
            },
            SCS_INITIATE_UPLOAD => SdoResponse::InitiateUpload {
                index,
                subindex,
                data: Initiate::decode(b),
            },
            SCS_INITIATE_DOWNLOAD => SdoResponse::InitiateDownload { index, subindex },
            CS_ABORT => SdoResponse::Abort {
                index,
                subindex,
                code: AbortCode(u32::from_le_bytes([b[4], b[5], b[6], b[7]])),
            },
            SCS_BLOCK_DOWNLOAD => match b[0] & 0x03 {
                SS_INITIATE => SdoResponse::InitiateBlockDownload {
                    index,
                    subindex,
                    crc: b[0] & 0x04 != 0,
                    blksize: block_size(b[4])?,
                },
                SS_END => SdoResponse::EndBlockDownload,
                SS_ACK => {
                    if b[1] > MAX_BLOCK_SIZE {
                        return Err(SdoDecodeError::SequenceNumber(b[1]));
                    }
                    SdoResponse::BlockAck {
                        ackseq: b[1],
                        blksize: block_size(b[2])?,
                    }
                }
                other => return Err(SdoDecodeError::UnsupportedSubcommand(other)),
            },
            other => return Err(SdoDecodeError::UnsupportedCommand(other)),
        })
    }
}

/// A CiA 301 SDO abort code.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct AbortCode(pub u32);

impl AbortCode {
    /// Toggle bit not alternated.
    pub const TOGGLE: AbortCode = AbortCode(0x0503_0000);
    /// SDO protocol timed out.
    pub const TIMEOUT: AbortCode = AbortCode(0x0504_0000);
    /// Client/server command specifier not valid or unknown.
    pub const COMMAND_INVALID: AbortCode = AbortCode(0x0504_0001);
    /// Invalid block size (block mode only).
    pub const INVALID_BLOCK_SIZE: AbortCode = AbortCode(0x0504_0002);
    /// Invalid sequence number (block mode only).
    pub const INVALID_SEQUENCE: AbortCode = AbortCode(0x0504_0003);
    /// CRC error (block mode only).
    pub const CRC: AbortCode = AbortCode(0x0504_0004);
    /// Out of memory.
    pub const OUT_OF_MEMORY: AbortCode = AbortCode(0x0504_0005);
    /// Unsupported access to an object.
    pub const UNSUPPORTED_ACCESS: AbortCode = AbortCode(0x0601_0000);
    /// Attempt to read a write-only object.
    pub const WRITE_ONLY: AbortCode = AbortCode(0x0601_0001);
    /// Attempt to write a read-only object.
    pub const READ_ONLY: AbortCode = AbortCode(0x0601_0002);
    /// Object does not exist in the object dictionary.
    pub const NO_OBJECT: AbortCode = AbortCode(0x0602_0000);
    /// Data type does not match, length of service parameter does not match.
    pub const LENGTH_MISMATCH: AbortCode = AbortCode(0x0607_0010);
    /// Data type does not match, length of service parameter too high.
    pub const LENGTH_TOO_HIGH: AbortCode = AbortCode(0x0607_0012);
    /// Data type does not match, length of service parameter too low.
    pub const LENGTH_TOO_LOW: AbortCode = AbortCode(0x0607_0013);
    /// Subindex does not exist.
    pub const NO_SUBINDEX: AbortCode = AbortCode(0x0609_0011);
    /// Invalid value for parameter (download only).
    pub const INVALID_VALUE: AbortCode = AbortCode(0x0609_0030);
    /// Value of parameter written too high (download only).
    pub const VALUE_TOO_HIGH: AbortCode = AbortCode(0x0609_0031);
    /// Value of parameter written too low (download only).
    pub const VALUE_TOO_LOW: AbortCode = AbortCode(0x0609_0032);
    /// General error.
    pub const GENERAL: AbortCode = AbortCode(0x0800_0000);
    /// Data cannot be transferred or stored to the application.
    pub const CANNOT_STORE: AbortCode = AbortCode(0x0800_0020);
    /// Data cannot be transferred or stored because of local control.
    pub const LOCAL_CONTROL: AbortCode = AbortCode(0x0800_0021);
    /// Data cannot be transferred or stored because of the present device state.
    pub const DEVICE_STATE: AbortCode = AbortCode(0x0800_0022);

    /// Every code this crate names, with its meaning.
    pub const KNOWN: [AbortCode; 22] = [
        AbortCode::TOGGLE,
        AbortCode::TIMEOUT,
        AbortCode::COMMAND_INVALID,
        AbortCode::INVALID_BLOCK_SIZE,
        AbortCode::INVALID_SEQUENCE,
        AbortCode::CRC,
        AbortCode::OUT_OF_MEMORY,
        AbortCode::UNSUPPORTED_ACCESS,
        AbortCode::WRITE_ONLY,
        AbortCode::READ_ONLY,
        AbortCode::NO_OBJECT,
        AbortCode::LENGTH_MISMATCH,
        AbortCode::LENGTH_TOO_HIGH,
        AbortCode::LENGTH_TOO_LOW,
        AbortCode::NO_SUBINDEX,
        AbortCode::INVALID_VALUE,
        AbortCode::VALUE_TOO_HIGH,
        AbortCode::VALUE_TOO_LOW,
        AbortCode::GENERAL,
        AbortCode::CANNOT_STORE,
        AbortCode::LOCAL_CONTROL,
        AbortCode::DEVICE_STATE,
    ];

    /// The code's meaning in words (CiA 301 table 22), or `None` for a code
    /// this crate does not name.
    pub const fn meaning(self) -> Option<&'static str> {
        Some(match self.0 {
            0x0503_0000 => "toggle bit not alternated",
            0x0504_0000 => "SDO protocol timed out",
            0x0504_0001 => "client/server command specifier not valid or unknown",
            0x0504_0002 => "invalid block size",
            0x0504_0003 => "invalid sequence number",
            0x0504_0004 => "CRC error",
            0x0504_0005 => "out of memory",
            0x0601_0000 => "unsupported access to an object",
            0x0601_0001 => "attempt to read a write only object",
            0x0601_0002 => "attempt to write a read only object",
            0x0602_0000 => "object does not exist in the object dictionary",
            0x0607_0010 => "data type does not match, length of service parameter does not match",
            0x0607_0012 => "data type does not match, length of service parameter too high",
            0x0607_0013 => "data type does not match, length of service parameter too low",
            0x0609_0011 => "subindex does not exist",
            0x0609_0030 => "invalid value for parameter",
            0x0609_0031 => "value of parameter written too high",
            0x0609_0032 => "value of parameter written too low",
            0x0800_0000 => "general error",
            0x0800_0020 => "data cannot be transferred or stored to the application",
            0x0800_0021 => "data cannot be transferred or stored because of local control",
            0x0800_0022 => {
                "data cannot be transferred or stored because of the present device state"
            }
            _ => return None,
        })
    }
}

impl fmt::Display for AbortCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.meaning() {
            Some(m) => write!(f, "0x{:08X} ({m})", self.0),
            None => write!(f, "0x{:08X} (unknown abort code)", self.0),
        }
    }
}

/// The raw 8 bytes of an SDO frame as the message layer carries them; read
/// them with [`SdoRequest::from_bytes`] or [`SdoResponse::from_bytes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SdoFrame(pub [u8; 8]);

impl From<SdoRequest> for SdoFrame {
    fn from(r: SdoRequest) -> Self {
        SdoFrame(r.to_bytes())
    }
}

impl From<SdoResponse> for SdoFrame {
    fn from(r: SdoResponse) -> Self {
        SdoFrame(r.to_bytes())
    }
}

impl SdoFrame {
    pub(crate) fn to_raw(self) -> [i64; 4] {
        let w = u64::from_le_bytes(self.0);
        [
            (w & 0xFF) as i64,
            (w >> 8 & 0xFFFF) as i64,
            (w >> 24 & 0xFF) as i64,
            (w >> 32) as i64,
        ]
    }

    pub(crate) fn from_raw(raw: &[i64]) -> Self {
        let [command, index, subindex, data] = crate::message::fields::<4>(raw);
        let w = (command as u64 & 0xFF)
            | (index as u64 & 0xFFFF) << 8
            | (subindex as u64 & 0xFF) << 24
            | (data as u64 & 0xFFFF_FFFF) << 32;
        SdoFrame(w.to_le_bytes())
    }
}

/// The DBC's view of an SDO frame: the fields of an initiate or abort
/// frame (a segment's bytes 1–7 are data, whatever the names say).
pub(crate) const SDO_SIGNALS: [Signal; 4] = [
    field("command", 0, 8),
    field("index", 8, 16),
    field("subindex", 24, 8),
    field("data", 32, 32),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_have_the_cia_301_byte_layout() {
        let r = SdoRequest::InitiateDownload {
            index: 0x2000,
            subindex: 1,
            data: Initiate::Expedited(Expedited::new(&[1, 2]).unwrap()),
        };
        assert_eq!(r.to_bytes(), [0x2B, 0x00, 0x20, 0x01, 1, 2, 0, 0]);
        let r = SdoRequest::InitiateUpload {
            index: 0x1018,
            subindex: 1,
        };
        assert_eq!(r.to_bytes(), [0x40, 0x18, 0x10, 0x01, 0, 0, 0, 0]);
        assert_eq!(
            SdoRequest::UploadSegment { toggle: true }.to_bytes()[0],
            0x70
        );
        let seg = Segment::new(&[9, 9, 9], true, true).unwrap();
        assert_eq!(
            SdoRequest::DownloadSegment(seg).to_bytes(),
            [0x19, 9, 9, 9, 0, 0, 0, 0]
        );
        let abort = SdoResponse::Abort {
            index: 0x2000,
            subindex: 0,
            code: AbortCode::NO_OBJECT,
        };
        assert_eq!(abort.to_bytes(), [0x80, 0x00, 0x20, 0, 0, 0, 0x02, 0x06]);
        let size = SdoResponse::InitiateUpload {
            index: 0x1008,
            subindex: 0,
            data: Initiate::Segmented(Some(18)),
        };
        assert_eq!(size.to_bytes(), [0x41, 0x08, 0x10, 0, 18, 0, 0, 0]);
    }

    #[test]
    fn block_upload_and_the_reserved_specifier_are_refused() {
        for cs in [5u8, 7] {
            let b = [cs << 5, 0, 0, 0, 0, 0, 0, 0];
            assert_eq!(
                SdoRequest::from_bytes(&b),
                Err(SdoDecodeError::UnsupportedCommand(cs))
            );
        }
        for cs in [6u8, 7] {
            let b = [cs << 5, 0, 0, 0, 0, 0, 0, 0];
            assert_eq!(
                SdoResponse::from_bytes(&b),
                Err(SdoDecodeError::UnsupportedCommand(cs))
            );
        }
    }

    #[test]
    fn block_download_frames_have_the_cia_301_byte_layout() {
        // Initiate: ccs 6, cc (CRC) bit 2, s bit 1, cs 0; size in bytes 4-7.
        let r = SdoRequest::InitiateBlockDownload {
            index: 0x1F50,
            subindex: 1,
            crc: true,
            size: Some(102_400),
        };
        let bytes = [0xC6, 0x50, 0x1F, 0x01, 0x00, 0x90, 0x01, 0x00];
        assert_eq!(r.to_bytes(), bytes);
        assert_eq!(SdoRequest::from_bytes(&bytes), Ok(r));
        // Without CRC or size: 0xC0 and the size bytes unread.
        let bare = [0xC0, 0x50, 0x1F, 0x01, 9, 9, 9, 9];
        assert_eq!(
            SdoRequest::from_bytes(&bare),
            Ok(SdoRequest::InitiateBlockDownload {
                index: 0x1F50,
                subindex: 1,
                crc: false,
                size: None
            })
        );
        // The server's answer: scs 5, sc bit 2, blksize in byte 4.
        let r = SdoResponse::InitiateBlockDownload {
            index: 0x1F50,
            subindex: 1,
            crc: true,
            blksize: 127,
        };
        let bytes = [0xA4, 0x50, 0x1F, 0x01, 0x7F, 0, 0, 0];
        assert_eq!(r.to_bytes(), bytes);
        assert_eq!(SdoResponse::from_bytes(&bytes), Ok(r));
        // Segment 5 and the last one, 0x83.
        let s = BlockSegment::new(5, false, &[1, 2, 3, 4, 5, 6, 7]).unwrap();
        assert_eq!(s.to_bytes(), [0x05, 1, 2, 3, 4, 5, 6, 7]);
        let s = BlockSegment::new(3, true, &[0xAA, 0xBB]).unwrap();
        assert_eq!(s.to_bytes(), [0x83, 0xAA, 0xBB, 0, 0, 0, 0, 0]);
        assert_eq!(BlockSegment::from_bytes(&s.to_bytes()), Ok(s));
        // Sub-block ack: ss 2, ackseq byte 1, blksize byte 2.
        let r = SdoResponse::BlockAck {
            ackseq: 126,
            blksize: 127,
        };
        assert_eq!(r.to_bytes(), [0xA2, 126, 127, 0, 0, 0, 0, 0]);
        // End: n (5 unused bytes) in bits 4..2, cs 1, CRC in bytes 1-2.
        let r = SdoRequest::EndBlockDownload {
            unused: 5,
            crc: 0x31C3,
        };
        let bytes = [0xD5, 0xC3, 0x31, 0, 0, 0, 0, 0];
        assert_eq!(r.to_bytes(), bytes);
        assert_eq!(SdoRequest::from_bytes(&bytes), Ok(r));
        assert_eq!(
            SdoResponse::EndBlockDownload.to_bytes(),
            [0xA1, 0, 0, 0, 0, 0, 0, 0]
        );
        assert_eq!(
            SdoResponse::from_bytes(&[0xA1, 0, 0, 0, 0, 0, 0, 0]),
            Ok(SdoResponse::EndBlockDownload)
        );
    }

    #[test]
    fn malformed_block_frames_are_errors() {
        assert_eq!(
            BlockSegment::from_bytes(&[0x80, 0, 0, 0, 0, 0, 0, 0]),
            Err(SdoDecodeError::SequenceNumber(0))
        );
        assert_eq!(BlockSegment::new(0, false, &[]), None);
        assert_eq!(BlockSegment::new(128, false, &[]), None);
        assert_eq!(BlockSegment::new(1, false, &[0; 8]), None);
        assert_eq!(
            SdoResponse::from_bytes(&[0xA2, 1, 0, 0, 0, 0, 0, 0]),
            Err(SdoDecodeError::BlockSize(0))
        );
        assert_eq!(
            SdoResponse::from_bytes(&[0xA2, 128, 5, 0, 0, 0, 0, 0]),
            Err(SdoDecodeError::SequenceNumber(128))
        );
        assert_eq!(
            SdoResponse::from_bytes(&[0xA4, 0x50, 0x1F, 1, 200, 0, 0, 0]),
            Err(SdoDecodeError::BlockSize(200))
        );
        assert_eq!(
            SdoResponse::from_bytes(&[0xA3, 0, 0, 0, 0, 0, 0, 0]),
            Err(SdoDecodeError::UnsupportedSubcommand(3))
        );
    }

    #[test]
    fn the_crc_is_crc16_ccitt_with_initial_value_zero() {
        // The catalogue's check value of CRC-16/XMODEM: "123456789".
        assert_eq!(Crc16::of(b"123456789"), 0x31C3);
        assert_eq!(Crc16::of(&[]), 0);
        // Hand-worked: one byte 0x01 shifts the polynomial in: 0x1021.
        assert_eq!(Crc16::of(&[0x01]), 0x1021);
        let mut c = Crc16::new();
        c.update(b"1234");
        c.update(b"");
        c.update(b"56789");
        assert_eq!(c.value(), 0x31C3);
    }

    #[test]
    fn every_named_abort_code_has_a_meaning_and_others_do_not() {
        for code in AbortCode::KNOWN {
            assert!(code.meaning().is_some(), "{code}");
        }
        assert_eq!(AbortCode(0x1234_5678).meaning(), None);
        let mut text = heapless::String::<96>::new();
        core::fmt::write(&mut text, format_args!("{}", AbortCode::READ_ONLY)).unwrap();
        assert_eq!(text, "0x06010002 (attempt to write a read only object)");
    }
}
