//! A CiA 301 SDO client: expedited and segmented upload and download of a
//! node's object dictionary through a [`Session`], with abort codes in words.
//!
//! A transfer is a [`Transfer`]: the request to send first, then, for each
//! response, the next request or the outcome. [`upload`] and [`download`]
//! run one to its end with [`Session::sdo_exchange`] (one request frame at
//! a time, its response awaited); on the built-in rig the lockstep nodes
//! answer at once, in no simulated time, so an exchange between two
//! control cycles leaves the cycles as they were. The GUI's live loop steps
//! the same [`Transfer`] between cycles instead, without waiting
//! ([`Session::sdo_send`], [`Session::sdo_poll`]).
//!
//! [`block_download`] writes a DOMAIN entry (a program image into 0x1F50)
//! with a CiA 301 block download: sub-blocks of as many segments as the
//! node asks for, each sent without waiting ([`Session::sdo_send_burst`])
//! and acknowledged once; a short acknowledgement (segments lost on the
//! bus) makes the client repeat from the first segment the node did not
//! take, and the end frame carries the CRC of the whole image.

use std::time::Duration;

use pamrig_protocol::sdo::{
    BlockSegment, Crc16, Expedited, Initiate, SEGMENT_LEN, SdoDecodeError, Segment,
};
use pamrig_protocol::{AbortCode, NodeId, SdoFrame, SdoRequest, SdoResponse};

use crate::{Session, SessionError};

