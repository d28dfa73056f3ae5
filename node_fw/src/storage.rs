//! Persistence of the node's settings: two pages of non-volatile memory
//! (a flash page each on the board, a file in a simulated rig), each a
//! complete copy with a format version, a sequence number and a CRC.
//!
//! A save writes the page that does not hold the newest copy, with the
//! next sequence number; the newest valid page wins at boot. Power lost in
//! the middle of a write leaves that page with a bad CRC, and the node
//! boots from the other. A page of another format version or a corrupt
//! one is ignored; with no valid page the node runs on the defaults and
//! reports [`ErrorCode::STORED_CONFIG_INVALID`] unless both pages were
//! blank (a new board).
//!
//! A page holds every writable numeric entry of the object dictionary as
//! (index, subindex, 4 value bytes); loading writes them through the same
//! range checks as an SDO download, so a page can never set a value the
//! dictionary refuses.
//!
//! The 4 bytes before the CRC hold what LSS stored (CiA 305 "store
//! configuration"): [`LSS_TAG`], the node id (0xFF: none) and the bit-rate
//! index. A page of a firmware before LSS has them erased (0xFF), which
//! reads as "nothing stored", so its pages still load; a firmware before
//! LSS reads a page with them as before, since they lie outside its records.

use pamrig_protocol::lss::{UNCONFIGURED, standard_bit_rate};
use pamrig_protocol::od::{self, Access, DICTIONARY, Entry, Key, MAX_VALUE_LEN};
use pamrig_protocol::{ErrorCode, NodeId};

use crate::config::NodeConfig;
use crate::node::objects::set_config;
use crate::node::{LssRecord, Node};
use crate::sdo_server::Dictionary;

/// Bytes in one page.
pub const PAGE_LEN: usize = 256;

/// Version of the page layout; a page of another version is not loaded.
pub const FORMAT_VERSION: u16 = 1;

const MAGIC: [u8; 4] = *b"PMRG";
const HEADER_LEN: usize = 11;
const RECORD_LEN: usize = 7;

/// The first byte of the LSS block, before the CRC.
pub const LSS_TAG: u8 = b'L';
/// Where the LSS block starts: the last 4 bytes before the CRC.
const LSS_AT: usize = PAGE_LEN - 8;

/// One of the two pages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Page {
    /// The first page.
    A,
    /// The second page.
    B,
}

impl Page {
    /// The other page.
    pub const fn other(self) -> Page {
        match self {
            Page::A => Page::B,
            Page::B => Page::A,
        }
    }
}

/// Non-volatile memory of two pages.
pub trait Storage {
    /// Why a page could not be read or written.
    type Error;
    /// Reads a whole page.
    fn read_page(&mut self, page: Page, out: &mut [u8; PAGE_LEN]) -> Result<(), Self::Error>;
    /// Erases and writes a whole page.
    fn write_page(&mut self, page: Page, data: &[u8; PAGE_LEN]) -> Result<(), Self::Error>;
}

/// Two pages in RAM, blank at power-up: a save lasts until power-off. For
/// a node without non-volatile memory (the replay, a board before its
/// flash storage) and for tests.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RamStorage {
    pages: [[u8; PAGE_LEN]; 2],
}

impl RamStorage {
    /// Both pages blank (erased flash reads `0xFF`).
    pub const fn new() -> Self {
        Self {
            pages: [[0xFF; PAGE_LEN]; 2],
        }
    }

    /// A page as it is now.
    pub fn page(&self, page: Page) -> &[u8; PAGE_LEN] {
        match page {
            Page::A => &self.pages[0],
            Page::B => &self.pages[1],
        }
    }
}

impl Default for RamStorage {
    fn default() -> Self {
        Self::new()
    }
}

impl Storage for RamStorage {
    type Error = core::convert::Infallible;

    fn read_page(&mut self, page: Page, out: &mut [u8; PAGE_LEN]) -> Result<(), Self::Error> {
        *out = *self.page(page);
        Ok(())
    }

    fn write_page(&mut self, page: Page, data: &[u8; PAGE_LEN]) -> Result<(), Self::Error> {
        let i = match page {
            Page::A => 0,
            Page::B => 1,
        };
        self.pages[i] = *data;
        Ok(())
    }
}

/// Why a page was not loaded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PageError {
    /// Erased or never written.
    Blank,
    /// Not a page of this firmware.
    BadMagic,
    /// Another layout version.
    Version(u16),
    /// The CRC does not match: corrupt, or a write was cut short.
    Crc,
    /// The records do not fit the page or name no writable entry.
    Layout,
    /// The storage could not be read.
    Unreadable,
}

