//! The pamrig firmware image: what a host downloads into a node's 0x1F50.
//!
//! An image is a 128-byte header, then the payload (the board's binary, or
//! a simulated node's firmware description). The header says which board
//! the image is for, its firmware version and build identity, and carries
//! an ed25519 signature. The node checks it against the public key its
//! bootloader holds before it boots the image; the host checks it before it
//! sends a byte.
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `PAMRIGFW` |
//! | 8 | 2 | format version, little-endian (1) |
//! | 10 | 2 | header length (128) |
//! | 12 | 4 | board ([`Board`]) |
//! | 16 | 16 | firmware version, UTF-8, zero-padded (`0.2.0`) |
//! | 32 | 16 | build identity (any 16 bytes: a commit hash's first bytes) |
//! | 48 | 4 | payload length |
//! | 52 | 12 | reserved, zero |
//! | 64 | 64 | ed25519 signature |
//!
//! The signature is over the SHA-512 digest of the header's first 64 bytes
//! and the payload: [`signed_digest`]. Signing a digest, rather than the
//! bytes, is what embassy-boot's verifier checks (it hashes the update
//! partition with SHA-512 and verifies the signature over that digest), so
//! the same signature serves the board's bootloader.

use ed25519_dalek::{Signature, Signer as _, SigningKey, VerifyingKey};
use sha2::{Digest, Sha512};

/// The first 8 bytes of every image.
pub const MAGIC: [u8; 8] = *b"PAMRIGFW";
/// The format version this crate reads and writes.
pub const FORMAT_VERSION: u16 = 1;
/// Header length, bytes.
pub const HEADER_LEN: usize = 128;
/// The part of the header the signature covers (all but the signature).
pub const SIGNED_HEADER_LEN: usize = 64;

/// The boards images are built for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Board {
    /// The NUCLEO-G474RE driver node (`node_fw/board-g474`).
    NucleoG474,
    /// A node of the simulated rig (`pamrig-sim`).
    Simulated,
}

impl Board {
    /// Every board.
    pub const ALL: [Board; 2] = [Board::NucleoG474, Board::Simulated];

    /// Its number in the header.
    pub const fn code(self) -> u32 {
        match self {
            Board::NucleoG474 => 0x0474_0001,
            Board::Simulated => 0x5153_0001,
        }
    }

    /// The board of a header's number.
    pub fn from_code(code: u32) -> Option<Board> {
        Board::ALL.into_iter().find(|b| b.code() == code)
    }

    /// Where in its slot the board's code starts, bytes. The slot holds the
    /// header's signed first 64 bytes, then the payload; on a Cortex-M the
    /// vector table must sit on a boundary of its own size rounded up to a
    /// power of two (the STM32G474's 118 vectors: 512 bytes), so an image
    /// for the NUCLEO-G474RE starts its payload with `code_offset − 64`
    /// bytes of 0xFF, which `pamrig node sign` adds.
    pub const fn code_offset(self) -> usize {
        match self {
            Board::NucleoG474 => 512,
            Board::Simulated => SIGNED_HEADER_LEN,
        }
    }

    /// The 0xFF bytes a payload for the board starts with.
    pub const fn payload_pad(self) -> usize {
        self.code_offset() - SIGNED_HEADER_LEN
    }

    /// The hardware version (0x1009) a node of this board reports: how a
    /// host tells which board a node is before it sends an image.
    pub const fn hardware_version(self) -> &'static str {
        match self {
            Board::NucleoG474 => crate::od::HARDWARE_VERSION,
            Board::Simulated => "pamrig simulated node",
        }
    }

    /// The board whose nodes report `text` in 0x1009.
    pub fn from_hardware_version(text: &str) -> Option<Board> {
        Board::ALL
            .into_iter()
            .find(|b| b.hardware_version() == text)
    }

    /// Its name, as `pamrig node sign --board` takes it.
    pub const fn name(self) -> &'static str {
        match self {
            Board::NucleoG474 => "nucleo-g474",
            Board::Simulated => "sim",
        }
    }
}

