//! The LSS master's services (CiA 305) over a [`Session`]: find every node
//! that waits without a node id, and give one of them an id (and a bit
//! rate) that it stores.
//!
//! [`scan`] runs fastscan again and again: each one finds the waiting node
//! of lowest LSS address and leaves it in the configuration state, where it
//! takes no part in the next scan; when a scan finds none, every node is
//! switched back to waiting. [`assign`] selects one node by its whole LSS
//! address (pamrig's vendor id, product code and revision with the serial),
//! configures the id (and bit rate), stores them, and switches the nodes
//! back to waiting: a node that had no id boots with the new one.

use std::time::Duration;

use pamrig_protocol::NodeId;
use pamrig_protocol::lss::{
    AddressPart, Inquire, LssAddress, LssRequest, LssResponse, fastscan, node_address,
    standard_bit_rate,
};

use crate::{Session, SessionError};

/// How long a master waits for a slave's answer on a bus, by default
/// (python-canopen waits 0.5 s). A fastscan waits this long for each bit
/// no slave answers; an answer later than this is taken for none and the
/// scan goes wrong, so it must cover the slowest node's answer. The
/// lockstep rig has answered before the wait starts.
pub const RESPONSE_TIMEOUT: Duration = Duration::from_millis(100);

/// No more nodes than pamrig's node ids are looked for.
const MAX_FOUND: usize = NodeId::MAX as usize;

/// Why an LSS service failed.
#[derive(Debug, thiserror::Error)]
pub enum LssError {
    /// The link failed.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// No node has this serial (none answered its selection).
    #[error(
        "no node answers to serial 0x{serial:08X} (LSS address {vendor:08X} {product:08X} \
         {revision:08X} {serial:08X}); `pamrig node lss scan` lists the nodes waiting for an id"
    )]
    NotFound {
        /// The serial asked for.
        serial: u32,
        /// The vendor id of the address tried.
        vendor: u32,
        /// Its product code.
        product: u32,
        /// Its revision.
        revision: u32,
    },
    /// The id is not one of pamrig's.
    #[error("node id {0} is out of range: pamrig's node ids are 1 to 16")]
    IdOutOfRange(u8),
    /// Another node already has this id.
    #[error("node id {0} is already on the bus (its heartbeat was heard): pick another")]
    IdInUse(u8),
    /// The bit rate is not in CiA 305's standard table or not one a node takes.
    #[error("{0} kbit/s is not a bit rate the nodes take (1000, 500, 250 or 125)")]
    BitRate(u32),
    /// The node refused a step, with CiA 305's error code.
    #[error("the node refused \"{step}\" with LSS error {code}{}", if *.specific != 0 { format!(" (specific {})", .specific) } else { String::new() })]
    Refused {
        /// The service.
        step: &'static str,
        /// The error code.
        code: u8,
        /// The manufacturer-specific code.
        specific: u8,
    },
    /// The node did not answer a step.
    #[error("the node did not answer \"{0}\"")]
    NoAnswer(&'static str),
}

/// Every node that waits for a node id, by LSS address, lowest first. They
/// are all waiting again when this returns.
pub fn scan(session: &mut Session, timeout: Duration) -> Result<Vec<LssAddress>, LssError> {
    let mut found = Vec::new();
    let mut scanned = || -> Result<(), SessionError> {
        while found.len() < MAX_FOUND {
            let address = fastscan(|r| {
                Ok::<bool, SessionError>(!session.lss_request(&r, timeout, true)?.is_empty())
            })?;
            match address {
                Some(a) => found.push(a),
                None => break,
            }
        }
        Ok(())
    };
    let result = scanned();
    // Back to waiting whatever happened, so no node stays selected.
    let back = to_waiting(session, timeout);
    result?;
    back?;
    Ok(found)
}

fn to_waiting(session: &mut Session, timeout: Duration) -> Result<(), SessionError> {
    session.lss_request(
        &LssRequest::SwitchStateGlobal {
            configuration: false,
        },
        timeout,
        false,
    )?;
    Ok(())
}

/// What [`assign`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Assigned {
    /// The node's LSS address.
    pub address: LssAddress,
    /// The id it had before (inquired), `None` if it had none.
    pub previous_id: Option<NodeId>,
    /// The bit rate stored, bit/s, if one was given.
    pub bit_rate_bps: Option<u32>,
}