/// CRC-32 (IEEE 802.3, reflected, as zlib computes it).
pub fn crc32(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            let mask = (crc & 1).wrapping_neg();
            crc = (crc >> 1) ^ (0xEDB8_8320 & mask);
        }
    }
    !crc
}

/// Whether an entry is stored: writable, numeric, not a command.
fn persisted(e: &Entry) -> bool {
    e.access == Access::ReadWrite
        && e.data_type.size().is_some()
        && !matches!(
            e.key,
            Key::StoreAll | Key::RestoreAll | Key::ErrorCount | Key::ProgramControl
        )
}

/// The page image of `node`'s stored configuration, with `sequence`.
pub fn encode_page(node: &Node, sequence: u32) -> [u8; PAGE_LEN] {
    let mut page = [0xFFu8; PAGE_LEN];
    page[..4].copy_from_slice(&MAGIC);
    page[4..6].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    page[6..10].copy_from_slice(&sequence.to_le_bytes());
    let mut n = 0u8;
    let mut at = HEADER_LEN;
    let stored = node.stored_view();
    for e in DICTIONARY.iter().filter(|e| persisted(e)) {
        let mut value = [0u8; MAX_VALUE_LEN];
        let Ok(len) = stored.read(e, &mut value) else {
            continue;
        };
        // The records end before the LSS block.
        if at + RECORD_LEN > LSS_AT {
            break;
        }
        let Some(record) = page.get_mut(at..at + RECORD_LEN) else {
            break;
        };
        record[..2].copy_from_slice(&e.index.to_le_bytes());
        record[2] = e.subindex;
        record[3..].fill(0);
        for (r, v) in record[3..].iter_mut().zip(value.iter().take(len)) {
            *r = *v;
        }
        at += RECORD_LEN;
        n += 1;
    }
    page[10] = n;
    if let Some(lss) = node.lss_record() {
        page[LSS_AT] = LSS_TAG;
        page[LSS_AT + 1] = lss.node_id.map_or(UNCONFIGURED, NodeId::get);
        page[LSS_AT + 2] = lss.bit_rate_index;
    }
    let crc = crc32(&page[..PAGE_LEN - 4]);
    page[PAGE_LEN - 4..].copy_from_slice(&crc.to_le_bytes());
    page
}

/// Checks a page and returns its sequence number.
pub fn check_page(page: &[u8; PAGE_LEN]) -> Result<u32, PageError> {
    if page.iter().all(|b| *b == 0xFF) {
        return Err(PageError::Blank);
    }
    if page[..4] != MAGIC {
        return Err(PageError::BadMagic);
    }
    let version = u16::from_le_bytes([page[4], page[5]]);
    if version != FORMAT_VERSION {
        return Err(PageError::Version(version));
    }
    let crc = u32::from_le_bytes([
        page[PAGE_LEN - 4],
        page[PAGE_LEN - 3],
        page[PAGE_LEN - 2],
        page[PAGE_LEN - 1],
    ]);
    if crc32(&page[..PAGE_LEN - 4]) != crc {
        return Err(PageError::Crc);
    }
    if HEADER_LEN + usize::from(page[10]) * RECORD_LEN > PAGE_LEN - 4 {
        return Err(PageError::Layout);
    }
    Ok(u32::from_le_bytes([page[6], page[7], page[8], page[9]]))
}

/// What LSS stored in a checked page, if anything.
fn lss_block(page: &[u8; PAGE_LEN]) -> Result<Option<LssRecord>, PageError> {
    let Some(&[tag, id, bit_rate, _]) = page.get(LSS_AT..LSS_AT + 4) else {
        return Err(PageError::Layout);
    };
    if tag != LSS_TAG {
        // Erased (a page of a firmware before LSS), or nothing stored.
        return Ok(None);
    }
    let node_id = match id {
        UNCONFIGURED => None,
        id => Some(NodeId::new(id).ok_or(PageError::Layout)?),
    };
    if standard_bit_rate(bit_rate).is_none() {
        return Err(PageError::Layout);
    }
    Ok(Some(LssRecord {
        node_id,
        bit_rate_index: bit_rate,
    }))
}

/// Writes a checked page's records into `config`.
fn apply_page(page: &[u8; PAGE_LEN], config: &mut NodeConfig) -> Result<(), PageError> {
    let mut c = *config;
    let records = page
        .get(HEADER_LEN..HEADER_LEN + usize::from(page[10]) * RECORD_LEN)
        .ok_or(PageError::Layout)?;
    for r in records.chunks_exact(RECORD_LEN) {
        let index = u16::from_le_bytes([r[0], r[1]]);
        let entry = od::find(index, r[2]).map_err(|_| PageError::Layout)?;
        if !persisted(entry) {
            return Err(PageError::Layout);
        }
        let size = entry.data_type.size().unwrap_or(4);
        let value = r.get(3..3 + size).ok_or(PageError::Layout)?;
        let number = entry.parse(value).map_err(|_| PageError::Layout)?;
        set_config(&mut c, entry.key, number).map_err(|_| PageError::Layout)?;
    }
    *config = c;
    Ok(())
}