/// An image's header, decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ImageHeader {
    /// The board.
    pub board: Board,
    /// Firmware version, zero-padded UTF-8.
    pub version: [u8; 16],
    /// Build identity.
    pub build_id: [u8; 16],
    /// Payload length, bytes.
    pub payload_len: u32,
    /// The ed25519 signature.
    pub signature: [u8; 64],
}

/// Why bytes are not a usable image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ImageError {
    /// Shorter than a header.
    #[error("{0} bytes: shorter than an image's {HEADER_LEN}-byte header")]
    Short(usize),
    /// No magic.
    #[error("not a pamrig firmware image (no PAMRIGFW magic)")]
    NotAnImage,
    /// Another format version.
    #[error("image format version {0}; this pamrig reads version {FORMAT_VERSION}")]
    FormatVersion(u16),
    /// A header of another length.
    #[error("header length {0}, not {HEADER_LEN}")]
    HeaderLength(u16),
    /// A board code no pamrig board has.
    #[error("board code 0x{0:08X} is no pamrig board")]
    UnknownBoard(u32),
    /// The version field is not zero-padded UTF-8.
    #[error("the firmware version field is not zero-padded UTF-8 text")]
    Version,
    /// Reserved bytes set.
    #[error("reserved header bytes are not zero")]
    Reserved,
    /// The payload is not as long as the header says.
    #[error("the header announces {announced} payload bytes, the image has {actual}")]
    PayloadLength {
        /// From the header.
        announced: u32,
        /// Present.
        actual: usize,
    },
    /// The image is for another board.
    #[error("the image is for the {image} board, this node is a {node}")]
    WrongBoard {
        /// The image's.
        image: &'static str,
        /// The node's.
        node: &'static str,
    },
    /// The public key is not a valid ed25519 point.
    #[error("the public key is not a valid ed25519 key")]
    Key,
    /// The signature does not verify.
    #[error("the signature does not verify against the trusted public key")]
    Signature,
}

impl ImageHeader {
    /// The program software identification (0x1F56) of a node running
    /// this image: the build identity's first four bytes, big-endian, so
    /// that it reads in hex as the build identity begins.
    pub fn software_id(&self) -> u32 {
        let [a, b, c, d, ..] = self.build_id;
        u32::from_be_bytes([a, b, c, d])
    }

    /// The firmware version as text.
    pub fn version_str(&self) -> &str {
        let end = self.version.iter().position(|b| *b == 0).unwrap_or(16);
        core::str::from_utf8(self.version.get(..end).unwrap_or_default()).unwrap_or("")
    }

    /// The header's 128 bytes.
    pub fn encode(&self) -> [u8; HEADER_LEN] {
        let mut h = [0u8; HEADER_LEN];
        h[..8].copy_from_slice(&MAGIC);
        h[8..10].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
        h[10..12].copy_from_slice(&(HEADER_LEN as u16).to_le_bytes());
        h[12..16].copy_from_slice(&self.board.code().to_le_bytes());
        h[16..32].copy_from_slice(&self.version);
        h[32..48].copy_from_slice(&self.build_id);
        h[48..52].copy_from_slice(&self.payload_len.to_le_bytes());
        h[64..128].copy_from_slice(&self.signature);
        h
    }

