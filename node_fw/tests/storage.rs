//! Saved settings on two pages: a save survives power-up, a write cut short
//! by power loss falls back to the other page, and a corrupt or old page
//! boots on the defaults with an EMCY.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use pamrig_node_fw::config::NodeConfig;
use pamrig_node_fw::node::Node;
use pamrig_node_fw::storage::{
    FORMAT_VERSION, PAGE_LEN, Page, PageError, Storage, check_page, crc32, load,
};
use pamrig_protocol::embedded_can::Frame;
use pamrig_protocol::sdo::{Expedited, Initiate};
use pamrig_protocol::{ErrorCode, MemFrame, Message, NodeId, SdoFrame, SdoRequest, SdoResponse};

/// Two pages in memory; `cut_after` bytes of the next write reach the page
/// before the power goes.
#[derive(Clone)]
struct RamStorage {
    pages: [[u8; PAGE_LEN]; 2],
    cut_after: Option<usize>,
    writes: Vec<Page>,
}

impl RamStorage {
    fn blank() -> Self {
        Self {
            pages: [[0xFF; PAGE_LEN]; 2],
            cut_after: None,
            writes: Vec::new(),
        }
    }
}

fn slot(page: Page) -> usize {
    match page {
        Page::A => 0,
        Page::B => 1,
    }
}

impl Storage for RamStorage {
    type Error = ();
    fn read_page(&mut self, page: Page, out: &mut [u8; PAGE_LEN]) -> Result<(), ()> {
        *out = self.pages[slot(page)];
        Ok(())
    }
    fn write_page(&mut self, page: Page, data: &[u8; PAGE_LEN]) -> Result<(), ()> {
        self.writes.push(page);
        let p = &mut self.pages[slot(page)];
        p.fill(0xFF);
        match self.cut_after.take() {
            Some(n) => {
                p[..n].copy_from_slice(&data[..n]);
                Err(())
            }
            None => {
                *p = *data;
                Ok(())
            }
        }
    }
}

fn me() -> NodeId {
    NodeId::new(1).unwrap()
}

fn defaults() -> NodeConfig {
    NodeConfig::new(me())
}

fn write(node: &mut Node, index: u16, subindex: u8, value: &[u8]) -> SdoResponse {
    let data = Initiate::Expedited(Expedited::new(value).unwrap());
    let r = SdoRequest::InitiateDownload {
        index,
        subindex,
        data,
    };
    let f: MemFrame = Message::SdoRequest(me(), SdoFrame::from(r))
        .encode()
        .unwrap()
        .frame;
    node.on_frame(f.id(), false, f.data(), 10);
    let mut out = None;
    while let Some(m) = node.pop_transmit() {
        if let Message::SdoResponse(_, f) = m {
            out = SdoResponse::from_bytes(&f.0).ok();
        }
    }
    out.unwrap()
}

/// A booted node that saved K3 = `k3` and watchdog cycles = `cycles`.
fn save(storage: &mut RamStorage, k3: f32, cycles: u8) {
    let mut node = Node::boot_from(defaults(), storage);
    node.tick(0, Ok(2e5), Ok(0.06));
    assert!(matches!(
        write(&mut node, 0x2000, 1, &k3.to_le_bytes()),
        SdoResponse::InitiateDownload { .. }
    ));
    assert!(matches!(
        write(&mut node, 0x2003, 1, &[cycles]),
        SdoResponse::InitiateDownload { .. }
    ));
    assert!(matches!(
        write(&mut node, 0x1010, 1, b"save"),
        SdoResponse::InitiateDownload { .. }
    ));
    node.service_storage(storage);
}

fn emergencies_at_first_tick(node: &mut Node) -> Vec<ErrorCode> {
    node.tick(0, Ok(2e5), Ok(0.06));
    std::iter::from_fn(|| node.pop_transmit())
        .filter_map(|m| match m {
            Message::Emergency(_, e) => Some(e.code),
            _ => None,
        })
        .collect()
}

