//! Layer setting services (CiA 305): node ids and bit rates set over the bus.
//!
//! A node with no configured node id (jumpers open, or a factory state)
//! waits as an LSS slave. The master finds it by its LSS address, the four
//! identity values of 0x1018 (vendor id, product code, revision, serial),
//! then gives it a node id and a bit rate and has it store them.
//!
//! Every LSS frame has 8 bytes: a command specifier, then its data; the
//! master sends on [`LSS_MASTER_ID`] (0x7E5), the slaves answer on
//! [`LSS_SLAVE_ID`] (0x7E4). Several slaves may answer one request at the
//! same instant with the same frame (fastscan's "identify slave"): on the
//! wire they merge into one, so the master learns only that at least one
//! slave answered. [`fastscan`] is the master's search built on that.
//!
//! Decoding checks the command specifier and the fields it defines and
//! never panics; the bytes a command leaves unused are ignored, as CiA 305
//! reserves them.

use crate::signal::{Signal, SignalValue, raw_field};

/// Identifier of the master's requests.
pub const LSS_MASTER_ID: u16 = 0x7E5;
/// Identifier of the slaves' responses.
pub const LSS_SLAVE_ID: u16 = 0x7E4;
/// The DBC's name of the master's requests.
pub const LSS_MASTER_NAME: &str = "LSS_MASTER";
/// The DBC's name of the slaves' responses.
pub const LSS_SLAVE_NAME: &str = "LSS_SLAVE";

/// The DBC's view of an LSS frame, either direction: the command specifier,
/// then bytes 1–4 as one little-endian value (an address part, an inquired
/// value, fastscan's id number; a node id, a table and index, a delay or an
/// error code in its low bytes) and bytes 5–7 under fastscan's names (zero
/// or reserved for the other commands).
pub const LSS_SIGNALS: [Signal; 5] = [
    raw_field("cs", 0, 8),
    raw_field("value", 8, 32),
    raw_field("bit_checked", 40, 8),
    raw_field("lss_sub", 48, 8),
    raw_field("lss_next", 56, 8),
];

/// The raw values of [`LSS_SIGNALS`] in an LSS frame's data, whatever its
/// command specifier; `None` unless the frame has 8 bytes.
pub fn signal_values(data: &[u8]) -> Option<[SignalValue; 5]> {
    let word = u64::from_le_bytes(*data.first_chunk::<8>().filter(|_| data.len() == 8)?);
    let signals: &'static [Signal; 5] = &LSS_SIGNALS;
    Some(core::array::from_fn(|i| SignalValue {
        signal: &signals[i],
        raw: signals[i].extract(word),
    }))
}

/// The node id of a slave that has none ("unconfigured").
pub const UNCONFIGURED: u8 = 0xFF;

/// The four parts of an LSS address, in the order fastscan takes them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum AddressPart {
    /// 0x1018:1.
    VendorId = 0,
    /// 0x1018:2.
    ProductCode = 1,
    /// 0x1018:3.
    Revision = 2,
    /// 0x1018:4.
    Serial = 3,
}

impl AddressPart {
    /// Every part, in order.
    pub const ALL: [AddressPart; 4] = [
        AddressPart::VendorId,
        AddressPart::ProductCode,
        AddressPart::Revision,
        AddressPart::Serial,
    ];

    /// The part of index `i` (0..=3).
    pub const fn from_index(i: u8) -> Option<AddressPart> {
        match i {
            0 => Some(AddressPart::VendorId),
            1 => Some(AddressPart::ProductCode),
            2 => Some(AddressPart::Revision),
            3 => Some(AddressPart::Serial),
            _ => None,
        }
    }

    /// Its name, as the identity object names it.
    pub const fn name(self) -> &'static str {
        match self {
            AddressPart::VendorId => "vendor id",
            AddressPart::ProductCode => "product code",
            AddressPart::Revision => "revision",
            AddressPart::Serial => "serial",
        }
    }
}

/// An LSS address: the 128 bits that tell one slave from every other.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LssAddress(pub [u32; 4]);

impl LssAddress {
    /// An address from its four parts.
    pub const fn new(vendor_id: u32, product_code: u32, revision: u32, serial: u32) -> Self {
        Self([vendor_id, product_code, revision, serial])
    }

