//! Puts memory.x where the linker finds it, rebuilds when it or the
//! recording changes, and makes the signed image the update is timed with:
//! a payload of the board's size class (the 448 bytes of padding and
//! 200 KiB of bytes that do not compress), signed with a fixed test key.
use std::path::PathBuf;

use ed25519_dalek::{Signer as _, SigningKey};
use pamrig_protocol::image::{self, Board, ImageHeader};

/// The test key's seed; the image only has to verify against its own key.
const TEST_KEY: [u8; 32] = [0x5E; 32];
/// Bytes of code in the timed image.
const CODE_LEN: usize = 200 * 1024;

fn main() -> std::io::Result<()> {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
    std::fs::write(out.join("memory.x"), include_bytes!("memory.x"))?;
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=node1.pni");

    let board = Board::NucleoG474;
    let mut payload = vec![0xFF; board.payload_pad()];
    let mut x: u32 = 0x1234_5678;
    payload.extend((0..CODE_LEN).map(|_| {
        x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (x >> 24) as u8
    }));
    let key = SigningKey::from_bytes(&TEST_KEY);
    let mut header = ImageHeader {
        board,
        version: image::version_field("timing").unwrap_or_default(),
        build_id: [0; 16],
        payload_len: payload.len() as u32,
        signature: [0; 64],
    };
    header.signature = key
        .sign(&image::signed_digest(&header, &payload))
        .to_bytes();
    let mut bytes = header.encode().to_vec();
    bytes.extend_from_slice(&payload);
    std::fs::write(out.join("timed.pfw"), bytes)?;
    std::fs::write(out.join("timed.key"), key.verifying_key().to_bytes())?;
    Ok(())
}
