//! A CiA 301 SDO client: expedited and segmented upload and download of a
//! node's object dictionary through a [`Session`], with abort codes in words.
//!
//! One request frame at a time goes out and its response is awaited
//! ([`Session::sdo_exchange`]); on the built-in rig the lockstep nodes
//! answer at once, in no simulated time, so an exchange between two
//! control cycles leaves the cycles as they were.

use std::time::Duration;

use pamrig_protocol::sdo::{Expedited, Initiate, SEGMENT_LEN, Segment};
use pamrig_protocol::{AbortCode, NodeId, SdoFrame, SdoRequest, SdoResponse};

use crate::session::{Session, SessionError};

/// How long a client waits for each response.
pub const RESPONSE_TIMEOUT: Duration = Duration::from_millis(500);

/// Why an SDO transfer failed.
#[derive(Debug, thiserror::Error)]
pub enum SdoError {
    /// The node refused or abandoned the transfer.
    #[error("node {node}, {index:04X}:{subindex}: SDO abort {code}")]
    Abort {
        /// The node.
        node: NodeId,
        /// Object index.
        index: u16,
        /// Subindex.
        subindex: u8,
        /// The abort code, whose meaning the message gives.
        code: AbortCode,
    },
    /// The node did not answer in time.
    #[error("node {node}, {index:04X}:{subindex}: no SDO response within {timeout_ms} ms")]
    Timeout {
        /// The node.
        node: NodeId,
        /// Object index.
        index: u16,
        /// Subindex.
        subindex: u8,
        /// The wait, ms.
        timeout_ms: u128,
    },
    /// The node answered with something the transfer did not expect.
    #[error("node {node}, {index:04X}:{subindex}: unexpected SDO response {response}")]
    Protocol {
        /// The node.
        node: NodeId,
        /// Object index.
        index: u16,
        /// Subindex.
        subindex: u8,
        /// What came, in words.
        response: String,
    },
    /// The session failed.
    #[error(transparent)]
    Session(#[from] SessionError),
}

impl SdoError {
    /// The abort code, for an abort.
    pub fn abort_code(&self) -> Option<AbortCode> {
        match self {
            SdoError::Abort { code, .. } => Some(*code),
            _ => None,
        }
    }
}

struct Transfer<'a> {
    session: &'a mut Session,
    node: NodeId,
    index: u16,
    subindex: u8,
}

impl Transfer<'_> {
    fn exchange(&mut self, request: SdoRequest) -> Result<SdoResponse, SdoError> {
        let reply =
            self.session
                .sdo_exchange(self.node, SdoFrame::from(request), RESPONSE_TIMEOUT)?;
        let Some(frame) = reply else {
            return Err(SdoError::Timeout {
                node: self.node,
                index: self.index,
                subindex: self.subindex,
                timeout_ms: RESPONSE_TIMEOUT.as_millis(),
            });
        };
        match SdoResponse::from_bytes(&frame.0) {
            Ok(SdoResponse::Abort { code, .. }) => Err(SdoError::Abort {
                node: self.node,
                index: self.index,
                subindex: self.subindex,
                code,
            }),
            Ok(r) => Ok(r),
            Err(e) => Err(self.unexpected(e.to_string())),
        }
    }

    fn unexpected(&self, response: String) -> SdoError {
        SdoError::Protocol {
            node: self.node,
            index: self.index,
            subindex: self.subindex,
            response,
        }
    }

    /// Tells the server the transfer is over, after a protocol error.
    fn abort(&mut self, code: AbortCode) {
        let request = SdoRequest::Abort {
            index: self.index,
            subindex: self.subindex,
            code,
        };
        // The server answers no abort: the wait times out at once on the
        // built-in rig, and an interface's error is the one already reported.
        let _ = self
            .session
            .sdo_exchange(self.node, SdoFrame::from(request), Duration::ZERO);
    }
}

/// Reads `index`:`subindex` of `node`.
pub fn upload(
    session: &mut Session,
    node: NodeId,
    index: u16,
    subindex: u8,
) -> Result<Vec<u8>, SdoError> {
    let mut t = Transfer {
        session,
        node,
        index,
        subindex,
    };
    let size = match t.exchange(SdoRequest::InitiateUpload { index, subindex })? {
        SdoResponse::InitiateUpload {
            data: Initiate::Expedited(e),
            ..
        } => return Ok(e.as_bytes().to_vec()),
        SdoResponse::InitiateUpload {
            data: Initiate::Segmented(size),
            ..
        } => size,
        other => {
            t.abort(AbortCode::COMMAND_INVALID);
            return Err(t.unexpected(format!("{other:?}")));
        }
    };
    let mut data = Vec::new();
    let mut toggle = false;
    loop {
        match t.exchange(SdoRequest::UploadSegment { toggle })? {
            SdoResponse::UploadSegment(s) if s.toggle == toggle => {
                data.extend_from_slice(s.as_bytes());
                if s.last {
                    break;
                }
            }
            SdoResponse::UploadSegment(_) => {
                t.abort(AbortCode::TOGGLE);
                return Err(t.unexpected("segment with the wrong toggle bit".to_owned()));
            }
            other => {
                t.abort(AbortCode::COMMAND_INVALID);
                return Err(t.unexpected(format!("{other:?}")));
            }
        }
        toggle = !toggle;
    }
    if size.is_some_and(|s| s as usize != data.len()) {
        return Err(t.unexpected(format!(
            "{} bytes where the node announced {size:?}",
            data.len()
        )));
    }
    Ok(data)
}

/// Writes `data` to `index`:`subindex` of `node`: expedited up to four
/// bytes, segmented above (or always, with `segmented`).
pub fn download(
    session: &mut Session,
    node: NodeId,
    index: u16,
    subindex: u8,
    data: &[u8],
    segmented: bool,
) -> Result<(), SdoError> {
    let mut t = Transfer {
        session,
        node,
        index,
        subindex,
    };
    let expedited = (!segmented).then(|| Expedited::new(data)).flatten();
    let initiate = match expedited {
        Some(e) => Initiate::Expedited(e),
        None => Initiate::Segmented(Some(data.len() as u32)),
    };
    let request = SdoRequest::InitiateDownload {
        index,
        subindex,
        data: initiate,
    };
    match t.exchange(request)? {
        SdoResponse::InitiateDownload { .. } => {}
        other => {
            t.abort(AbortCode::COMMAND_INVALID);
            return Err(t.unexpected(format!("{other:?}")));
        }
    }
    if expedited.is_some() {
        return Ok(());
    }
    let mut chunks: Vec<&[u8]> = data.chunks(SEGMENT_LEN).collect();
    if chunks.is_empty() {
        chunks.push(&[]);
    }
    let mut toggle = false;
    let n = chunks.len();
    for (i, chunk) in chunks.into_iter().enumerate() {
        let segment = Segment::new(chunk, toggle, i + 1 == n).unwrap_or(Segment::empty(toggle));
        match t.exchange(SdoRequest::DownloadSegment(segment))? {
            SdoResponse::DownloadSegment { toggle: t2 } if t2 == toggle => {}
            other => {
                t.abort(AbortCode::TOGGLE);
                return Err(t.unexpected(format!("{other:?}")));
            }
        }
        toggle = !toggle;
    }
    Ok(())
}