    /// One part.
    pub const fn part(&self, part: AddressPart) -> u32 {
        self.0[part as usize]
    }
}

/// The LSS address of a pamrig node with `serial`: the identity object's
/// vendor id, product code and revision (the protocol version), then the
/// serial (0x1018:1..=4).
pub const fn node_address(serial: u32) -> LssAddress {
    LssAddress::new(
        crate::od::VENDOR_ID,
        crate::od::PRODUCT_CODE,
        crate::heartbeat::PROTOCOL_VERSION as u32,
        serial,
    )
}

/// The standard-table index of a bit rate in bit/s, if it has one.
pub fn standard_index(bit_rate_bps: u32) -> Option<u8> {
    STANDARD_BIT_RATES
        .iter()
        .find(|(_, bps)| *bps == bit_rate_bps)
        .map(|(i, _)| *i)
}

/// The bit rates of CiA 305's standard table (table selector 0), by index.
pub const STANDARD_BIT_RATES: [(u8, u32); 8] = [
    (0, 1_000_000),
    (1, 800_000),
    (2, 500_000),
    (3, 250_000),
    (4, 125_000),
    (6, 50_000),
    (7, 20_000),
    (8, 10_000),
];

/// The bit rate of a standard-table index, bit/s.
pub fn standard_bit_rate(index: u8) -> Option<u32> {
    STANDARD_BIT_RATES
        .iter()
        .find(|(i, _)| *i == index)
        .map(|(_, rate)| *rate)
}

/// What an "inquire" asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Inquire {
    /// One part of the address.
    Address(AddressPart),
    /// The active node id.
    NodeId,
}

/// The "identify remote slave" fields: a slave answers if its address lies
/// in the range the six requests give.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IdentifyField {
    /// Vendor id, equal.
    VendorId,
    /// Product code, equal.
    ProductCode,
    /// Revision, at least.
    RevisionLow,
    /// Revision, at most.
    RevisionHigh,
    /// Serial, at least.
    SerialLow,
    /// Serial, at most (the request that makes a slave answer).
    SerialHigh,
}

/// A request of the LSS master.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LssRequest {
    /// Every slave to the configuration state (`true`) or back to waiting.
    SwitchStateGlobal {
        /// Configuration state, else waiting.
        configuration: bool,
    },
    /// One step of selecting one slave by its whole address: the four parts
    /// in order, the serial last.
    SwitchStateSelective {
        /// The part.
        part: AddressPart,
        /// Its value.
        value: u32,
    },
    /// The node id the slave takes (1..=127, or [`UNCONFIGURED`]).
    ConfigureNodeId {
        /// The node id.
        node_id: u8,
    },
    /// The bit rate the slave takes at the next "activate bit timing".
    ConfigureBitTiming {
        /// Table selector (0: CiA 305's standard table).
        table: u8,
        /// Index in the table.
        index: u8,
    },
    /// Every slave switches to its configured bit rate after the delay
    /// (twice: before and after the switch, nothing may be sent).
    ActivateBitTiming {
        /// Switch delay, ms.
        delay_ms: u16,
    },
    /// The slave stores its configured node id and bit rate.
    StoreConfiguration,
    /// One value of the slave in the configuration state.
    Inquire(Inquire),
    /// One step of "identify remote slave".
    IdentifyRemoteSlave {
        /// The field.
        field: IdentifyField,
        /// Its value.
        value: u32,
    },
    /// Every slave with no node id answers.
    IdentifyNonConfigured,
    /// One step of fastscan.
    FastScan {
        /// The bits of the scanned part found so far.
        id_number: u32,
        /// The lowest bit compared (0..=31), or 0x80 to start a scan.
        bit_checked: u8,
        /// The part compared.
        sub: AddressPart,
        /// The part compared next once this one is complete.
        next: AddressPart,
    },
}