/// How long a client waits for each response.
pub const RESPONSE_TIMEOUT: Duration = Duration::from_millis(500);
/// How long a block download waits for the answer to its end: a node
/// that takes a firmware image checks its signature first (about 40 M
/// instructions for a 200 KiB image on the emulated Cortex-M4, a quarter
/// of a second at 170 MHz before flash wait states).
pub const END_BLOCK_TIMEOUT: Duration = Duration::from_secs(5);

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
    /// The host has not heard from the node: no request was sent.
    #[error("node {node}: not heard from (no heartbeat yet), no SDO request sent")]
    NoNode {
        /// The node.
        node: u8,
    },
    /// Not sent: an earlier transfer to the node timed out.
    #[error(
        "node {node}, {index:04X}:{subindex}: not sent, an earlier transfer to the node timed out"
    )]
    Cancelled {
        /// The node.
        node: NodeId,
        /// Object index.
        index: u16,
        /// Subindex.
        subindex: u8,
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

/// What a transfer does after a response.
#[derive(Debug)]
pub enum Progress {
    /// Send this request and wait for its response.
    Next(SdoRequest),
    /// The transfer is over: the value read (empty for a download).
    Done(Vec<u8>),
    /// The transfer failed; `abort`, if any, tells the server it is over
    /// (no response comes to it).
    Failed {
        /// Why.
        error: SdoError,
        /// The client's abort to send.
        abort: Option<SdoRequest>,
    },
}

#[derive(Debug)]
enum Phase {
    /// Waiting for the initiate upload response.
    UploadInitiate,
    /// Receiving segments.
    UploadSegments {
        size: Option<u32>,
        data: Vec<u8>,
        toggle: bool,
    },
    /// Waiting for the initiate download response; then these segments
    /// (none for an expedited download).
    DownloadInitiate { segments: Vec<Segment> },
    /// Sent segment `next - 1`, waiting for its acknowledgement.
    DownloadSegments {
        segments: Vec<Segment>,
        next: usize,
        toggle: bool,
    },
}

/// One upload or download, request by request, whoever carries the frames.
#[derive(Debug)]
pub struct Transfer {
    node: NodeId,
    index: u16,
    subindex: u8,
    phase: Phase,
}

impl Transfer {
    /// An upload of `index`:`subindex` of `node`, and its first request.
    pub fn upload(node: NodeId, index: u16, subindex: u8) -> (Self, SdoRequest) {
        let t = Self {
            node,
            index,
            subindex,
            phase: Phase::UploadInitiate,
        };
        (t, SdoRequest::InitiateUpload { index, subindex })
    }

    /// A download of `data` to `index`:`subindex` of `node` (expedited up
    /// to four bytes, segmented above or always with `segmented`), and its
    /// first request.
    pub fn download(
        node: NodeId,
        index: u16,
        subindex: u8,
        data: &[u8],
        segmented: bool,
    ) -> (Self, SdoRequest) {
        let expedited = (!segmented).then(|| Expedited::new(data)).flatten();
        let (initiate, segments) = match expedited {
            Some(e) => (Initiate::Expedited(e), Vec::new()),
            None => {
                let mut chunks: Vec<&[u8]> = data.chunks(SEGMENT_LEN).collect();
                if chunks.is_empty() {
                    chunks.push(&[]);
                }
                let n = chunks.len();
                let segments = chunks
                    .into_iter()
                    .enumerate()
                    .map(|(i, chunk)| {
                        let toggle = i % 2 == 1;
                        Segment::new(chunk, toggle, i + 1 == n).unwrap_or(Segment::empty(toggle))
                    })
                    .collect();
                (Initiate::Segmented(Some(data.len() as u32)), segments)
            }
        };
        let t = Self {
            node,
            index,
            subindex,
            phase: Phase::DownloadInitiate { segments },
        };
        let request = SdoRequest::InitiateDownload {
            index,
            subindex,
            data: initiate,
        };
        (t, request)
    }

    /// The node.
    pub fn node(&self) -> NodeId {
        self.node
    }

    /// The entry's index and subindex.
    pub fn entry(&self) -> (u16, u8) {
        (self.index, self.subindex)
    }

    /// The error of a response that did not come within `timeout`.
    pub fn timed_out(&self, timeout: Duration) -> SdoError {
        SdoError::Timeout {
            node: self.node,
            index: self.index,
            subindex: self.subindex,
            timeout_ms: timeout.as_millis(),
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

    fn fail(&self, code: AbortCode, response: String) -> Progress {
        Progress::Failed {
            error: self.unexpected(response),
            abort: Some(SdoRequest::Abort {
                index: self.index,
                subindex: self.subindex,
                code,
            }),
        }
    }

    /// Takes the node's response to the last request.
    pub fn on_response(&mut self, frame: &SdoFrame) -> Progress {
        let response = match SdoResponse::from_bytes(&frame.0) {
            Ok(SdoResponse::Abort { code, .. }) => {
                return Progress::Failed {
                    error: SdoError::Abort {
                        node: self.node,
                        index: self.index,
                        subindex: self.subindex,
                        code,
                    },
                    abort: None,
                };
            }
            Ok(r) => r,
            Err(e) => {
                return Progress::Failed {
                    error: self.unexpected(e.to_string()),
                    abort: None,
                };
            }
        };
        let phase = std::mem::replace(&mut self.phase, Phase::UploadInitiate);
        match (phase, response) {
            (
                Phase::UploadInitiate,
                SdoResponse::InitiateUpload {
                    data: Initiate::Expedited(e),
                    ..
                },
            ) => Progress::Done(e.as_bytes().to_vec()),
            (
                Phase::UploadInitiate,
                SdoResponse::InitiateUpload {
                    data: Initiate::Segmented(size),
                    ..
                },
            ) => {
                self.phase = Phase::UploadSegments {
                    size,
                    data: Vec::new(),
                    toggle: false,
                };
                Progress::Next(SdoRequest::UploadSegment { toggle: false })
            }
            (
                Phase::UploadSegments {
                    size,
                    mut data,
                    toggle,
                },
                SdoResponse::UploadSegment(s),
            ) => {
                if s.toggle != toggle {
                    return self.fail(
                        AbortCode::TOGGLE,
                        "segment with the wrong toggle bit".to_owned(),
                    );
                }
                data.extend_from_slice(s.as_bytes());
                if !s.last {
                    self.phase = Phase::UploadSegments {
                        size,
                        data,
                        toggle: !toggle,
                    };
                    return Progress::Next(SdoRequest::UploadSegment { toggle: !toggle });
                }
                if size.is_some_and(|s| s as usize != data.len()) {
                    return Progress::Failed {
                        error: self.unexpected(format!(
                            "{} bytes where the node announced {size:?}",
                            data.len()
                        )),
                        abort: None,
                    };
                }
                Progress::Done(data)
            }
            (Phase::DownloadInitiate { segments }, SdoResponse::InitiateDownload { .. }) => {
                self.next_segment(segments, 0, false)
            }
            (
                Phase::DownloadSegments {
                    segments,
                    next,
                    toggle,
                },
                SdoResponse::DownloadSegment { toggle: t2 },
            ) if t2 == toggle => self.next_segment(segments, next, !toggle),
            (Phase::DownloadSegments { .. }, other) => {
                self.fail(AbortCode::TOGGLE, format!("{other:?}"))
            }
            (_, other) => self.fail(AbortCode::COMMAND_INVALID, format!("{other:?}")),
        }
    }

    fn next_segment(&mut self, segments: Vec<Segment>, next: usize, toggle: bool) -> Progress {
        let Some(segment) = segments.get(next).copied() else {
            return Progress::Done(Vec::new());
        };
        self.phase = Phase::DownloadSegments {
            segments,
            next: next + 1,
            toggle,
        };
        Progress::Next(SdoRequest::DownloadSegment(segment))
    }
}

/// Runs `transfer` to its end, one exchange at a time.
fn run(
    session: &mut Session,
    mut transfer: Transfer,
    first: SdoRequest,
) -> Result<Vec<u8>, SdoError> {
    let node = transfer.node;
    let mut request = first;
    loop {
        let reply = session.sdo_exchange(node, SdoFrame::from(request), RESPONSE_TIMEOUT)?;
        let Some(frame) = reply else {
            return Err(transfer.timed_out(RESPONSE_TIMEOUT));
        };
        match transfer.on_response(&frame) {
            Progress::Next(r) => request = r,
            Progress::Done(data) => return Ok(data),
            Progress::Failed { error, abort } => {
                if let Some(abort) = abort {
                    // The server answers no abort: the wait times out at once
                    // on the built-in rig, and an interface's error is the
                    // one already reported.
                    let _ = session.sdo_exchange(node, SdoFrame::from(abort), Duration::ZERO);
                }
                return Err(error);
            }
        }
    }
}

/// Reads `index`:`subindex` of `node`.
pub fn upload(
    session: &mut Session,
    node: NodeId,
    index: u16,
    subindex: u8,
) -> Result<Vec<u8>, SdoError> {
    let (t, first) = Transfer::upload(node, index, subindex);
    run(session, t, first)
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
    let (t, first) = Transfer::download(node, index, subindex, data, segmented);
    run(session, t, first).map(|_| ())
}

/// Sub-blocks in a row that a block download repeats without the node
/// taking a single segment of them, before it gives up.
pub const MAX_SUB_BLOCK_RETRIES: u32 = 5;

/// The segments of the sub-block that starts at chunk `next`: at most
/// `blksize`, numbered from 1, the last chunk of all marked.
fn sub_block(chunks: &[&[u8]], next: usize, blksize: u8) -> Vec<SdoFrame> {
    let end = (next + usize::from(blksize)).min(chunks.len());
    chunks
        .get(next..end)
        .unwrap_or_default()
        .iter()
        .enumerate()
        .filter_map(|(i, chunk)| {
            let seqno = u8::try_from(i + 1).ok()?;
            let last = next + i + 1 == chunks.len();
            BlockSegment::new(seqno, last, chunk).map(|s| SdoFrame(s.to_bytes()))
        })
        .collect()
}

/// Writes `data` to the DOMAIN entry `index`:`subindex` of `node` by a
/// CiA 301 block download with CRC (a program image into 0x1F50:1).
/// `progress(sent, total)` is called with the bytes the node has
/// acknowledged after every sub-block, and at the end. A short
/// acknowledgement repeats the rest of the sub-block; a node that takes
/// nothing of [`MAX_SUB_BLOCK_RETRIES`] sub-blocks in a row, or answers
/// nothing within [`RESPONSE_TIMEOUT`] (the end: [`END_BLOCK_TIMEOUT`]),
/// ends the transfer with an abort.
pub fn block_download(
    session: &mut Session,
    node: NodeId,
    index: u16,
    subindex: u8,
    data: &[u8],
    mut progress: impl FnMut(usize, usize),
) -> Result<(), SdoError> {
    let total = data.len();
    let error_abort = |session: &mut Session, code: AbortCode| {
        let abort = SdoRequest::Abort {
            index,
            subindex,
            code,
        };
        // No response comes to an abort; an interface's error is the one
        // already being reported.
        let _ = session.sdo_exchange(node, SdoFrame::from(abort), Duration::ZERO);
    };
    let timeout = |session: &mut Session, waited: Duration| {
        error_abort(session, AbortCode::TIMEOUT);
        SdoError::Timeout {
            node,
            index,
            subindex,
            timeout_ms: waited.as_millis(),
        }
    };
    let unexpected = |session: &mut Session, code: AbortCode, what: String| {
        error_abort(session, code);
        SdoError::Protocol {
            node,
            index,
            subindex,
            response: what,
        }
    };
    let aborted = |code| SdoError::Abort {
        node,
        index,
        subindex,
        code,
    };
    // A response other than the one a step waits for: the node's abort,
    // or anything else, which the client ends the transfer for (with
    // `undecodable` for a frame that does not decode).
    let refused = |session: &mut Session,
                   response: Result<SdoResponse, SdoDecodeError>,
                   undecodable: AbortCode| match response {
        Ok(SdoResponse::Abort { code, .. }) => aborted(code),
        Ok(other) => unexpected(session, AbortCode::COMMAND_INVALID, format!("{other:?}")),
        Err(e) => unexpected(session, undecodable, e.to_string()),
    };
    let size = u32::try_from(total).map_err(|_| SdoError::Protocol {
        node,
        index,
        subindex,
        response: format!("{total} bytes do not fit a block download's 32-bit size"),
    })?;
    let initiate = SdoRequest::InitiateBlockDownload {
        index,
        subindex,
        crc: true,
        size: Some(size),
    };
    let reply = session.sdo_exchange(node, SdoFrame::from(initiate), RESPONSE_TIMEOUT)?;
    let Some(frame) = reply else {
        return Err(timeout(session, RESPONSE_TIMEOUT));
    };
    let mut blksize = match SdoResponse::from_bytes(&frame.0) {
        Ok(SdoResponse::InitiateBlockDownload {
            index: i,
            subindex: s,
            blksize,
            ..
        }) if (i, s) == (index, subindex) => blksize,
        other => return Err(refused(session, other, AbortCode::INVALID_BLOCK_SIZE)),
    };
    let chunks: Vec<&[u8]> = if data.is_empty() {
        vec![&[]]
    } else {
        data.chunks(SEGMENT_LEN).collect()
    };
    let mut next = 0;
    let mut fruitless = 0;
    while next < chunks.len() {
        let frames = sub_block(&chunks, next, blksize);
        let reply = session.sdo_send_burst(node, &frames, RESPONSE_TIMEOUT)?;
        let Some(frame) = reply else {
            return Err(timeout(session, RESPONSE_TIMEOUT));
        };
        match SdoResponse::from_bytes(&frame.0) {
            Ok(SdoResponse::BlockAck { ackseq, blksize: b })
                if usize::from(ackseq) <= frames.len() =>
            {
                if ackseq == 0 {
                    fruitless += 1;
                    if fruitless >= MAX_SUB_BLOCK_RETRIES {
                        return Err(unexpected(
                            session,
                            AbortCode::GENERAL,
                            format!("{fruitless} sub-blocks in a row acknowledged with none taken"),
                        ));
                    }
                } else {
                    fruitless = 0;
                }
                next += usize::from(ackseq);
                blksize = b;
                progress((next * SEGMENT_LEN).min(total), total);
            }
            Ok(SdoResponse::BlockAck { ackseq, .. }) => {
                return Err(unexpected(
                    session,
                    AbortCode::INVALID_SEQUENCE,
                    format!(
                        "acknowledgement of segment {ackseq} of a sub-block of {}",
                        frames.len()
                    ),
                ));
            }
            other => return Err(refused(session, other, AbortCode::COMMAND_INVALID)),
        }
    }
    let last_len = chunks.last().map_or(0, |c| c.len());
    let end = SdoRequest::EndBlockDownload {
        unused: (SEGMENT_LEN - last_len) as u8,
        crc: Crc16::of(data),
    };
    let reply = session.sdo_exchange(node, SdoFrame::from(end), END_BLOCK_TIMEOUT)?;
    let Some(frame) = reply else {
        return Err(timeout(session, END_BLOCK_TIMEOUT));
    };
    match SdoResponse::from_bytes(&frame.0) {
        Ok(SdoResponse::EndBlockDownload) => {
            progress(total, total);
            Ok(())
        }
        other => Err(refused(session, other, AbortCode::COMMAND_INVALID)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Link, Supervision};
    use pamrig_protocol::Message;
    use pamrig_sim::transport::TransportError;
    use socketcan::{CanAnyFrame, CanFrame};
    use std::collections::VecDeque;
    use std::time::Instant;

    /// Decides whether segment frame `count` (1-based, repeats counted),
    /// numbered `seqno` in its sub-block, is lost on the bus.
    type Loss = Box<dyn FnMut(usize, u8) -> bool + Send>;

    /// A scripted block download server on the far side of a link: sub-blocks
    /// of four segments, the CRC checked, segments lost as `lose` says.
    struct ScriptedServer {
        lose: Loss,
        rx: VecDeque<(f64, CanAnyFrame)>,
        in_block: bool,
        ackseq: u8,
        segments: usize,
        data: Vec<u8>,
        held: Option<[u8; 7]>,
        received: std::sync::Arc<std::sync::Mutex<Option<Vec<u8>>>>,
    }

    impl ScriptedServer {
        fn answer(&mut self, r: SdoResponse) {
            let node = NodeId::new(1).unwrap();
            let m = Message::SdoResponse(node, SdoFrame::from(r));
            if let Ok(e) = m.encode::<CanFrame>() {
                self.rx.push_back((0.0, CanAnyFrame::from(e.frame)));
            }
        }
    }

    impl Link for ScriptedServer {
        fn describe(&self) -> String {
            "scripted".to_owned()
        }
        fn iface(&self) -> &str {
            "scripted"
        }
        fn time_s(&self) -> f64 {
            0.0
        }
        fn send(&mut self, frame: &CanAnyFrame) -> Result<(), TransportError> {
            let Ok(Message::SdoRequest(_, f)) = Message::decode(frame) else {
                return Ok(());
            };
            if self.in_block && f.0[0] != 0x80 {
                self.segments += 1;
                let Ok(seg) = BlockSegment::from_bytes(&f.0) else {
                    return Ok(());
                };
                if (self.lose)(self.segments, seg.seqno) {
                    return Ok(());
                }
                let in_order = seg.seqno == self.ackseq + 1;
                if in_order {
                    self.ackseq = seg.seqno;
                    if seg.last {
                        self.held = Some(seg.bytes);
                    } else {
                        self.data.extend_from_slice(&seg.bytes);
                    }
                }
                if seg.seqno == 4 || seg.last {
                    let ackseq = self.ackseq;
                    self.answer(SdoResponse::BlockAck { ackseq, blksize: 4 });
                    self.ackseq = 0;
                    self.in_block = !(in_order && seg.last);
                }
                return Ok(());
            }
            match SdoRequest::from_bytes(&f.0) {
                Ok(SdoRequest::InitiateBlockDownload {
                    index, subindex, ..
                }) => {
                    self.in_block = true;
                    self.answer(SdoResponse::InitiateBlockDownload {
                        index,
                        subindex,
                        crc: true,
                        blksize: 4,
                    });
                }
                Ok(SdoRequest::EndBlockDownload { unused, crc }) => {
                    let held = self.held.unwrap_or_default();
                    self.data
                        .extend_from_slice(&held[..7 - usize::from(unused)]);
                    if crc == Crc16::of(&self.data) {
                        *self.received.lock().unwrap() = Some(self.data.clone());
                        self.answer(SdoResponse::EndBlockDownload);
                    } else {
                        self.answer(SdoResponse::Abort {
                            index: 0x1F50,
                            subindex: 1,
                            code: AbortCode::CRC,
                        });
                    }
                }
                _ => self.in_block = false,
            }
            Ok(())
        }
        fn settle(&mut self) -> Result<(), TransportError> {
            Ok(())
        }
        fn recv(
            &mut self,
            _deadline: Option<Instant>,
        ) -> Result<Option<(f64, CanAnyFrame)>, TransportError> {
            Ok(self.rx.pop_front())
        }
        fn sample_deadline(&self) -> Option<Instant> {
            None
        }
        fn pace(&mut self) -> Option<pamrig_timing::pacing::Release> {
            None
        }
    }

    type Received = std::sync::Arc<std::sync::Mutex<Option<Vec<u8>>>>;

    fn scripted(lose: Loss) -> (Session, Received) {
        let received = Received::default();
        let server = ScriptedServer {
            lose,
            rx: VecDeque::new(),
            in_block: false,
            ackseq: 0,
            segments: 0,
            data: Vec::new(),
            held: None,
            received: received.clone(),
        };
        (
            Session::new(Box::new(server), Supervision::default()),
            received,
        )
    }

    #[test]
    fn a_short_acknowledgement_makes_the_client_repeat_the_rest_of_the_sub_block() {
        // 60 bytes: 9 segments, sub-blocks of 4. The second segment is
        // lost: the first sub-block is acknowledged up to 1, the client
        // sends chunks 2-5 again as a new sub-block, then 6-9.
        let (mut s, received) = scripted(Box::new(|count, _| count == 2));
        let data: Vec<u8> = (0..60).collect();
        let mut calls = Vec::new();
        let node = NodeId::new(1).unwrap();
        block_download(&mut s, node, 0x1F50, 1, &data, |a, b| calls.push((a, b))).unwrap();
        assert_eq!(received.lock().unwrap().as_deref(), Some(&data[..]));
        assert_eq!(calls, vec![(7, 60), (35, 60), (60, 60), (60, 60)]);
        // Initiate, 12 segments, end.
        assert_eq!(s.stats().frames_tx, 14);
    }

    #[test]
    fn a_node_that_takes_nothing_of_sub_block_after_sub_block_is_given_up() {
        let (mut s, _) = scripted(Box::new(|_, seqno| seqno == 1));
        let node = NodeId::new(1).unwrap();
        let e = block_download(&mut s, node, 0x1F50, 1, &[0; 100], |_, _| {}).unwrap_err();
        assert_eq!(
            e.to_string(),
            "node 1, 1F50:1: unexpected SDO response 5 sub-blocks in a row acknowledged with none taken"
        );
        // Initiate, five sub-blocks of four, and the client's abort.
        assert_eq!(s.stats().frames_tx, 1 + 5 * 4 + 1);
    }

    #[test]
    fn sub_blocks_number_their_segments_from_one_and_mark_the_last_of_all() {
        let data: Vec<u8> = (0..30).collect();
        let chunks: Vec<&[u8]> = data.chunks(7).collect();
        let b = sub_block(&chunks, 0, 3);
        assert_eq!(b.len(), 3);
        assert_eq!(b[0].0, [0x01, 0, 1, 2, 3, 4, 5, 6]);
        assert_eq!(b[2].0[0], 0x03);
        // A repeat from the third chunk with room for all: the last of
        // the five chunks (two bytes) carries the flag.
        let b = sub_block(&chunks, 2, 127);
        assert_eq!(b.len(), 3);
        assert_eq!(b[0].0, [0x01, 14, 15, 16, 17, 18, 19, 20]);
        assert_eq!(b[2].0, [0x83, 28, 29, 0, 0, 0, 0, 0]);
    }
}
