//! The work of one SDO request frame in the node (lookup, read or write,
//! response queued), on the host CPU: the bound an SDO exchange adds to
//! the node's main loop between two control ticks.

#![allow(missing_docs, clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use pamrig_node_fw::config::NodeConfig;
use pamrig_node_fw::node::Node;
use pamrig_protocol::embedded_can::{Id, StandardId};
use pamrig_protocol::sdo::{Expedited, Initiate};
use pamrig_protocol::{Message, NodeId, SdoFrame, SdoRequest};
use std::hint::black_box;

fn request(node: &mut Node, r: SdoRequest, now_us: u64) {
    let m = Message::SdoRequest(node.config().node_id, SdoFrame::from(r));
    let (payload, _) = m.payload();
    let id = Id::Standard(StandardId::new(m.cob_id()).unwrap());
    node.on_frame(id, false, payload.as_bytes(), now_us);
    while node.pop_transmit().is_some() {}
}

fn bench(c: &mut Criterion) {
    let mut node = Node::new(NodeConfig::new(NodeId::new(1).unwrap()));
    node.tick(0, Ok(2e5), Ok(0.06));
    while node.pop_transmit().is_some() {}
    let mut g = c.benchmark_group("sdo_frame");
    g.bench_function("expedited_upload_k3", |b| {
        b.iter(|| {
            let r = SdoRequest::InitiateUpload {
                index: 0x2000,
                subindex: 1,
            };
            request(&mut node, black_box(r), 10);
        })
    });
    g.bench_function("expedited_upload_live_pressure", |b| {
        b.iter(|| {
            let r = SdoRequest::InitiateUpload {
                index: 0x2100,
                subindex: 1,
            };
            request(&mut node, black_box(r), 10);
        })
    });
    g.bench_function("expedited_download_k3", |b| {
        let data = Initiate::Expedited(Expedited::new(&6.0f32.to_le_bytes()).unwrap());
        b.iter(|| {
            let r = SdoRequest::InitiateDownload {
                index: 0x2000,
                subindex: 1,
                data,
            };
            request(&mut node, black_box(r), 10);
        })
    });
    g.bench_function("unknown_object_abort", |b| {
        b.iter(|| {
            let r = SdoRequest::InitiateUpload {
                index: 0x3000,
                subindex: 0,
            };
            request(&mut node, black_box(r), 10);
        })
    });
    g.bench_function("segmented_upload_device_name_whole", |b| {
        // Initiate and four segments: five frames.
        b.iter(|| {
            request(
                &mut node,
                SdoRequest::InitiateUpload {
                    index: 0x1008,
                    subindex: 0,
                },
                10,
            );
            let mut toggle = false;
            for _ in 0..4 {
                request(
                    &mut node,
                    black_box(SdoRequest::UploadSegment { toggle }),
                    10,
                );
                toggle = !toggle;
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