/// A response of an LSS slave.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LssResponse {
    /// The slave selected by its whole address is in the configuration state.
    SwitchStateSelective,
    /// The outcome of "configure node id": 0 success, 1 node id out of range,
    /// 0xFF implementation specific (then `specific`).
    ConfigureNodeId {
        /// Error code.
        error: u8,
        /// Implementation-specific error.
        specific: u8,
    },
    /// The outcome of "configure bit timing": 0 success, 1 not supported.
    ConfigureBitTiming {
        /// Error code.
        error: u8,
        /// Implementation-specific error.
        specific: u8,
    },
    /// The outcome of "store configuration": 0 success, 1 not supported,
    /// 2 storage access error.
    StoreConfiguration {
        /// Error code.
        error: u8,
        /// Implementation-specific error.
        specific: u8,
    },
    /// An inquired address part or node id.
    Inquired {
        /// What was inquired.
        what: Inquire,
        /// Its value (a node id fits in a byte).
        value: u32,
    },
    /// "Identify slave": the answer to fastscan and to "identify remote slave".
    IdentifySlave,
    /// "Identify non-configured slave".
    IdentifyNonConfigured,
}

/// Why 8 bytes are not an LSS frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LssError {
    /// Not 8 bytes.
    #[error("an LSS frame has 8 bytes, got {0}")]
    Length(usize),
    /// A command specifier this direction does not use.
    #[error("unknown LSS command specifier 0x{0:02X}")]
    Command(u8),
    /// A field outside its values.
    #[error("LSS command 0x{cs:02X}: {field} is {value}, outside its values")]
    Field {
        /// The command specifier.
        cs: u8,
        /// The field.
        field: &'static str,
        /// Its value.
        value: u8,
    },
}

mod cs {
    pub(super) const SWITCH_GLOBAL: u8 = 0x04;
    pub(super) const CONFIGURE_NODE_ID: u8 = 0x11;
    pub(super) const CONFIGURE_BIT_TIMING: u8 = 0x13;
    pub(super) const ACTIVATE_BIT_TIMING: u8 = 0x15;
    pub(super) const STORE: u8 = 0x17;
    pub(super) const SWITCH_SELECTIVE: u8 = 0x40; // ..=0x43
    pub(super) const SWITCH_SELECTIVE_RESPONSE: u8 = 0x44;
    pub(super) const IDENTIFY_REMOTE: u8 = 0x46; // ..=0x4B
    pub(super) const IDENTIFY_NON_CONFIGURED_REMOTE: u8 = 0x4C;
    pub(super) const IDENTIFY_SLAVE: u8 = 0x4F;
    pub(super) const IDENTIFY_NON_CONFIGURED_SLAVE: u8 = 0x50;
    pub(super) const FAST_SCAN: u8 = 0x51;
    pub(super) const INQUIRE: u8 = 0x5A; // ..=0x5D, then NODE_ID
    pub(super) const INQUIRE_NODE_ID: u8 = 0x5E;
}

const IDENTIFY_FIELDS: [IdentifyField; 6] = [
    IdentifyField::VendorId,
    IdentifyField::ProductCode,
    IdentifyField::RevisionLow,
    IdentifyField::RevisionHigh,
    IdentifyField::SerialLow,
    IdentifyField::SerialHigh,
];

fn frame(cs: u8, rest: &[u8]) -> [u8; 8] {
    let mut b = [0u8; 8];
    b[0] = cs;
    for (dst, src) in b[1..].iter_mut().zip(rest) {
        *dst = *src;
    }
    b
}

