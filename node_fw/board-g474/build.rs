//! Writes memory.x for the image from the flash layout (`src/layout.rs`):
//! FLASH is the active slot after its header and padding. Compiles the
//! public key updates are checked against into the image.
use std::path::PathBuf;

#[allow(dead_code)]
mod layout {
    include!("src/layout.rs");
}

fn main() -> std::io::Result<()> {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
    let code = layout::FLASH_BASE + layout::ACTIVE.0 + layout::CODE_OFFSET;
    let memory = format!(
        "/* Written by build.rs from src/layout.rs. */\n\
         MEMORY\n{{\n    FLASH : ORIGIN = 0x{code:08X}, LENGTH = {}\n    RAM   : ORIGIN = 0x{:08X}, LENGTH = {}\n}}\n",
        layout::ACTIVE.1 - layout::CODE_OFFSET,
        layout::RAM.0,
        layout::RAM.1,
    );
    std::fs::write(out.join("memory.x"), memory)?;
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=src/layout.rs");

    // The update key: PAMRIG_UPDATE_KEY names a public key file as
    // `pamrig node keygen` writes it (64 hex digits). Without it the image
    // takes no update at all.
    println!("cargo:rerun-if-env-changed=PAMRIG_UPDATE_KEY");
    let key = match std::env::var_os("PAMRIG_UPDATE_KEY") {
        None => "None".to_owned(),
        Some(path) => {
            println!("cargo:rerun-if-changed={}", PathBuf::from(&path).display());
            let text = std::fs::read_to_string(&path)?;
            let hex = text.trim();
            let bytes: Option<Vec<u8>> = (hex.len() == 64)
                .then(|| {
                    (0..32)
                        .map(|i| u8::from_str_radix(hex.get(2 * i..2 * i + 2)?, 16).ok())
                        .collect()
                })
                .flatten();
            let Some(bytes) = bytes else {
                return Err(std::io::Error::other(format!(
                    "PAMRIG_UPDATE_KEY: {} does not hold a public key (64 hex digits)",
                    PathBuf::from(&path).display()
                )));
            };
            format!("Some({bytes:?})")
        }
    };
    std::fs::write(
        out.join("update_key.rs"),
        format!(
            "/// The key updates are checked against.\npub(crate) const UPDATE_KEY: Option<[u8; 32]> = {key};\n"
        ),
    )?;
    Ok(())
}