    /// Decodes a header (the first [`HEADER_LEN`] bytes of `bytes`).
    pub fn decode(bytes: &[u8]) -> Result<Self, ImageError> {
        let h: &[u8; HEADER_LEN] = bytes
            .get(..HEADER_LEN)
            .and_then(|h| h.try_into().ok())
            .ok_or(ImageError::Short(bytes.len()))?;
        if h[..8] != MAGIC {
            return Err(ImageError::NotAnImage);
        }
        let u16_at = |at: usize| u16::from_le_bytes([h[at], h[at + 1]]);
        let u32_at = |at: usize| u32::from_le_bytes([h[at], h[at + 1], h[at + 2], h[at + 3]]);
        match u16_at(8) {
            FORMAT_VERSION => {}
            v => return Err(ImageError::FormatVersion(v)),
        }
        if usize::from(u16_at(10)) != HEADER_LEN {
            return Err(ImageError::HeaderLength(u16_at(10)));
        }
        let board = Board::from_code(u32_at(12)).ok_or(ImageError::UnknownBoard(u32_at(12)))?;
        let mut version = [0u8; 16];
        version.copy_from_slice(&h[16..32]);
        let end = version.iter().position(|b| *b == 0).unwrap_or(16);
        if version[end..].iter().any(|b| *b != 0) || core::str::from_utf8(&version[..end]).is_err()
        {
            return Err(ImageError::Version);
        }
        if h[52..64].iter().any(|b| *b != 0) {
            return Err(ImageError::Reserved);
        }
        let mut build_id = [0u8; 16];
        build_id.copy_from_slice(&h[32..48]);
        let mut signature = [0u8; 64];
        signature.copy_from_slice(&h[64..128]);
        Ok(Self {
            board,
            version,
            build_id,
            payload_len: u32_at(48),
            signature,
        })
    }
}

/// A firmware version as the header's field; `None` if it is longer than
/// 16 bytes, empty or holds a zero byte.
pub fn version_field(version: &str) -> Option<[u8; 16]> {
    let bytes = version.as_bytes();
    if bytes.is_empty() || bytes.len() > 16 || bytes.contains(&0) {
        return None;
    }
    let mut field = [0u8; 16];
    field[..bytes.len()].copy_from_slice(bytes);
    Some(field)
}

/// The digest the signature is over: SHA-512 of the header's first
/// [`SIGNED_HEADER_LEN`] bytes, then the payload.
pub fn signed_digest(header: &ImageHeader, payload: &[u8]) -> [u8; 64] {
    let bytes = header.encode();
    let mut hash = Sha512::new();
    hash.update(&bytes[..SIGNED_HEADER_LEN]);
    hash.update(payload);
    hash.finalize().into()
}

/// Signs `header` (its signature field is replaced; its payload length
/// must be `payload`'s) for `payload` with the ed25519 secret key `secret`
/// (the 32-byte seed).
pub fn sign(header: &mut ImageHeader, payload: &[u8], secret: &[u8; 32]) {
    let key = SigningKey::from_bytes(secret);
    header.signature = key.sign(&signed_digest(header, payload)).to_bytes();
}

/// The public key of the ed25519 secret key `secret` (the 32-byte seed).
pub fn public_key(secret: &[u8; 32]) -> [u8; 32] {
    SigningKey::from_bytes(secret).verifying_key().to_bytes()
}

/// Decodes an image and checks its length: its header and its payload,
/// signature not checked.
pub fn parse(image: &[u8]) -> Result<(ImageHeader, &[u8]), ImageError> {
    let header = ImageHeader::decode(image)?;
    let payload = image.get(HEADER_LEN..).unwrap_or_default();
    if payload.len() != header.payload_len as usize {
        return Err(ImageError::PayloadLength {
            announced: header.payload_len,
            actual: payload.len(),
        });
    }
    Ok((header, payload))
}