#[test]
fn a_saved_configuration_is_the_one_the_next_power_up_runs() {
    let mut storage = RamStorage::blank();
    let fresh = load(&mut storage, defaults());
    assert_eq!((fresh.from, fresh.fault), (None, None), "a new board");
    save(&mut storage, 7.5, 20);
    let mut node = Node::boot_from(defaults(), &mut storage);
    assert_eq!(node.config().gains.k3_per_s, 7.5);
    assert_eq!(node.config().watchdog.max_missed_cycles, 20);
    assert!(emergencies_at_first_tick(&mut node).is_empty());
}

#[test]
fn saves_alternate_between_the_pages_and_the_newest_wins() {
    let mut storage = RamStorage::blank();
    save(&mut storage, 6.0, 11);
    save(&mut storage, 7.0, 12);
    save(&mut storage, 8.0, 13);
    assert_eq!(storage.writes, [Page::A, Page::B, Page::A]);
    let loaded = load(&mut storage, defaults());
    assert_eq!(loaded.from, Some((Page::A, 3)));
    assert_eq!(loaded.config.gains.k3_per_s, 8.0);
}

#[test]
fn power_lost_during_any_byte_of_a_save_boots_on_the_previous_copy() {
    let mut before = RamStorage::blank();
    save(&mut before, 6.0, 11);
    for cut in [0, 1, 10, 11, 100, PAGE_LEN - 5, PAGE_LEN - 1] {
        let mut storage = before.clone();
        storage.cut_after = Some(cut);
        save(&mut storage, 9.0, 30);
        let mut node = Node::boot_from(defaults(), &mut storage);
        assert_eq!(node.config().gains.k3_per_s, 6.0, "cut after {cut} bytes");
        assert_eq!(node.config().watchdog.max_missed_cycles, 11);
        // The cut page is there and bad; the good one was loaded: no fault.
        assert!(emergencies_at_first_tick(&mut node).is_empty());
    }
}

#[test]
fn a_corrupt_or_old_page_boots_on_the_defaults_and_says_so() {
    let mut good = RamStorage::blank();
    save(&mut good, 7.0, 20);
    let mut corrupt = good.clone();
    corrupt.pages[0][20] ^= 0x01;
    assert_eq!(check_page(&corrupt.pages[0]), Err(PageError::Crc));
    let mut old = good.clone();
    old.pages[0][4..6].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    let crc = crc32(&old.pages[0][..PAGE_LEN - 4]);
    old.pages[0][PAGE_LEN - 4..].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(
        check_page(&old.pages[0]),
        Err(PageError::Version(FORMAT_VERSION + 1))
    );
    for mut storage in [corrupt, old] {
        let mut node = Node::boot_from(defaults(), &mut storage);
        assert_eq!(node.config(), &defaults());
        assert_eq!(
            emergencies_at_first_tick(&mut node),
            [ErrorCode::STORED_CONFIG_INVALID]
        );
    }
}

#[test]
fn a_page_with_a_value_outside_its_range_is_refused_whole() {
    let mut storage = RamStorage::blank();
    save(&mut storage, 7.0, 20);
    // Find K3's record (2000:1) and make it 1000 1/s, with a valid CRC.
    let page = &mut storage.pages[0];
    let at = (11..PAGE_LEN - 11)
        .step_by(7)
        .find(|&i| page[i..i + 3] == [0x00, 0x20, 0x01])
        .unwrap();
    page[at + 3..at + 7].copy_from_slice(&1000.0f32.to_le_bytes());
    let crc = crc32(&page[..PAGE_LEN - 4]);
    page[PAGE_LEN - 4..].copy_from_slice(&crc.to_le_bytes());
    let mut node = Node::boot_from(defaults(), &mut storage);
    assert_eq!(node.config(), &defaults());
    assert_eq!(
        emergencies_at_first_tick(&mut node),
        [ErrorCode::STORED_CONFIG_INVALID]
    );
}

#[test]
fn crc32_is_the_ieee_one() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
}

/// In-memory hardware for `hal::service`: fixed readings, a clock, a port.
mod fake {
    use pamrig_node_fw::hal::{LengthSensor, MonotonicClock, PressureSensor, Valve};
    use pamrig_node_fw::node::SensorFault;
    use pamrig_protocol::MemFrame;
    use pamrig_protocol::embedded_can;

