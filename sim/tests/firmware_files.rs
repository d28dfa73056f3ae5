//! A simulated node's flash file (`pamrig-sim --storage`): what a power cut
//! leaves in it is what the next start boots from. The node's program
//! store is driven as the SDO server drives it (begin, writes, finish,
//! program control), the power cut at every 1/16 of the transfer and of the
//! swap, and the process "crashes" there: the next start reads the file.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use pamrig_node_fw::program::{ProgramCommand, ProgramSink};
use pamrig_protocol::AbortCode;
use pamrig_sim::firmware::Boot;
use pamrig_sim::program_store::{
    DEV_SECRET_KEY, NodeFirmware, dev_public_key, firmware_payload, signed_image,
};

fn image() -> Vec<u8> {
    let mut payload = firmware_payload("0.2.0");
    payload.resize(9_000, 0x3C);
    signed_image(&DEV_SECRET_KEY, "0.2.0", [0x42; 16], &payload).unwrap()
}

/// Downloads `bytes` in 7-byte segments, as the SDO server hands them on.
fn download(fw: &mut NodeFirmware, bytes: &[u8]) -> Result<(), AbortCode> {
    fw.begin(Some(bytes.len() as u32))?;
    for (i, chunk) in bytes.chunks(7).enumerate() {
        fw.write((i * 7) as u32, chunk)?;
    }
    fw.finish(bytes.len() as u32, true)
}

fn version(fw: &NodeFirmware) -> (String, Boot) {
    let b = fw.running().unwrap();
    (b.header.version_str().to_owned(), b.boot)
}

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("pamrig-fw-files-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn a_power_cut_and_a_crash_at_every_sixteenth_leave_a_file_that_boots() {
    let dir = scratch("cuts");
    let path = dir.join("node2.flash");
    let key = dev_public_key();
    let new = image();
    let factory = env!("CARGO_PKG_VERSION").to_owned();

    // How many flash operations the transfer and the swap take.
    let (transfer_ops, swap_ops) = {
        let mut fw = NodeFirmware::load(&path, key).unwrap();
        let o0 = fw.flash().ops();
        download(&mut fw, &new).unwrap();
        let o1 = fw.flash().ops();
        fw.control(ProgramCommand::Start).unwrap();
        assert!(fw.take_reset_request());
        fw.reboot(false).unwrap();
        (o1 - o0, fw.flash().ops() - o1)
    };
    assert!(
        transfer_ops > 16 && swap_ops > 16,
        "{transfer_ops} {swap_ops}"
    );

    for k in 0..16u64 {
        // A cut during the transfer, the process gone: the file boots the
        // old image, and the node takes the image again afterwards.
        std::fs::remove_file(&path).unwrap();
        let mut fw = NodeFirmware::load(&path, key).unwrap();
        fw.flash_mut()
            .power_fails_after(Some(transfer_ops * k / 16));
        assert_eq!(download(&mut fw, &new), Err(AbortCode::GENERAL), "{k}");
        drop(fw);
        let mut fw = NodeFirmware::load(&path, key).unwrap();
        assert_eq!(
            version(&fw),
            (factory.clone(), Boot::Normal),
            "transfer {k}/16"
        );
        download(&mut fw, &new).unwrap();

        // A cut during the swap, the process gone: the next start goes on
        // with the swap and boots the new image on trial.
        fw.flash_mut().power_fails_after(Some(swap_ops * k / 16));
        assert!(fw.reboot(false).is_err(), "the swap ended before {k}/16");
        drop(fw);
        let fw = NodeFirmware::load(&path, key).unwrap();
        assert_eq!(
            version(&fw),
            ("0.2.0".to_owned(), Boot::Trial),
            "swap {k}/16"
        );
        // Never started by the host: the next start rolls it back.
        drop(fw);
        let fw = NodeFirmware::load(&path, key).unwrap();
        assert_eq!(
            version(&fw),
            (factory.clone(), Boot::RolledBack),
            "revert {k}/16"
        );
    }
    // Nothing but the flash file is left in the directory.
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["node2.flash"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_image_marked_booted_survives_the_restart_and_a_bad_file_is_refused() {
    let dir = scratch("marked");
    let path = dir.join("node1.flash");
    let key = dev_public_key();
    let mut fw = NodeFirmware::load(&path, key).unwrap();
    download(&mut fw, &image()).unwrap();
    fw.reboot(false).unwrap();
    fw.on_nmt_state(pamrig_protocol::NmtState::Operational);
    assert_eq!(version(&fw), ("0.2.0".to_owned(), Boot::Normal));
    drop(fw);
    let fw = NodeFirmware::load(&path, key).unwrap();
    assert_eq!(version(&fw), ("0.2.0".to_owned(), Boot::Normal));
    drop(fw);
    std::fs::write(&path, vec![0u8; 100]).unwrap();
    let e = NodeFirmware::load(&path, key).unwrap_err().to_string();
    assert!(e.contains("100 bytes, not a simulated node's flash"), "{e}");
    // An erased flash of the right length holds no image to boot.
    std::fs::write(&path, vec![0xFFu8; pamrig_sim::firmware::FLASH_LEN]).unwrap();
    let e = NodeFirmware::load(&path, key).unwrap_err().to_string();
    assert!(e.contains("no pamrig image"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