/// Gives the node with `serial` the node id `id` and, with `bit_rate_kbps`,
/// a bit rate (taken at its next power-up), and has it store them. An id
/// the session has heard on the bus ([`Session::heard`]: listen first) is
/// refused. The nodes are switched back to waiting at the end: a node that
/// had no id boots with `id` then.
pub fn assign(
    session: &mut Session,
    serial: u32,
    id: u8,
    bit_rate_kbps: Option<u32>,
    timeout: Duration,
) -> Result<Assigned, LssError> {
    let node_id = NodeId::new(id).ok_or(LssError::IdOutOfRange(id))?;
    if session.heard().contains_key(&node_id.get()) {
        return Err(LssError::IdInUse(id));
    }
    let bit_rate = match bit_rate_kbps {
        Some(k) => {
            let index = k
                .checked_mul(1000)
                .and_then(pamrig_protocol::lss::standard_index)
                .filter(|i| NODE_BIT_RATES.contains(i))
                .ok_or(LssError::BitRate(k))?;
            Some(index)
        }
        None => None,
    };
    let address = node_address(serial);
    let result = configure(session, address, node_id, bit_rate, timeout);
    let back = to_waiting(session, timeout);
    let previous_id = result?;
    back?;
    Ok(Assigned {
        address,
        previous_id,
        bit_rate_bps: bit_rate.and_then(standard_bit_rate),
    })
}

/// The standard-table indexes a pamrig node takes (1 M, 500 k, 250 k,
/// 125 k: its firmware's `lss::BIT_RATE_INDEXES`); the node refuses others
/// itself, this says so in words first.
const NODE_BIT_RATES: [u8; 4] = [0, 2, 3, 4];

/// Selects the node of `address` and configures it; the id it had.
fn configure(
    session: &mut Session,
    address: LssAddress,
    id: NodeId,
    bit_rate: Option<u8>,
    timeout: Duration,
) -> Result<Option<NodeId>, LssError> {
    let mut answer = Vec::new();
    for part in AddressPart::ALL {
        let r = LssRequest::SwitchStateSelective {
            part,
            value: address.part(part),
        };
        answer = session.lss_request(&r, timeout, false)?;
    }
    if !answer.contains(&LssResponse::SwitchStateSelective) {
        return Err(LssError::NotFound {
            serial: address.part(AddressPart::Serial),
            vendor: address.part(AddressPart::VendorId),
            product: address.part(AddressPart::ProductCode),
            revision: address.part(AddressPart::Revision),
        });
    }
    let previous = match ask(session, LssRequest::Inquire(Inquire::NodeId), timeout)? {
        Some(LssResponse::Inquired { value, .. }) => u8::try_from(value).ok().and_then(NodeId::new),
        _ => None,
    };
    let r = ask(
        session,
        LssRequest::ConfigureNodeId { node_id: id.get() },
        timeout,
    )?;
    confirmed("configure node id", r, |r| match r {
        LssResponse::ConfigureNodeId { error, specific } => Some((error, specific)),
        _ => None,
    })?;
    if let Some(index) = bit_rate {
        let r = ask(
            session,
            LssRequest::ConfigureBitTiming { table: 0, index },
            timeout,
        )?;
        confirmed("configure bit timing", r, |r| match r {
            LssResponse::ConfigureBitTiming { error, specific } => Some((error, specific)),
            _ => None,
        })?;
    }
    let r = ask(session, LssRequest::StoreConfiguration, timeout)?;
    confirmed("store configuration", r, |r| match r {
        LssResponse::StoreConfiguration { error, specific } => Some((error, specific)),
        _ => None,
    })?;
    Ok(previous)
}

/// The outcome of a configuration step from its answer; `codes` takes the
/// (error, specific) pair out of the answer this step expects.
fn confirmed(
    step: &'static str,
    answer: Option<LssResponse>,
    codes: impl Fn(LssResponse) -> Option<(u8, u8)>,
) -> Result<(), LssError> {
    match answer.and_then(codes) {
        Some((0, _)) => Ok(()),
        Some((code, specific)) => Err(LssError::Refused {
            step,
            code,
            specific,
        }),
        None => Err(LssError::NoAnswer(step)),
    }
}

/// One request to the selected node; its first answer.
fn ask(
    session: &mut Session,
    request: LssRequest,
    timeout: Duration,
) -> Result<Option<LssResponse>, SessionError> {
    Ok(session
        .lss_request(&request, timeout, true)?
        .into_iter()
        .next())
}
