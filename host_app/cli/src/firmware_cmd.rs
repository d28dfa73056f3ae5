//! `pamrig node keygen|sign|image`: signing keys and signed firmware images
//! ([`pamrig_protocol::image`]).
//!
//! A key is a text file holding the 32-byte ed25519 secret seed in hex; its
//! public half goes beside it as `KEY.pub`, the file a node's bootloader
//! (or `pamrig-sim --public-key`) is built with. Keys are made on the
//! machine that signs and never committed: `keygen` refuses to overwrite a
//! file, and writes the secret readable by its owner only.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};
use ed25519_dalek::SigningKey;
use pamrig_protocol::image::{self, Board, HEADER_LEN, ImageHeader};

/// The boards `--board` takes.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub(crate) enum BoardArg {
    /// The NUCLEO-G474RE driver node.
    NucleoG474,
    /// A node of the simulated rig.
    Sim,
}

impl BoardArg {
    fn board(self) -> Board {
        match self {
            Self::NucleoG474 => Board::NucleoG474,
            Self::Sim => Board::Simulated,
        }
    }
}

/// The public key's file of a secret key's.
pub(crate) fn public_path(key: &Path) -> PathBuf {
    let mut name = key.as_os_str().to_owned();
    name.push(".pub");
    PathBuf::from(name)
}

fn read_hex<const N: usize>(path: &Path, what: &str) -> anyhow::Result<[u8; N]> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let bytes = hex::decode(text.trim())
        .map_err(|e| anyhow::anyhow!("{}: not a {what} ({N} bytes in hex): {e}", path.display()))?;
    bytes.try_into().map_err(|b: Vec<u8>| {
        anyhow::anyhow!(
            "{}: a {what} has {N} bytes, this file holds {}",
            path.display(),
            b.len()
        )
    })
}

/// Reads a secret key file.
fn read_secret(path: &Path) -> anyhow::Result<SigningKey> {
    Ok(SigningKey::from_bytes(&read_hex::<32>(path, "secret key")?))
}

/// Reads a public key file (`KEY.pub`).
pub(crate) fn read_public(path: &Path) -> anyhow::Result<[u8; 32]> {
    let bytes = read_hex::<32>(path, "public key")?;
    ed25519_dalek::VerifyingKey::from_bytes(&bytes)
        .map_err(|_| anyhow::anyhow!("{}: not a valid ed25519 public key", path.display()))?;
    Ok(bytes)
}

fn create_new(path: &Path, text: &str, secret: bool) -> anyhow::Result<()> {
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    if secret {
        use std::os::unix::fs::OpenOptionsExt as _;
        options.mode(0o600);
    }
    #[cfg(not(unix))]
    let _ = secret;
    let mut file = options.open(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::AlreadyExists {
            anyhow::anyhow!("{} exists: a key is never overwritten", path.display())
        } else {
            anyhow::anyhow!("{}: {e}", path.display())
        }
    })?;
    file.write_all(text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// `pamrig node keygen --out KEY`.
pub(crate) fn keygen(out_path: &Path, mut out: impl Write) -> anyhow::Result<()> {
    let public = public_path(out_path);
    if public.exists() {
        bail!("{} exists: a key is never overwritten", public.display());
    }
    let mut seed = [0u8; 32];
    getrandom::fill(&mut seed).map_err(|e| anyhow::anyhow!("no randomness for a key: {e}"))?;
    let key = SigningKey::from_bytes(&seed);
    create_new(out_path, &format!("{}\n", hex::encode(seed)), true)?;
    create_new(
        &public,
        &format!("{}\n", hex::encode(key.verifying_key().to_bytes())),
        false,
    )?;
    writeln!(
        out,
        "secret key {} (keep it off the repository), public key {}",
        out_path.display(),
        public.display()
    )?;
    Ok(())
}

/// What `pamrig node sign` puts in the header.
pub(crate) struct SignSpec<'a> {
    pub key: &'a Path,
    pub board: BoardArg,
    pub version: &'a str,
    pub build_id: Option<&'a str>,
    pub payload: &'a Path,
    pub out: &'a Path,
}

/// `pamrig node sign`: a payload into a signed image.
pub(crate) fn sign(spec: &SignSpec<'_>, mut out: impl Write) -> anyhow::Result<()> {
    let key = read_secret(spec.key)?;
    let code = std::fs::read(spec.payload)
        .with_context(|| format!("reading {}", spec.payload.display()))?;
    if image::parse(&code).is_ok() {
        bail!(
            "{} is already a pamrig image: sign its payload, not the image",
            spec.payload.display()
        );
    }
    // The board's code starts on its vector table's boundary in the slot:
    // the payload begins with the 0xFF bytes that put it there.
    let board = spec.board.board();
    let mut payload = vec![0xFF; board.payload_pad()];
    payload.extend_from_slice(&code);
    let payload_len = u32::try_from(payload.len())
        .map_err(|_| anyhow::anyhow!("a payload of {} bytes is too long", payload.len()))?;
    let version = image::version_field(spec.version).ok_or_else(|| {
        anyhow::anyhow!(
            "--firmware-version {:?}: 1 to 16 bytes of text",
            spec.version
        )
    })?;
    let mut build_id = [0u8; 16];
    if let Some(text) = spec.build_id {
        let bytes =
            hex::decode(text).map_err(|e| anyhow::anyhow!("--build-id {text:?}: not hex: {e}"))?;
        if bytes.len() > 16 {
            bail!("--build-id has {} bytes, at most 16", bytes.len());
        }
        build_id[..bytes.len()].copy_from_slice(&bytes);
    }
    let mut header = ImageHeader {
        board,
        version,
        build_id,
        payload_len,
        signature: [0; 64],
    };
    image::sign(&mut header, &payload, &key.to_bytes());
    let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
    bytes.extend_from_slice(&header.encode());
    bytes.extend_from_slice(&payload);
    // What the node will check, checked here first.
    image::verify(&bytes, header.board, &key.verifying_key().to_bytes())?;
    std::fs::write(spec.out, &bytes).with_context(|| format!("writing {}", spec.out.display()))?;
    writeln!(
        out,
        "{}: firmware {} for the {} board, {} payload bytes, signed",
        spec.out.display(),
        header.version_str(),
        header.board.name(),
        payload.len()
    )?;
    Ok(())
}

