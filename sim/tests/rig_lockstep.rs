//! The rig in lockstep on the virtual bus: a scripted host boots, starts and
//! drives the three nodes; every SYNC is answered by three samples; the same
//! seed gives the same traffic; a silent host trips every node's watchdog.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use pamrig_protocol::{
    Message, NmtCommand, NmtCommandSpecifier, NmtState, NmtTarget, NodeId, NodeSample,
    NodeSetpoint, SetpointMode, StatusFlags, SyncCounter,
};
use pamrig_sim::PlantFile;
use pamrig_sim::bus::{BusConfig, VirtualBus, VirtualEndpoint};
use pamrig_sim::rig::Rig;
use pamrig_sim::transport::Transport;
use socketcan::{CanAnyFrame, CanFrame};

struct Host {
    bus: VirtualBus,
    port: VirtualEndpoint,
    rig: Rig,
    sync: SyncCounter,
}

fn send(port: &mut VirtualEndpoint, m: Message) {
    let frame: CanFrame = m.encode().unwrap().frame;
    port.send(&CanAnyFrame::from(frame)).unwrap();
}

impl Host {
    fn new(file: &PlantFile) -> Self {
        let bus = VirtualBus::new(BusConfig::default());
        let port = bus.endpoint("host");
        let ports: Vec<Box<dyn Transport>> = (1..=3)
            .map(|n| Box::new(bus.endpoint(&format!("node{n}"))) as Box<dyn Transport>)
            .collect();
        let rig = Rig::new(file, ports, 0.002);
        Self {
            bus,
            port,
            rig,
            sync: SyncCounter::FIRST,
        }
    }

    /// Everything the host received since the last call.
    fn receive(&mut self) -> Vec<Message> {
        std::iter::from_fn(|| self.port.try_recv())
            .filter_map(|item| Message::decode(&item.frame).ok())
            .collect()
    }

    /// One SYNC cycle: SYNC, the rig answers, the host optionally sends setpoints.
    fn cycle(&mut self, setpoint: Option<f32>) -> Vec<Message> {
        send(&mut self.port, Message::Sync(self.sync));
        self.bus.set_time_s(self.rig.plant().time_s());
        self.rig.service_lockstep().unwrap();
        let got = self.receive();
        if let Some(p_d_pa) = setpoint {
            for n in 1..=3 {
                let sp = NodeSetpoint {
                    p_d_pa,
                    p_dot_dc_pa_s: 0.0,
                    coupling_m3_s: 0.0,
                    sync: self.sync,
                    mode: SetpointMode::Control,
                };
                send(
                    &mut self.port,
                    Message::Setpoint(NodeId::new(n).unwrap(), sp),
                );
            }
            self.rig.service_lockstep().unwrap();
        }
        self.sync = self.sync.next();
        got
    }

    fn boot_and_start(&mut self) -> Vec<Message> {
        let mut got = Vec::new();
        for _ in 0..3 {
            got.extend(self.cycle(None));
        }
        let start = NmtCommand {
            command: NmtCommandSpecifier::Start,
            target: NmtTarget::All,
        };
        send(&mut self.port, Message::Nmt(start));
        self.rig.service_lockstep().unwrap();
        got
    }
}

fn samples(messages: &[Message]) -> Vec<(NodeId, NodeSample)> {
    messages
        .iter()
        .filter_map(|m| match m {
            Message::Sample(n, s) => Some((*n, *s)),
            _ => None,
        })
        .collect()
}

