//! The rig's storage files: a node's SDO save lands in its file, and a rig
//! powered up again from the same directory runs the saved settings.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use pamrig_protocol::sdo::{Expedited, Initiate};
use pamrig_protocol::{Message, NodeId, SdoFrame, SdoRequest, SdoResponse};
use pamrig_sim::PlantFile;
use pamrig_sim::bus::{BusConfig, VirtualBus, VirtualEndpoint};
use pamrig_sim::rig::Rig;
use pamrig_sim::transport::Transport;
use socketcan::{CanAnyFrame, CanFrame};

fn rig(dir: &std::path::Path) -> (VirtualBus, VirtualEndpoint, Rig) {
    let bus = VirtualBus::new(BusConfig::default());
    let port = bus.endpoint("host");
    let ports: Vec<Box<dyn Transport>> = (1..=3)
        .map(|n| Box::new(bus.endpoint(&format!("node{n}"))) as Box<dyn Transport>)
        .collect();
    let file = PlantFile::ideal_plant().unwrap();
    let rig = Rig::new(&file, ports, 0.002)
        .with_storage(dir, pamrig_sim::program_store::dev_public_key())
        .unwrap();
    (bus, port, rig)
}

fn download(port: &mut VirtualEndpoint, rig: &mut Rig, node: u8, index: u16, sub: u8, v: &[u8]) {
    let node = NodeId::new(node).unwrap();
    let data = Initiate::Expedited(Expedited::new(v).unwrap());
    let r = SdoRequest::InitiateDownload {
        index,
        subindex: sub,
        data,
    };
    let frame: CanFrame = Message::SdoRequest(node, SdoFrame::from(r))
        .encode()
        .unwrap()
        .frame;
    port.send(&CanAnyFrame::from(frame)).unwrap();
    rig.service_lockstep().unwrap();
    let answers: Vec<SdoResponse> = std::iter::from_fn(|| port.try_recv())
        .filter_map(|item| match Message::decode(&item.frame) {
            Ok(Message::SdoResponse(n, f)) if n == node => SdoResponse::from_bytes(&f.0).ok(),
            _ => None,
        })
        .collect();
    assert!(
        matches!(answers.as_slice(), [SdoResponse::InitiateDownload { .. }]),
        "{answers:?}"
    );
}

#[test]
fn a_save_over_sdo_is_in_the_file_and_the_next_power_up_runs_it() {
    let dir = std::env::temp_dir().join(format!("pamrig-rig-storage-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    {
        let (_bus, mut port, mut rig) = rig(&dir);
        download(&mut port, &mut rig, 2, 0x2000, 1, &8.5f32.to_le_bytes());
        download(&mut port, &mut rig, 2, 0x1010, 1, b"save");
        download(&mut port, &mut rig, 3, 0x2000, 1, &9.5f32.to_le_bytes());
        assert!(dir.join("node2.nvm").exists());
        assert!(!dir.join("node3.nvm").exists(), "node 3 saved nothing");
    }
    let (_bus, _port, rig) = rig(&dir);
    let k3: Vec<f32> = rig
        .nodes()
        .iter()
        .map(|n| n.config().gains.k3_per_s)
        .collect();
    assert_eq!(k3, [5.0, 8.5, 5.0]);
    std::fs::remove_dir_all(&dir).unwrap();
}
