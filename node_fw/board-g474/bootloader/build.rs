//! Writes memory.x for the bootloader from the node's flash layout
//! (`../src/layout.rs`): FLASH is the bootloader's own 24 KiB.
use std::path::PathBuf;

#[allow(dead_code)]
mod layout {
    include!("../src/layout.rs");
}

fn main() -> std::io::Result<()> {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
    let memory = format!(
        "/* Written by build.rs from ../src/layout.rs. */\n\
         MEMORY\n{{\n    FLASH : ORIGIN = 0x{:08X}, LENGTH = {}\n    RAM   : ORIGIN = 0x{:08X}, LENGTH = {}\n}}\n",
        layout::FLASH_BASE + layout::BOOTLOADER.0,
        layout::BOOTLOADER.1,
        layout::RAM.0,
        layout::RAM.1,
    );
    std::fs::write(out.join("memory.x"), memory)?;
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=../src/layout.rs");
    Ok(())
}
