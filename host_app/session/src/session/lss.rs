//! The session as LSS master (CiA 305): one request on 0x7E5, the slaves'
//! responses on 0x7E4. The searches and the assignment built on it are in
//! [`crate::lss_client`].

use std::time::{Duration, Instant};

use pamrig_protocol::embedded_can::{Frame as _, Id, StandardId};
use pamrig_protocol::lss::{LSS_MASTER_ID, LSS_SLAVE_ID, LssRequest, LssResponse};
use socketcan::{CanAnyFrame, CanFrame};

use super::{Direction, Session, SessionError};

fn is_lss_response(frame: &CanAnyFrame) -> bool {
    !matches!(frame, CanAnyFrame::Error(_))
        && matches!(frame.id(), Id::Standard(s) if s.as_raw() == LSS_SLAVE_ID)
}

impl Session {
    /// Sends one LSS request and collects the slaves' responses that come
    /// within `timeout` (wall clock; the lockstep rig has answered once the
    /// request has settled). With `first_only`, returns soon after the
    /// first one (a fastscan step only asks whether any slave answered):
    /// the other slaves' copies of it are waited for a fifth of `timeout`
    /// more, so that they are not taken for answers to the next request.
    /// A response
    /// that does not decode is counted as rejected. Every other frame is
    /// handled as in a cycle.
    pub fn lss_request(
        &mut self,
        request: &LssRequest,
        timeout: Duration,
        first_only: bool,
    ) -> Result<Vec<LssResponse>, SessionError> {
        let Some(id) = StandardId::new(LSS_MASTER_ID) else {
            return Ok(Vec::new());
        };
        let Some(frame) = CanFrame::new(id, &request.encode()) else {
            return Ok(Vec::new());
        };
        let frame = CanAnyFrame::from(frame);
        let mut fresh = [false; 3];
        // Answers to an earlier request still waiting (the other slaves'
        // copies of a fastscan answer) are not this request's.
        while let Some((t, old)) = self.link.recv(None)? {
            if is_lss_response(&old) {
                self.tap_rx(t, &old);
            } else {
                self.handle(t, &old, &mut fresh);
            }
        }
        self.link.send(&frame)?;
        self.stats.frames_tx += 1;
        if let Some(tap) = &mut self.tap {
            tap(Direction::Tx, self.link.time_s(), &frame);
        }
        self.link.settle()?;
        let mut deadline = Instant::now() + timeout;
        let mut responses = Vec::new();
        while let Some((t, frame)) = self.link.recv(Some(deadline))? {
            if !is_lss_response(&frame) {
                self.handle(t, &frame, &mut fresh);
                continue;
            }
            self.tap_rx(t, &frame);
            match LssResponse::decode(frame.data()) {
                Ok(r) => responses.push(r),
                Err(_) => self.stats.rejected_frames += 1,
            }
            if first_only && responses.len() == 1 {
                deadline = deadline.min(Instant::now() + timeout / 5);
            }
        }
        Ok(responses)
    }

    /// Counts a received frame the session takes itself and shows it to the tap.
    fn tap_rx(&mut self, t: f64, frame: &CanAnyFrame) {
        self.stats.frames_rx += 1;
        if let Some(tap) = &mut self.tap {
            tap(Direction::Rx, t, frame);
        }
    }
}