#[test]
fn nodes_boot_start_answer_every_sync_and_follow_their_setpoints() {
    let file = PlantFile::ideal_plant().unwrap();
    let mut host = Host::new(&file);
    let boot = host.boot_and_start();
    let boot_ups = boot
        .iter()
        .filter(|m| matches!(m, Message::Heartbeat(_, h) if h.is_boot_up()))
        .count();
    assert_eq!(boot_ups, 3, "{boot:?}");
    assert!(
        host.rig
            .nodes()
            .iter()
            .all(|n| n.nmt_state() == NmtState::Operational)
    );
    let mut last = Vec::new();
    for _ in 0..1000 {
        let sync = host.sync;
        let got = host.cycle(Some(250_000.0));
        let s = samples(&got);
        if host.rig.syncs() > 5 {
            assert_eq!(s.len(), 3, "every SYNC gets three samples");
            assert!(s.iter().all(|(_, x)| x.sync == sync));
        }
        last = s;
    }
    for (n, s) in &last {
        assert!(
            (s.pressure_pa - 250_000.0).abs() < 6_000.0,
            "node {n}: {} Pa",
            s.pressure_pa
        );
        assert!(s.status.is_empty(), "node {n}: {:?}", s.status);
    }
    assert!((host.rig.plant().time_s() - 2.0).abs() < 0.01);
}

fn traffic(seed: u64) -> Vec<Vec<u8>> {
    let mut file = PlantFile::ideal_plant().unwrap();
    file.seed = seed;
    let mut host = Host::new(&file);
    host.boot_and_start();
    (0..200)
        .flat_map(|_| host.cycle(Some(200_000.0)))
        .map(|m| m.payload().0.as_bytes().to_vec())
        .collect()
}

#[test]
fn the_same_seed_gives_the_same_traffic() {
    let a = traffic(3);
    assert!(a.len() > 500);
    assert_eq!(a, traffic(3));
    assert_ne!(a, traffic(4));
}

#[test]
fn a_host_that_stops_sending_setpoints_trips_every_watchdog() {
    let file = PlantFile::ideal_plant().unwrap();
    let mut host = Host::new(&file);
    host.boot_and_start();
    for _ in 0..50 {
        host.cycle(Some(200_000.0));
    }
    let mut seen = Vec::new();
    for _ in 0..15 {
        seen.extend(host.cycle(None));
    }
    let emcy = seen
        .iter()
        .filter(|m| matches!(m, Message::Emergency(..)))
        .count();
    assert_eq!(emcy, 3, "one EMCY per node");
    let last = samples(&host.cycle(None));
    assert_eq!(last.len(), 3);
    assert!(
        last.iter()
            .all(|(_, s)| s.status.contains(StatusFlags::WATCHDOG))
    );
    assert!(host.rig.nodes().iter().all(|n| n.tripped().is_some()));
}

#[test]
fn the_tap_sees_a_waiting_nodes_lss_answer_go_out() {
    use pamrig_protocol::embedded_can::{Frame as _, Id, StandardId};
    use pamrig_protocol::lss::{LSS_MASTER_ID, LSS_SLAVE_ID, LssRequest, LssResponse};
    use pamrig_sim::rig::NodeInput;
    use std::sync::{Arc, Mutex};

    let mut host = Host::new(&PlantFile::ideal_plant().unwrap());
    host.rig.unconfigure_nodes();
    /// (identifier, data) of each frame the node sent.
    type Frames = Vec<(Id, Vec<u8>)>;
    let sent: Arc<Mutex<Frames>> = Arc::default();
    let s = sent.clone();
    host.rig.tap_node(
        1,
        Box::new(move |input| {
            if let NodeInput::Sent { id, data, .. } = input {
                s.lock().unwrap().push((id, data.to_vec()));
            }
        }),
    );
    let request = CanFrame::new(
        StandardId::new(LSS_MASTER_ID).unwrap(),
        &LssRequest::IdentifyNonConfigured.encode(),
    )
    .unwrap();
    host.port.send(&CanAnyFrame::from(request)).unwrap();
    host.rig.service_lockstep().unwrap();

    let answer = LssResponse::IdentifyNonConfigured.encode().to_vec();
    let slave = Id::Standard(StandardId::new(LSS_SLAVE_ID).unwrap());
    assert_eq!(*sent.lock().unwrap(), [(slave, answer.clone())]);
    // What the tap saw is what went on the bus: each node's answer.
    let heard: Frames = std::iter::from_fn(|| host.port.try_recv())
        .map(|item| (item.frame.id(), item.frame.data().to_vec()))
        .collect();
    assert_eq!(heard, vec![(slave, answer); 3]);
}