    pub(crate) struct Reading(pub(crate) f32);
    impl PressureSensor for Reading {
        fn read_pa(&mut self) -> Result<f32, SensorFault> {
            Ok(self.0)
        }
    }
    impl LengthSensor for Reading {
        fn read_contraction_m(&mut self) -> Result<f32, SensorFault> {
            Ok(self.0)
        }
    }
    pub(crate) struct Solenoid;
    impl Valve for Solenoid {
        fn set_open(&mut self, _open: bool) {}
    }
    pub(crate) struct Clock(pub(crate) u64);
    impl MonotonicClock for Clock {
        fn now_us(&mut self) -> u64 {
            self.0
        }
    }
    /// `full`: the controller refuses every frame.
    #[derive(Default)]
    pub(crate) struct Port {
        pub(crate) rx: Vec<MemFrame>,
        pub(crate) tx: Vec<MemFrame>,
        pub(crate) full: bool,
    }
    impl embedded_can::nb::Can for Port {
        type Frame = MemFrame;
        type Error = core::convert::Infallible;
        fn transmit(&mut self, f: &MemFrame) -> nb::Result<Option<MemFrame>, Self::Error> {
            if self.full {
                return Err(nb::Error::WouldBlock);
            }
            self.tx.push(f.clone());
            Ok(None)
        }
        fn receive(&mut self) -> nb::Result<MemFrame, Self::Error> {
            if self.rx.is_empty() {
                Err(nb::Error::WouldBlock)
            } else {
                Ok(self.rx.remove(0))
            }
        }
    }
}

#[test]
fn the_main_loop_body_writes_a_save_requested_over_sdo_after_answering_it() {
    use pamrig_node_fw::hal::{Hardware, service};
    use pamrig_node_fw::program::NoProgramStore;
    let mut storage = RamStorage::blank();
    let mut node = Node::boot_from(defaults(), &mut storage);
    let (mut p, mut x) = (fake::Reading(2e5), fake::Reading(0.06));
    let mut port = fake::Port::default();
    let mut pass = |node: &mut Node, storage: &mut RamStorage, port: &mut fake::Port, t: u64| {
        service(
            node,
            Hardware {
                pressure: &mut p,
                length: &mut x,
                fill: &mut fake::Solenoid,
                exhaust: &mut fake::Solenoid,
                clock: &mut fake::Clock(t),
                can: port,
                storage,
            },
            &mut NoProgramStore,
        );
    };
    pass(&mut node, &mut storage, &mut port, 0);
    let download = |index: u16, subindex: u8, value: &[u8]| -> MemFrame {
        let data = Initiate::Expedited(Expedited::new(value).unwrap());
        let r = SdoRequest::InitiateDownload {
            index,
            subindex,
            data,
        };
        Message::SdoRequest(me(), SdoFrame::from(r))
            .encode()
            .unwrap()
            .frame
    };
    port.rx.push(download(0x2000, 1, &6.5f32.to_le_bytes()));
    port.rx.push(download(0x1010, 1, b"save"));
    port.tx.clear();
    // While the controller takes no frame, the answers wait and so does the write.
    port.full = true;
    pass(&mut node, &mut storage, &mut port, 500);
    assert!(storage.writes.is_empty());
    port.full = false;
    pass(&mut node, &mut storage, &mut port, 500);
    // Both answers went out in the pass that wrote the page.
    let answers = port
        .tx
        .iter()
        .filter(|f| matches!(f.id(), pamrig_protocol::embedded_can::Id::Standard(s) if s.as_raw() == 0x581))
        .count();
    assert_eq!(answers, 2);
    assert_eq!(storage.writes, [Page::A]);
    assert!(check_page(&storage.pages[0]).is_ok());
    // The next power-up runs the saved K3; a pass without a request writes nothing.
    pass(&mut node, &mut storage, &mut port, 1000);
    assert_eq!(storage.writes, [Page::A]);
    let booted = Node::boot_from(defaults(), &mut storage);
    assert_eq!(booted.config().gains.k3_per_s, 6.5);
}