fn u32_at(b: &[u8; 8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn eight(data: &[u8]) -> Result<&[u8; 8], LssError> {
    data.try_into().map_err(|_| LssError::Length(data.len()))
}

fn part(cs: u8, field: &'static str, value: u8) -> Result<AddressPart, LssError> {
    AddressPart::from_index(value).ok_or(LssError::Field { cs, field, value })
}

fn inquired(i: u8) -> Inquire {
    match AddressPart::from_index(i) {
        Some(p) => Inquire::Address(p),
        None => Inquire::NodeId,
    }
}

impl LssRequest {
    /// The frame's 8 bytes.
    pub fn encode(&self) -> [u8; 8] {
        match *self {
            LssRequest::SwitchStateGlobal { configuration } => {
                frame(cs::SWITCH_GLOBAL, &[u8::from(configuration)])
            }
            LssRequest::SwitchStateSelective { part, value } => {
                frame(cs::SWITCH_SELECTIVE + part as u8, &value.to_le_bytes())
            }
            LssRequest::ConfigureNodeId { node_id } => frame(cs::CONFIGURE_NODE_ID, &[node_id]),
            LssRequest::ConfigureBitTiming { table, index } => {
                frame(cs::CONFIGURE_BIT_TIMING, &[table, index])
            }
            LssRequest::ActivateBitTiming { delay_ms } => {
                frame(cs::ACTIVATE_BIT_TIMING, &delay_ms.to_le_bytes())
            }
            LssRequest::StoreConfiguration => frame(cs::STORE, &[]),
            LssRequest::Inquire(Inquire::Address(p)) => frame(cs::INQUIRE + p as u8, &[]),
            LssRequest::Inquire(Inquire::NodeId) => frame(cs::INQUIRE_NODE_ID, &[]),
            LssRequest::IdentifyRemoteSlave { field, value } => {
                let i = IDENTIFY_FIELDS
                    .iter()
                    .position(|f| *f == field)
                    .unwrap_or(0) as u8;
                frame(cs::IDENTIFY_REMOTE + i, &value.to_le_bytes())
            }
            LssRequest::IdentifyNonConfigured => frame(cs::IDENTIFY_NON_CONFIGURED_REMOTE, &[]),
            LssRequest::FastScan {
                id_number,
                bit_checked,
                sub,
                next,
            } => {
                let id = id_number.to_le_bytes();
                frame(
                    cs::FAST_SCAN,
                    &[
                        id[0],
                        id[1],
                        id[2],
                        id[3],
                        bit_checked,
                        sub as u8,
                        next as u8,
                    ],
                )
            }
        }
    }

    /// The request in a frame's data.
    pub fn decode(data: &[u8]) -> Result<Self, LssError> {
        let b = eight(data)?;
        let c = b[0];
        Ok(match c {
            cs::SWITCH_GLOBAL => match b[1] {
                0 | 1 => LssRequest::SwitchStateGlobal {
                    configuration: b[1] == 1,
                },
                v => {
                    return Err(LssError::Field {
                        cs: c,
                        field: "mode",
                        value: v,
                    });
                }
            },
            0x40..=0x43 => LssRequest::SwitchStateSelective {
                part: part(c, "part", c - cs::SWITCH_SELECTIVE)?,
                value: u32_at(b, 1),
            },
            cs::CONFIGURE_NODE_ID => LssRequest::ConfigureNodeId { node_id: b[1] },
            cs::CONFIGURE_BIT_TIMING => LssRequest::ConfigureBitTiming {
                table: b[1],
                index: b[2],
            },
            cs::ACTIVATE_BIT_TIMING => LssRequest::ActivateBitTiming {
                delay_ms: u16::from_le_bytes([b[1], b[2]]),
            },
            cs::STORE => LssRequest::StoreConfiguration,
            0x5A..=0x5E => LssRequest::Inquire(inquired(c - cs::INQUIRE)),
            0x46..=0x4B => LssRequest::IdentifyRemoteSlave {
                field: IDENTIFY_FIELDS[usize::from(c - cs::IDENTIFY_REMOTE)],
                value: u32_at(b, 1),
            },
            cs::IDENTIFY_NON_CONFIGURED_REMOTE => LssRequest::IdentifyNonConfigured,
            cs::FAST_SCAN => {
                let bit_checked = b[5];
                if bit_checked > 31 && bit_checked != 0x80 {
                    return Err(LssError::Field {
                        cs: c,
                        field: "bit checked",
                        value: bit_checked,
                    });
                }
                LssRequest::FastScan {
                    id_number: u32_at(b, 1),
                    bit_checked,
                    sub: part(c, "LSS sub", b[6])?,
                    next: part(c, "LSS next", b[7])?,
                }
            }
            other => return Err(LssError::Command(other)),
        })
    }
}

impl LssResponse {
    /// The frame's 8 bytes.
    pub fn encode(&self) -> [u8; 8] {
        match *self {
            LssResponse::SwitchStateSelective => frame(cs::SWITCH_SELECTIVE_RESPONSE, &[]),
            LssResponse::ConfigureNodeId { error, specific } => {
                frame(cs::CONFIGURE_NODE_ID, &[error, specific])
            }
            LssResponse::ConfigureBitTiming { error, specific } => {
                frame(cs::CONFIGURE_BIT_TIMING, &[error, specific])
            }
            LssResponse::StoreConfiguration { error, specific } => {
                frame(cs::STORE, &[error, specific])
            }
            LssResponse::Inquired {
                what: Inquire::Address(p),
                value,
            } => frame(cs::INQUIRE + p as u8, &value.to_le_bytes()),
            LssResponse::Inquired {
                what: Inquire::NodeId,
                value,
            } => frame(cs::INQUIRE_NODE_ID, &[value as u8]),
            LssResponse::IdentifySlave => frame(cs::IDENTIFY_SLAVE, &[]),
            LssResponse::IdentifyNonConfigured => frame(cs::IDENTIFY_NON_CONFIGURED_SLAVE, &[]),
        }
    }

    /// The response in a frame's data.
    pub fn decode(data: &[u8]) -> Result<Self, LssError> {
        let b = eight(data)?;
        Ok(match b[0] {
            cs::SWITCH_SELECTIVE_RESPONSE => LssResponse::SwitchStateSelective,
            cs::CONFIGURE_NODE_ID => LssResponse::ConfigureNodeId {
                error: b[1],
                specific: b[2],
            },
            cs::CONFIGURE_BIT_TIMING => LssResponse::ConfigureBitTiming {
                error: b[1],
                specific: b[2],
            },
            cs::STORE => LssResponse::StoreConfiguration {
                error: b[1],
                specific: b[2],
            },
            c @ 0x5A..=0x5D => LssResponse::Inquired {
                what: inquired(c - cs::INQUIRE),
                value: u32_at(b, 1),
            },
            cs::INQUIRE_NODE_ID => LssResponse::Inquired {
                what: Inquire::NodeId,
                value: u32::from(b[1]),
            },
            cs::IDENTIFY_SLAVE => LssResponse::IdentifySlave,
            cs::IDENTIFY_NON_CONFIGURED_SLAVE => LssResponse::IdentifyNonConfigured,
            other => return Err(LssError::Command(other)),
        })
    }
}

/// Fastscan, the master's side: finds the LSS address of one slave that has
/// no node id and is waiting, and leaves that slave (alone) in the
/// configuration state. `ask` sends one request and tells whether any
/// slave answered "identify slave" within the master's timeout; its error
/// ends the scan. `Ok(None)`: no slave answered the scan's start.
///
/// Bit by bit from the most significant, each of the four parts in turn:
/// a bit is 0 if some slave still in the scan answers with it 0, else 1, so
/// among several slaves the scan finds the one whose address is lowest.
/// 4 × 33 + 1 = 133 requests.
pub fn fastscan<E>(
    mut ask: impl FnMut(LssRequest) -> Result<bool, E>,
) -> Result<Option<LssAddress>, E> {
    let start = LssRequest::FastScan {
        id_number: 0,
        bit_checked: 0x80,
        sub: AddressPart::VendorId,
        next: AddressPart::VendorId,
    };
    if !ask(start)? {
        return Ok(None);
    }
    let mut found = [0u32; 4];
    for part in AddressPart::ALL {
        let i = part as usize;
        for bit in (0..32u8).rev() {
            let answered = ask(LssRequest::FastScan {
                id_number: found[i],
                bit_checked: bit,
                sub: part,
                next: part,
            })?;
            if !answered {
                found[i] |= 1 << bit;
            }
        }
        // The part confirmed whole: the slave moves on to the next part
        // (after the serial, to the configuration state).
        let next = AddressPart::from_index((part as u8 + 1) % 4).unwrap_or(AddressPart::VendorId);
        if !ask(LssRequest::FastScan {
            id_number: found[i],
            bit_checked: 0,
            sub: part,
            next,
        })? {
            // The slave left the scan (a reset, a second master): nothing found.
            return Ok(None);
        }
    }
    Ok(Some(LssAddress(found)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dbc_signals_read_a_fastscan_and_an_answer() {
        let scan = LssRequest::FastScan {
            id_number: 0x1234_5678,
            bit_checked: 31,
            sub: AddressPart::Serial,
            next: AddressPart::VendorId,
        }
        .encode();
        let raw = signal_values(&scan).map(|v| v.map(|s| s.raw));
        assert_eq!(raw, Some([0x51, 0x1234_5678, 31, 3, 0]));
        let answer = LssResponse::Inquired {
            what: Inquire::Address(AddressPart::Serial),
            value: 0xDEAD_BEEF,
        }
        .encode();
        let raw = signal_values(&answer).map(|v| v.map(|s| s.raw));
        assert_eq!(raw, Some([0x5D, 0xDEAD_BEEF, 0, 0, 0]));
        assert!(signal_values(&answer[..7]).is_none());
        assert!(signal_values(&[0; 9]).is_none());
    }

    #[test]
    fn frames_have_the_layout_of_cia_305() {
        assert_eq!(
            LssRequest::SwitchStateGlobal {
                configuration: true
            }
            .encode(),
            [0x04, 1, 0, 0, 0, 0, 0, 0]
        );
        assert_eq!(
            LssRequest::SwitchStateSelective {
                part: AddressPart::Serial,
                value: 0x1234_5678
            }
            .encode(),
            [0x43, 0x78, 0x56, 0x34, 0x12, 0, 0, 0]
        );
        assert_eq!(
            LssRequest::FastScan {
                id_number: 0xAABB_CCDD,
                bit_checked: 31,
                sub: AddressPart::Revision,
                next: AddressPart::Serial
            }
            .encode(),
            [0x51, 0xDD, 0xCC, 0xBB, 0xAA, 31, 2, 3]
        );
        assert_eq!(
            LssRequest::ConfigureBitTiming { table: 0, index: 3 }.encode(),
            [0x13, 0, 3, 0, 0, 0, 0, 0]
        );
        assert_eq!(
            LssRequest::ActivateBitTiming { delay_ms: 0x0102 }.encode(),
            [0x15, 0x02, 0x01, 0, 0, 0, 0, 0]
        );
        assert_eq!(
            LssResponse::Inquired {
                what: Inquire::Address(AddressPart::ProductCode),
                value: 7
            }
            .encode(),
            [0x5B, 7, 0, 0, 0, 0, 0, 0]
        );
        assert_eq!(
            LssResponse::Inquired {
                what: Inquire::NodeId,
                value: 5
            }
            .encode(),
            [0x5E, 5, 0, 0, 0, 0, 0, 0]
        );
        assert_eq!(
            LssResponse::IdentifySlave.encode(),
            [0x4F, 0, 0, 0, 0, 0, 0, 0]
        );
    }

    #[test]
    fn every_request_and_response_decodes_to_itself() {
        let requests = [
            LssRequest::SwitchStateGlobal {
                configuration: false,
            },
            LssRequest::SwitchStateSelective {
                part: AddressPart::VendorId,
                value: 9,
            },
            LssRequest::ConfigureNodeId { node_id: 3 },
            LssRequest::ConfigureBitTiming { table: 0, index: 0 },
            LssRequest::ActivateBitTiming { delay_ms: 100 },
            LssRequest::StoreConfiguration,
            LssRequest::Inquire(Inquire::Address(AddressPart::Serial)),
            LssRequest::Inquire(Inquire::NodeId),
            LssRequest::IdentifyRemoteSlave {
                field: IdentifyField::SerialHigh,
                value: u32::MAX,
            },
            LssRequest::IdentifyNonConfigured,
            LssRequest::FastScan {
                id_number: 1,
                bit_checked: 0x80,
                sub: AddressPart::VendorId,
                next: AddressPart::VendorId,
            },
        ];
        for r in requests {
            assert_eq!(LssRequest::decode(&r.encode()), Ok(r), "{r:?}");
        }
        let responses = [
            LssResponse::SwitchStateSelective,
            LssResponse::ConfigureNodeId {
                error: 1,
                specific: 0,
            },
            LssResponse::ConfigureBitTiming {
                error: 0,
                specific: 0,
            },
            LssResponse::StoreConfiguration {
                error: 2,
                specific: 0,
            },
            LssResponse::Inquired {
                what: Inquire::Address(AddressPart::Revision),
                value: 0xDEAD_BEEF,
            },
            LssResponse::Inquired {
                what: Inquire::NodeId,
                value: 0xFF,
            },
            LssResponse::IdentifySlave,
            LssResponse::IdentifyNonConfigured,
        ];
        for r in responses {
            assert_eq!(LssResponse::decode(&r.encode()), Ok(r), "{r:?}");
        }
    }

    #[test]
    fn malformed_frames_are_refused_in_words() {
        assert_eq!(LssRequest::decode(&[0x04; 7]), Err(LssError::Length(7)));
        assert_eq!(
            LssRequest::decode(&[0x99, 0, 0, 0, 0, 0, 0, 0]),
            Err(LssError::Command(0x99))
        );
        assert_eq!(
            LssRequest::decode(&[0x04, 2, 0, 0, 0, 0, 0, 0]),
            Err(LssError::Field {
                cs: 0x04,
                field: "mode",
                value: 2
            })
        );
        assert!(matches!(
            LssRequest::decode(&[0x51, 0, 0, 0, 0, 32, 0, 0]),
            Err(LssError::Field {
                field: "bit checked",
                ..
            })
        ));
        assert!(matches!(
            LssRequest::decode(&[0x51, 0, 0, 0, 0, 3, 4, 0]),
            Err(LssError::Field {
                field: "LSS sub",
                ..
            })
        ));
        // A slave's response is not a request, and the other way round.
        assert_eq!(
            LssRequest::decode(&LssResponse::IdentifySlave.encode()),
            Err(LssError::Command(0x4F))
        );
        assert_eq!(
            LssResponse::decode(&LssRequest::IdentifyNonConfigured.encode()),
            Err(LssError::Command(0x4C))
        );
        // Every first byte with every length: an answer, never a panic.
        for cs in 0..=255u8 {
            for len in 0..=8usize {
                let data = [cs, 0x80, 0xFF, 0xFF, 0xFF, 0x80, 3, 3];
                let _ = LssRequest::decode(&data[..len]);
                let _ = LssResponse::decode(&data[..len]);
            }
        }
    }

    #[test]
    fn the_standard_bit_rate_table() {
        assert_eq!(standard_bit_rate(0), Some(1_000_000));
        assert_eq!(standard_bit_rate(3), Some(250_000));
        assert_eq!(standard_bit_rate(5), None);
        assert_eq!(standard_bit_rate(9), None);
    }

    /// A slave as far as fastscan goes, answering when its part matches.
    fn answers(address: &LssAddress, pos: &mut AddressPart, r: LssRequest) -> bool {
        let LssRequest::FastScan {
            id_number,
            bit_checked,
            sub,
            next,
        } = r
        else {
            return false;
        };
        if bit_checked == 0x80 {
            *pos = AddressPart::VendorId;
            return true;
        }
        if sub != *pos {
            return false;
        }
        let mask = u32::MAX << bit_checked;
        let matches = (address.part(sub) ^ id_number) & mask == 0;
        if matches && bit_checked == 0 {
            *pos = next;
        }
        matches
    }

    #[test]
    fn fastscan_finds_the_lowest_of_several_addresses() {
        let slaves = [
            LssAddress::new(0, 1, 2, 0x9E37_79B9),
            LssAddress::new(0, 1, 2, 0x0000_0007),
            LssAddress::new(0, 1, 2, 0x8000_0000),
        ];
        let mut pos = [AddressPart::VendorId; 3];
        let mut asked = 0;
        let found = fastscan::<()>(|r| {
            asked += 1;
            let mut any = false;
            for (s, p) in slaves.iter().zip(pos.iter_mut()) {
                any |= answers(s, p, r);
            }
            Ok(any)
        });
        assert_eq!(found, Ok(Some(LssAddress::new(0, 1, 2, 7))));
        assert_eq!(asked, 133);
        // No slave: the start goes unanswered.
        assert_eq!(fastscan::<()>(|_| Ok(false)), Ok(None));
    }
}
