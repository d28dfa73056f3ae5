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

use pamrig_protocol::od::{self, Entry, MAX_VALUE_LEN};
use pamrig_protocol::sdo::{Expedited, Initiate, SEGMENT_LEN, Segment};
use pamrig_protocol::{AbortCode, SdoRequest, SdoResponse};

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
}

/// The SDO server's state: the transfer under way and its buffer.
#[derive(Clone, Copy, Debug, Default)]
pub struct SdoServer {
    transfer: Transfer,
    buf: [u8; MAX_VALUE_LEN],
    len: usize,
    deadline_us: u64,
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

    /// Whether a segmented transfer is under way.
    pub fn busy(&self) -> bool {
        !matches!(self.transfer, Transfer::Idle)
    }

    /// The abort to send when the transfer under way has timed out at
    /// `now_us`; the server is then idle.
    pub fn poll(&mut self, now_us: u64) -> Option<SdoResponse> {
        let entry = match self.transfer {
            Transfer::Idle => return None,
            Transfer::Upload { entry, .. } | Transfer::Download { entry, .. } => entry,
        };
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
        }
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
        if let Err(code) = dict.check_write(entry) {
            return abort(entry, code);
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
        let (index, subindex) = match self.transfer {
            Transfer::Idle => (0, 0),
            Transfer::Upload { entry, .. } | Transfer::Download { entry, .. } => {
                (entry.index, entry.subindex)
            }
        };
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