/// `pamrig node image FILE [--public-key KEY.pub]`: what an image holds,
/// and whether its signature verifies.
pub(crate) fn show(
    path: &Path,
    public_key: Option<&Path>,
    json: bool,
    mut out: impl Write,
) -> anyhow::Result<()> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let (header, payload) = image::parse(&bytes).with_context(|| format!("{}", path.display()))?;
    let verified = match public_key {
        Some(key) => {
            let key = read_public(key)?;
            Some(
                image::verify(&bytes, header.board, &key)
                    .map(|_| ())
                    .map_err(|e| e.to_string()),
            )
        }
        None => None,
    };
    if json {
        let v = serde_json::json!({
            "board": header.board.name(),
            "firmware_version": header.version_str(),
            "build_id": hex::encode(header.build_id),
            "payload_bytes": payload.len(),
            "signature": match &verified {
                None => serde_json::json!("not checked"),
                Some(Ok(())) => serde_json::json!("valid"),
                Some(Err(e)) => serde_json::json!({ "invalid": e }),
            },
        });
        writeln!(out, "{v}")?;
    } else {
        writeln!(
            out,
            "{}: firmware {} for the {} board, build {}, {} payload bytes; signature {}",
            path.display(),
            header.version_str(),
            header.board.name(),
            hex::encode(header.build_id),
            payload.len(),
            match &verified {
                None => "not checked (no --public-key)".to_owned(),
                Some(Ok(())) => "valid".to_owned(),
                Some(Err(e)) => format!("INVALID: {e}"),
            }
        )?;
    }
    if let Some(Err(e)) = verified {
        bail!("{}: {e}", path.display());
    }
    Ok(())
}

/// What `pamrig node flash` is to do.
pub(crate) struct FlashArgs<'a> {
    pub node: pamrig_protocol::NodeId,
    pub file: &'a Path,
    pub public_key: &'a Path,
    pub confirm: bool,
    pub json: bool,
}

/// The download's progress on stderr: a bar with the time left on a
/// terminal, else a line at every tenth.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    tenths_said: usize,
}

impl Progress {
    fn new(total: usize) -> Self {
        use std::io::IsTerminal as _;
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "flashing [{bar:40}] {bytes}/{total_bytes} {bytes_per_sec}, {eta} left",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar
        });
        Self {
            bar,
            tenths_said: 0,
        }
    }

    fn update(&mut self, sent: usize, total: usize) {
        if let Some(bar) = &self.bar {
            bar.set_position(sent as u64);
            return;
        }
        let tenths = (sent * 10).checked_div(total).unwrap_or(10);
        if tenths > self.tenths_said {
            self.tenths_said = tenths;
            eprintln!("flashing: {sent} of {total} bytes ({}%)", tenths * 10);
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// `pamrig node flash --node N FILE --public-key KEY.pub`.
pub(crate) fn flash(
    session: &mut pamrig_session::Session,
    args: &FlashArgs<'_>,
    mut out: impl Write,
) -> anyhow::Result<()> {
    use pamrig_session::flash::{FlashSpec, check_image, flash};
    let bytes =
        std::fs::read(args.file).with_context(|| format!("reading {}", args.file.display()))?;
    let key = read_public(args.public_key)?;
    // The host's check, before the node is even looked for.
    check_image(&bytes, Some(&key)).with_context(|| format!("{}", args.file.display()))?;
    let mut progress = Progress::new(bytes.len());
    let spec = FlashSpec {
        node: args.node,
        image: &bytes,
        public_key: Some(&key),
        confirm: args.confirm,
    };
    let done = flash(session, spec, |sent, total| progress.update(sent, total));
    progress.finish();
    let done =
        done.with_context(|| format!("flashing {} into node {}", args.file.display(), args.node))?;
    if args.json {
        let v = serde_json::json!({
            "node": args.node.get(),
            "previous_version": done.previous_version,
            "firmware_version": done.version,
            "software_id": format!("0x{:08X}", done.software_id),
            "bytes": done.bytes,
            "transfer_s": done.transfer_s,
            "kept": done.confirmed,
        });
        writeln!(out, "{v}")?;
    } else {
        writeln!(
            out,
            "node {}: firmware {} -> {} (software id 0x{:08X}), {} bytes in {:.2} s; {}",
            args.node,
            done.previous_version,
            done.version,
            done.software_id,
            done.bytes,
            done.transfer_s,
            if done.confirmed {
                "started once and marked booted: the image is kept"
            } else {
                "on trial: the node's next reset rolls it back unless the host starts it first"
            }
        )?;
    }
    Ok(())
}