/// What boot found in the storage.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Loaded {
    /// The configuration to run: the defaults with the newest valid page applied.
    pub config: NodeConfig,
    /// The page it came from and its sequence number.
    pub from: Option<(Page, u32)>,
    /// Why no page was loaded, when neither was valid and not both blank.
    pub fault: Option<PageError>,
    /// What LSS stored in that page.
    pub lss: Option<LssRecord>,
}

/// Reads both pages and applies the newest valid one to `defaults`.
pub fn load<S: Storage>(storage: &mut S, defaults: NodeConfig) -> Loaded {
    let mut best: Option<(Page, u32, [u8; PAGE_LEN])> = None;
    let mut fault = None;
    for page in [Page::A, Page::B] {
        let mut buf = [0u8; PAGE_LEN];
        let checked = match storage.read_page(page, &mut buf) {
            Ok(()) => check_page(&buf),
            Err(_) => Err(PageError::Unreadable),
        };
        match checked {
            Ok(seq) if best.is_none_or(|(_, s, _)| seq > s) => best = Some((page, seq, buf)),
            Ok(_) | Err(PageError::Blank) => {}
            Err(e) => fault = Some(e),
        }
    }
    let mut config = defaults;
    match best {
        Some((page, seq, buf)) => {
            match apply_page(&buf, &mut config).and_then(|()| lss_block(&buf)) {
                Ok(lss) => Loaded {
                    config,
                    from: Some((page, seq)),
                    fault: None,
                    lss,
                },
                Err(e) => Loaded {
                    config: defaults,
                    from: None,
                    fault: Some(e),
                    lss: None,
                },
            }
        }
        None => Loaded {
            config,
            from: None,
            fault,
            lss: None,
        },
    }
}

impl Node {
    /// A node that has just powered up with the settings found in `storage`
    /// (the defaults when none are valid, with an EMCY at its first tick).
    pub fn boot_from<S: Storage>(defaults: NodeConfig, storage: &mut S) -> Node {
        Node::boot_lss(defaults, Some(defaults.node_id), storage)
    }

    /// A node that has just powered up with the settings found in `storage`
    /// and the node id `configured` (the jumpers'); with none, the id LSS
    /// stored; with none either, it waits in LSS ([`Node::unconfigured`]).
    /// The bit rate is the one LSS stored, else 1 Mbit/s. `defaults.node_id`
    /// is used only once an id is known.
    pub fn boot_lss<S: Storage>(
        defaults: NodeConfig,
        configured: Option<NodeId>,
        storage: &mut S,
    ) -> Node {
        let loaded = load(storage, defaults);
        let id = configured.or(loaded.lss.and_then(|l| l.node_id));
        let (mut config, mut factory) = (loaded.config, defaults);
        let mut node = match id {
            Some(id) => {
                config.node_id = id;
                factory.node_id = id;
                Node::new(config)
            }
            None => Node::unconfigured(config),
        };
        node.set_factory(factory);
        node.set_storage_state(loaded.from, loaded.fault.is_some());
        node.set_lss_record(loaded.lss);
        let bit_rate = loaded
            .lss
            .map_or(crate::node::DEFAULT_BIT_RATE_INDEX, |l| l.bit_rate_index);
        node.with_bit_rate_index(bit_rate)
    }

    /// Writes a save or restore requested over SDO to the storage, to the
    /// page that does not hold the newest copy (call it from the main loop;
    /// the SDO response has gone out already). A failed write is reported
    /// by EMCY and leaves the other page as it was.
    pub fn service_storage<S: Storage>(&mut self, storage: &mut S) {
        if !self.take_save_request() {
            return;
        }
        let (page, sequence) = match self.storage_page() {
            Some((p, s)) => (p.other(), s.wrapping_add(1)),
            None => (Page::A, 1),
        };
        let image = encode_page(self, sequence);
        match storage.write_page(page, &image) {
            Ok(()) => self.set_storage_state(Some((page, sequence)), false),
            Err(_) => self.report_storage_fault(),
        }
    }
}

/// The code a node reports for an unusable stored configuration.
pub const STORAGE_FAULT: ErrorCode = ErrorCode::STORED_CONFIG_INVALID;