/// Checks a whole image for `board` against `public_key`: format, length,
/// board and signature. The header on success.
pub fn verify(
    image: &[u8],
    board: Board,
    public_key: &[u8; 32],
) -> Result<ImageHeader, ImageError> {
    let (header, payload) = parse(image)?;
    if header.board != board {
        return Err(ImageError::WrongBoard {
            image: header.board.name(),
            node: board.name(),
        });
    }
    let key = VerifyingKey::from_bytes(public_key).map_err(|_| ImageError::Key)?;
    let signature = Signature::from_bytes(&header.signature);
    key.verify_strict(&signed_digest(&header, payload), &signature)
        .map_err(|_| ImageError::Signature)?;
    Ok(header)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ed25519_dalek::{Signer, SigningKey};

    fn signed(key: &SigningKey, board: Board, payload: &[u8]) -> ([u8; HEADER_LEN], [u8; 32]) {
        let mut header = ImageHeader {
            board,
            version: version_field("0.2.0").unwrap_or_default(),
            build_id: [7; 16],
            payload_len: payload.len() as u32,
            signature: [0; 64],
        };
        header.signature = key.sign(&signed_digest(&header, payload)).to_bytes();
        (header.encode(), key.verifying_key().to_bytes())
    }

    fn image(header: &[u8; HEADER_LEN], payload: &[u8]) -> heapless::Vec<u8, 512> {
        let mut v = heapless::Vec::new();
        let _ = v.extend_from_slice(header);
        let _ = v.extend_from_slice(payload);
        v
    }

    #[test]
    fn a_signed_image_verifies_and_every_change_is_refused() {
        let key = SigningKey::from_bytes(&[1; 32]);
        let payload = [0xAB; 300];
        let (header, public) = signed(&key, Board::Simulated, &payload);
        let good = image(&header, &payload);
        let h = verify(&good, Board::Simulated, &public);
        assert_eq!(h.map(|h| h.version_str() == "0.2.0"), Ok(true));

        // Another key, another board, a flipped payload or header bit.
        let other = SigningKey::from_bytes(&[2; 32]).verifying_key().to_bytes();
        assert_eq!(
            verify(&good, Board::Simulated, &other),
            Err(ImageError::Signature)
        );
        assert_eq!(
            verify(&good, Board::NucleoG474, &public),
            Err(ImageError::WrongBoard {
                image: "sim",
                node: "nucleo-g474"
            })
        );
        let mut bad = good.clone();
        bad[HEADER_LEN + 10] ^= 1;
        assert_eq!(
            verify(&bad, Board::Simulated, &public),
            Err(ImageError::Signature)
        );
        let mut bad = good.clone();
        bad[32] ^= 1; // the build identity
        assert_eq!(
            verify(&bad, Board::Simulated, &public),
            Err(ImageError::Signature)
        );
        // Unsigned: a zero signature.
        let mut bad = good.clone();
        bad[64..128].fill(0);
        assert_eq!(
            verify(&bad, Board::Simulated, &public),
            Err(ImageError::Signature)
        );
        // Cut short, or not an image at all.
        assert_eq!(
            verify(&good[..good.len() - 1], Board::Simulated, &public),
            Err(ImageError::PayloadLength {
                announced: 300,
                actual: 299
            })
        );
        assert_eq!(
            verify(&good[..100], Board::Simulated, &public),
            Err(ImageError::Short(100))
        );
        assert_eq!(
            verify(&[0x7F; 200], Board::Simulated, &public),
            Err(ImageError::NotAnImage)
        );
    }

    #[test]
    fn the_header_round_trips_and_malformed_fields_are_named() {
        let key = SigningKey::from_bytes(&[3; 32]);
        let (header, _) = signed(&key, Board::NucleoG474, &[1, 2, 3]);
        let decoded = ImageHeader::decode(&header);
        assert_eq!(decoded.map(|h| h.encode()), Ok(header));
        let with = |at: usize, byte: u8| {
            let mut h = header;
            h[at] = byte;
            ImageHeader::decode(&h)
        };
        assert_eq!(with(8, 2), Err(ImageError::FormatVersion(2)));
        assert_eq!(with(10, 64), Err(ImageError::HeaderLength(64)));
        assert_eq!(with(15, 0xEE), Err(ImageError::UnknownBoard(0xEE74_0001)));
        assert_eq!(with(30, b'x'), Err(ImageError::Version));
        assert_eq!(with(16, 0xFF), Err(ImageError::Version));
        assert_eq!(with(60, 1), Err(ImageError::Reserved));
        assert_eq!(version_field(""), None);
        assert_eq!(version_field("0123456789abcdefg"), None);
        assert!(version_field("0123456789abcdef").is_some());
    }
}
