//! One node's SDO server on standard input and output, for checking a
//! client that has no CAN interface to talk over: each input line is an
//! SDO request's 8 bytes in hex (`C6501F0100900100`), each output line a
//! response's. The node is pre-operational and keeps program downloads in
//! a RAM store of 256 KiB; at the end of input it prints the complete
//! image's length and CRC-16 to standard error.
//!
//! `cargo run -p pamrig-node-fw --example sdo_pipe`; tests/canopen_block_download.py
//! drives python-canopen's block download through it.

use std::io::{BufRead, Write};

use pamrig_node_fw::config::NodeConfig;
use pamrig_node_fw::node::Node;
use pamrig_node_fw::program::RamProgramStore;
use pamrig_protocol::embedded_can::Frame;
use pamrig_protocol::sdo::Crc16;
use pamrig_protocol::{MemFrame, Message, NodeId, SdoFrame};

fn main() -> std::io::Result<()> {
    let Some(id) = NodeId::new(1) else {
        return Ok(());
    };
    let mut node = Node::new(NodeConfig::new(id));
    node.tick(0, Ok(0.0), Ok(0.0));
    while node.pop_transmit().is_some() {}
    let mut store = Box::new(RamProgramStore::<{ 256 * 1024 }>::new());
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    for (n, line) in std::io::stdin().lock().lines().enumerate() {
        let line = line?;
        let bytes: Vec<u8> = (0..line.trim().len() / 2)
            .filter_map(|i| u8::from_str_radix(line.trim().get(2 * i..2 * i + 2)?, 16).ok())
            .collect();
        let Ok(bytes) = <[u8; 8]>::try_from(bytes) else {
            eprintln!("line {}: not 8 bytes in hex: {line:?}", n + 1);
            continue;
        };
        let Ok(encoded) = Message::SdoRequest(id, SdoFrame(bytes)).encode::<MemFrame>() else {
            continue;
        };
        let f = encoded.frame;
        node.on_frame_with_program(f.id(), false, f.data(), 1_000 + n as u64, store.as_mut());
        while let Some(m) = node.pop_transmit() {
            if let Message::SdoResponse(_, r) = m {
                let hex: String = r.0.iter().map(|b| format!("{b:02X}")).collect();
                writeln!(out, "{hex}")?;
                out.flush()?;
            }
        }
    }
    match store.image() {
        Some(image) => eprintln!(
            "image {} bytes, CRC-16 0x{:04X}",
            image.len(),
            Crc16::of(image)
        ),
        None => eprintln!("no complete image"),
    }
    Ok(())
}
