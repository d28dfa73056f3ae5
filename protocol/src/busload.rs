//! Exact CAN and CAN FD frame lengths in bits on the wire, stuff bits included, for bus load.
//!
//! Three answers, from tight to coarse:
//!
//! - [`classic_frame_bits`]: one concrete classic data frame, built bit by bit
//!   with its real CRC-15 and stuffed.
//! - [`classic_worst_case_bits`] and [`fd_worst_case_bits`]: the longest data
//!   frame for one identifier and payload length, over all payloads.
//! - [`classic_bound_bits`]: the closed-form bound of Davis, Burns, Bril and
//!   Lukkien (2007), for any identifier.
//!
//! Every length runs from the start-of-frame bit through the 3-bit
//! intermission, so a frame occupies the bus for its length times the bit time.
//! Only data frames are covered (no remote, error or overload frames).
//!
//! Bit stuffing follows ISO 11898-1: after five equal bits the transmitter
//! inserts one bit of the opposite value, and that stuff bit starts the next
//! run.

use embedded_can::Id;

/// CRC delimiter (1), ACK slot and delimiter (2), end of frame (7) and
/// intermission (3): never stuffed, the same for classic CAN and CAN FD.
const TRAILER_BITS: u32 = 13;

/// The CRC-15 generator x^15+x^14+x^10+x^8+x^7+x^4+x^3+1 without its x^15 term.
const CRC15_POLY: u16 = 0x4599;

/// CAN FD payload lengths in bytes, indexed by DLC code.
const FD_LENGTHS: [u8; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

/// Bit lengths of one CAN FD frame, split by the bit rate they are sent at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FdFrameBits {
    /// Bits at the nominal (arbitration) bit rate.
    pub nominal_bits: u32,
    /// Bits at the data bit rate; 0 without bit-rate switching.
    pub data_bits: u32,
}

impl FdFrameBits {
    /// Time the frame occupies the bus, in seconds.
    ///
    /// `data_bps` is not used when `data_bits` is 0, so it may be anything
    /// (even 0) for a frame without bit-rate switching.
    pub fn duration_s(&self, nominal_bps: f64, data_bps: f64) -> f64 {
        let data_s = if self.data_bits == 0 {
            0.0
        } else {
            f64::from(self.data_bits) / data_bps
        };
        f64::from(self.nominal_bits) / nominal_bps + data_s
    }
}

/// Exact length in bits of one classic CAN data frame with identifier `id`
/// and payload `data`, stuff bits, CRC, ACK, end of frame and intermission
/// included.
///
/// A classic frame carries at most 8 bytes; of a longer `data` only the first
/// 8 bytes count, so the result is that of the 8-byte frame.
pub fn classic_frame_bits(id: Id, data: &[u8]) -> u32 {
    let data = data.get(..8).unwrap_or(data);
    let n = data.len() as u32;
    let header = classic_header(id, n);
    // Every frame on the simulated bus passes here, so both passes go a byte
    // at a time. Header and payload in one word, the first bit on the wire
    // the most significant: at most 39 + 64 bits.
    let word = data.iter().fold(u128::from(header.value), |word, &byte| {
        (word << 8) | u128::from(byte)
    });
    let len = header.len + 8 * n;
    let crc = crc15_word(word, len);
    let len = len + 15;
    len + stuff_bits((word << 15) | u128::from(crc), len) + TRAILER_BITS
}

/// Longest classic CAN data frame, in bits, that identifier `id` can send
/// with a payload of `len` bytes (more than 8 count as 8), over all payloads.
///
/// The header (SOF through DLC) is fixed by `id` and `len` and stuffed as it
/// is. The `8 * len` data bits *and the 15 CRC bits* are treated as free, each
/// 0 or 1 independently, and the stuff bits are maximised over them. The real
/// CRC is a function of the data, so this is an upper bound; it is exact when
/// some payload reaches the maximising CRC pattern, and always at least as
/// tight as [`classic_bound_bits`], which assumes the worst header too.
pub fn classic_worst_case_bits(id: Id, len: usize) -> u32 {
    let n = len.min(8) as u32;
    let header = classic_header(id, n);
    let mut stuffer = Stuffer::START;
    let header_stuff = count_stuff(&mut stuffer, header.iter());
    let free = 8 * n + 15;
    header.len + free + header_stuff + max_stuff(stuffer, free, false) + TRAILER_BITS
}

/// Closed-form worst-case length in bits of a classic CAN data frame with
/// `len` payload bytes (more than 8 count as 8), for any identifier.
///
/// Davis, Burns, Bril and Lukkien (2007): with g = 34 stuffable header and CRC
/// bits for a standard frame or 54 for an extended one,
/// `g + 8n + 13 + floor((g + 8n - 1) / 4)`; 135 bits for 8 bytes and a
/// standard identifier.
pub fn classic_bound_bits(extended: bool, len: usize) -> u32 {
    let g = if extended { 54 } else { 34 };
    let n = len.min(8) as u32;
    g + 8 * n + TRAILER_BITS + (g + 8 * n - 1) / 4
}

/// Longest CAN FD data frame (ISO 11898-1:2015) that identifier `id` can send
/// with `len` payload bytes, over all payloads, split by bit rate.
///
/// `len` is rounded up to the next valid FD length (0..=8, 12, 16, 20, 24, 32,
/// 48, 64; more than 64 counts as 64), which also sets the DLC code. The
/// header (SOF through DLC) is fixed and the data bits are free, as in
/// [`classic_worst_case_bits`]; dynamic stuffing covers SOF through the last
/// data bit. A dynamic stuff bit that would follow the last data bit (the last
/// DLC bit when `len` is 0) is not sent: the first fixed stuff bit of the CRC
/// field takes its place. The CRC field has a 4-bit stuff count and a 17-bit
/// (up to 16 bytes) or 21-bit CRC, with a fixed stuff bit before the stuff
/// count and after every 4 bits thereafter: 6 fixed stuff bits with CRC-17,
/// 7 with CRC-21. The CRC itself is not needed, only its length.
///
/// With `brs`, SOF through BRS and the CRC delimiter, ACK, end of frame and
/// intermission are counted as nominal bits; ESI, DLC, data, the CRC field and
/// all their stuff bits as data-phase bits. That is conservative: the bit rate
/// actually switches inside BRS and inside the CRC delimiter. Stuff bits in the
/// header go to the phase they are sent in. Without `brs`, every bit is nominal.
pub fn fd_worst_case_bits(id: Id, len: usize, brs: bool) -> FdFrameBits {
    let (n, dlc) = fd_length(len);
    let (header, arbitration_len) = fd_header(id, dlc, brs);
    let free = 8 * n;
    let mut stuffer = Stuffer::START;
    let (mut nominal_stuff, mut data_stuff) = (0, 0);
    for (sent, bit) in (1..).zip(header.iter()) {
        let last_dynamic = free == 0 && sent == header.len;
        if stuffer.push(bit) && !last_dynamic {
            if sent < arbitration_len {
                nominal_stuff += 1;
            } else {
                data_stuff += 1;
            }
        }
    }
    data_stuff += max_stuff(stuffer, free, true);
    let (crc_len, fixed_stuff) = if n <= 16 { (17, 6) } else { (21, 7) };
    let crc_field = 4 + crc_len + fixed_stuff;
    let nominal_bits = arbitration_len + nominal_stuff + TRAILER_BITS;
    let data_bits = header.len - arbitration_len + data_stuff + free + crc_field;
    if brs {
        FdFrameBits {
            nominal_bits,
            data_bits,
        }
    } else {
        FdFrameBits {
            nominal_bits: nominal_bits + data_bits,
            data_bits: 0,
        }
    }
}

/// A bit field, sent most significant bit first.
#[derive(Clone, Copy)]
struct Field {
    value: u64,
    len: u32,
}

impl Field {
    fn iter(self) -> impl Iterator<Item = bool> + Clone {
        (0..self.len).rev().map(move |i| (self.value >> i) & 1 == 1)
    }
}

/// SOF through DLC of a classic data frame with `n <= 8` data bytes.
fn classic_header(id: Id, n: u32) -> Field {
    let dlc = u64::from(n);
    match id {
        // SOF, id, RTR, IDE, r0, DLC.
        Id::Standard(id) => Field {
            value: (u64::from(id.as_raw()) << 7) | dlc,
            len: 19,
        },
        // SOF, base id, SRR = 1, IDE = 1, id extension, RTR, r1, r0, DLC.
        Id::Extended(id) => {
            let raw = u64::from(id.as_raw());
            Field {
                value: ((raw >> 18) << 27) | (0b11 << 25) | ((raw & 0x3_FFFF) << 7) | dlc,
                len: 39,
            }
        }
    }
}

/// SOF through DLC of an FD data frame, and how many of those bits (SOF
/// through BRS) belong to the arbitration phase.
fn fd_header(id: Id, dlc: u8, brs: bool) -> (Field, u32) {
    // FDF = 1, res = 0, BRS, ESI = 0, DLC.
    let control = (1 << 7) | (u64::from(brs) << 5) | u64::from(dlc);
    match id {
        // SOF, id, RRS, IDE, then the control bits.
        Id::Standard(id) => {
            let value = (u64::from(id.as_raw()) << 10) | control;
            (Field { value, len: 22 }, 17)
        }
        // SOF, base id, SRR = 1, IDE = 1, id extension, RRS, then the control bits.
        Id::Extended(id) => {
            let raw = u64::from(id.as_raw());
            let value = ((raw >> 18) << 29) | (0b11 << 27) | ((raw & 0x3_FFFF) << 9) | control;
            (Field { value, len: 41 }, 36)
        }
    }
}

/// The FD payload length that carries `len` bytes, and its DLC code.
fn fd_length(len: usize) -> (u32, u8) {
    FD_LENGTHS
        .iter()
        .zip(0..)
        .find(|&(&n, _)| usize::from(n) >= len)
        .map_or((64, 15), |(&n, dlc)| (u32::from(n), dlc))
}

/// CAN CRC-15 (initial value 0) of the `len` low bits of `word`, most
/// significant first, a byte at a time. With the register starting at 0,
/// leading zero bits leave it at 0, so the word is taken padded with zeros
/// to whole bytes at its top.
fn crc15_word(word: u128, len: u32) -> u16 {
    let bytes = word.to_be_bytes();
    let first = bytes.len() - len.div_ceil(8).min(16) as usize;
    bytes[first..].iter().fold(0, |crc, &byte| {
        ((crc << 8) & 0x7FFF) ^ CRC15_TABLE[usize::from(((crc >> 7) as u8) ^ byte)]
    })
}

/// One bit into the CRC-15 register.
const fn crc15_bit(crc: u16, bit: bool) -> u16 {
    let feedback = bit != (crc & 0x4000 != 0);
    let shifted = (crc << 1) & 0x7FFF;
    if feedback {
        shifted ^ CRC15_POLY
    } else {
        shifted
    }
}

/// The register after eight zero bits from `i << 7`: one byte of CRC-15 at a time.
const CRC15_TABLE: [u16; 256] = {
    let mut table = [0; 256];
    let mut i = 0;
    while i < 256 {
        let mut crc = (i as u16) << 7;
        let mut k = 0;
        while k < 8 {
            crc = crc15_bit(crc, false);
            k += 1;
        }
        table[i] = crc;
        i += 1;
    }
    table
};

/// Stuff bits of the `len` low bits of `word` (sent most significant first),
/// from [`Stuffer::START`]: the bits above the last whole byte one at a time,
/// then a byte at a time through [`STUFF_TABLE`].
fn stuff_bits(word: u128, len: u32) -> u32 {
    let head = len % 8;
    let mut stuffer = Stuffer::START;
    let mut stuff = 0;
    for i in (len - head..len).rev() {
        stuff += u32::from(stuffer.push((word >> i) & 1 == 1));
    }
    let mut state = stuffer.index();
    let bytes = word.to_be_bytes();
    for &byte in &bytes[bytes.len() - (len / 8).min(16) as usize..] {
        let entry = STUFF_TABLE[state][usize::from(byte)];
        stuff += u32::from(entry >> 4);
        state = usize::from(entry & 0x0F);
    }
    stuff
}

/// For each stuffer state ([`Stuffer::index`]) and byte sent in it, most
/// significant bit first: the stuff bits it adds (high nibble) and the state
/// after it (low nibble).
const STUFF_TABLE: [[u8; 256]; 10] = {
    let mut table = [[0; 256]; 10];
    let mut state = 0;
    while state < 10 {
        let mut byte = 0;
        while byte < 256 {
            let mut stuffer = Stuffer::from_index(state);
            let mut stuff = 0;
            let mut bit = 8;
            while bit > 0 {
                bit -= 1;
                if stuffer.push((byte >> bit) & 1 == 1) {
                    stuff += 1;
                }
            }
            table[state][byte] = (stuff << 4) | stuffer.index() as u8;
            byte += 1;
        }
        state += 1;
    }
    table
};

#[derive(Clone, Copy)]
struct Stuffer {
    last: bool,
    run: u8,
}

impl Stuffer {
    /// Before SOF: no bits yet.
    const START: Self = Self { last: true, run: 0 };

    /// Sends `bit`; `true` when a stuff bit follows it, which is then counted
    /// in the state as sent.
    const fn push(&mut self, bit: bool) -> bool {
        if bit == self.last {
            self.run += 1;
        } else {
            *self = Self { last: bit, run: 1 };
        }
        let stuff = self.run == 5;
        if stuff {
            *self = Self { last: !bit, run: 1 };
        }
        stuff
    }

    /// The state as a number in 0..10: the run (0..=4) and the last bit.
    const fn index(self) -> usize {
        self.run as usize + if self.last { 5 } else { 0 }
    }

    /// The state [`Stuffer::index`] numbers `i`.
    const fn from_index(i: usize) -> Self {
        Self {
            last: i >= 5,
            run: (i % 5) as u8,
        }
    }
}

/// Number of stuff bits `bits` add to a stream in state `stuffer`.
fn count_stuff(stuffer: &mut Stuffer, bits: impl Iterator<Item = bool>) -> u32 {
    bits.map(|bit| u32::from(stuffer.push(bit))).sum()
}

/// Most stuff bits that `free` unconstrained bits can add after `start`; with
/// `drop_last`, a stuff bit right after the last free bit is not counted.
///
/// Dynamic program over the stuffer state (last bit, run 0..=4), keeping the
/// most stuff bits that reach each state.
fn max_stuff(start: Stuffer, free: u32, drop_last: bool) -> u32 {
    let mut best = [[None::<u32>; 5]; 2];
    best[usize::from(start.last)][usize::from(start.run)] = Some(0);
    for i in 0..free {
        let count_stuff = !(drop_last && i + 1 == free);
        let mut next = [[None::<u32>; 5]; 2];
        for (last, runs) in (0..).zip(best) {
            for (run, stuffed) in (0..).zip(runs) {
                let Some(stuffed) = stuffed else { continue };
                for bit in [false, true] {
                    let mut state = Stuffer {
                        last: last == 1,
                        run,
                    };
                    let added = u32::from(state.push(bit) && count_stuff);
                    let slot = &mut next[usize::from(state.last)][usize::from(state.run)];
                    *slot = (*slot).max(Some(stuffed + added));
                }
            }
        }
        best = next;
    }
    best.iter().flatten().flatten().copied().max().unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::{ExtendedId, StandardId};

    fn std_id(raw: u16) -> Id {
        Id::Standard(StandardId::new(raw).unwrap())
    }

    fn ext_id(raw: u32) -> Id {
        Id::Extended(ExtendedId::new(raw).unwrap())
    }

    const IDS: [u16; 5] = [0x000, 0x080, 0x181, 0x203, 0x7FF];

    /// Room for the longest stuffed frame prefix in these tests.
    const WIRE: usize = 256;

    /// Puts `bit` on an explicit wire at `len`, then, if `stuffing` and the
    /// last five bits on the wire are equal, their complement. Returns the new
    /// length.
    fn send(wire: &mut [bool; WIRE], len: usize, bit: bool, stuffing: bool) -> usize {
        wire[len] = bit;
        let len = len + 1;
        if stuffing && len >= 5 && wire[len - 5..len].iter().all(|&b| b == bit) {
            wire[len] = !bit;
            len + 1
        } else {
            len
        }
    }

    /// Appends the `count` low bits of `value`, most significant first.
    fn push_field(bits: &mut [bool; WIRE], len: &mut usize, value: u64, count: u32) {
        for i in (0..count).rev() {
            bits[*len] = (value >> i) & 1 == 1;
            *len += 1;
        }
    }

    /// Unstuffed classic frame SOF through DLC, assembled field by field.
    fn classic_header_bits(id: Id, dlc: u64) -> ([bool; WIRE], usize) {
        let (mut bits, mut len) = ([false; WIRE], 0);
        push_field(&mut bits, &mut len, 0, 1); // SOF
        match id {
            Id::Standard(id) => {
                push_field(&mut bits, &mut len, id.as_raw().into(), 11);
                push_field(&mut bits, &mut len, 0b000, 3); // RTR, IDE, r0
            }
            Id::Extended(id) => {
                let raw = u64::from(id.as_raw());
                push_field(&mut bits, &mut len, raw >> 18, 11);
                push_field(&mut bits, &mut len, 0b11, 2); // SRR, IDE
                push_field(&mut bits, &mut len, raw & 0x3_FFFF, 18);
                push_field(&mut bits, &mut len, 0b000, 3); // RTR, r1, r0
            }
        }
        push_field(&mut bits, &mut len, dlc, 4);
        (bits, len)
    }

    /// Unstuffed FD frame SOF through DLC (standard id), field by field.
    fn fd_header_bits(id: u16, dlc: u64, brs: bool) -> ([bool; WIRE], usize) {
        let (mut bits, mut len) = ([false; WIRE], 0);
        push_field(&mut bits, &mut len, 0, 1); // SOF
        push_field(&mut bits, &mut len, id.into(), 11);
        push_field(&mut bits, &mut len, 0b0010, 4); // RRS, IDE, FDF, res
        push_field(&mut bits, &mut len, brs.into(), 1);
        push_field(&mut bits, &mut len, 0, 1); // ESI
        push_field(&mut bits, &mut len, dlc, 4);
        (bits, len)
    }

    /// Stuffed wire length of `bits` sent in order.
    fn stuffed_len(bits: &[bool]) -> usize {
        let mut wire = [false; WIRE];
        bits.iter()
            .fold(0, |len, &bit| send(&mut wire, len, bit, true))
    }

    /// Longest wire over all 2^`free` values of further bits, by exhaustive
    /// depth-first enumeration; with `fd`, no stuff bit after the last one.
    fn longest(wire: &mut [bool; WIRE], len: usize, free: u32, fd: bool) -> usize {
        if free == 0 {
            return len;
        }
        [false, true]
            .into_iter()
            .map(|bit| {
                let next = send(wire, len, bit, !(fd && free == 1));
                longest(wire, next, free - 1, fd)
            })
            .max()
            .unwrap()
    }

    /// Longest classic frame for `id` and `n` bytes with every data and CRC
    /// bit free, by brute force.
    fn brute_force_classic(id: Id, n: u32) -> u32 {
        let (header, header_len) = classic_header_bits(id, n.into());
        let mut wire = [false; WIRE];
        let len = header[..header_len]
            .iter()
            .fold(0, |len, &bit| send(&mut wire, len, bit, true));
        longest(&mut wire, len, 8 * n + 15, false) as u32 + TRAILER_BITS
    }

    /// CRC-15 as the remainder of M(x)·x^15 divided by the generator, by
    /// schoolbook long division over a bit array.
    fn crc15_long_division(message: &[bool]) -> u16 {
        let generator: [bool; 16] = core::array::from_fn(|i| (0xC599 >> (15 - i)) & 1 == 1);
        let mut rest = [false; WIRE];
        rest[..message.len()].copy_from_slice(message);
        for i in 0..message.len() {
            if rest[i] {
                for (r, &g) in rest[i..i + 16].iter_mut().zip(&generator) {
                    *r ^= g;
                }
            }
        }
        rest[message.len()..message.len() + 15]
            .iter()
            .fold(0, |crc, &b| (crc << 1) | u16::from(b))
    }

    struct XorShift(u64);

    impl XorShift {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
    }

    #[test]
    fn bound_matches_the_davis_burns_bril_lukkien_formula() {
        assert_eq!(classic_bound_bits(false, 8), 135);
        // 34 + 0 + 13 + floor(33 / 4) = 55.
        assert_eq!(classic_bound_bits(false, 0), 55);
        // 54 + 64 + 13 + floor(117 / 4) = 160.
        assert_eq!(classic_bound_bits(true, 8), 160);
        // 54 + 0 + 13 + floor(53 / 4) = 80.
        assert_eq!(classic_bound_bits(true, 0), 80);
        assert_eq!(classic_bound_bits(false, 100), 135);
    }

    #[test]
    fn worst_case_lies_between_unstuffed_length_and_bound() {
        for raw in IDS {
            for n in 0..=8 {
                let worst = classic_worst_case_bits(std_id(raw), n);
                assert!(worst >= 47 + 8 * n as u32, "id {raw:#x} len {n}");
                assert!(worst <= classic_bound_bits(false, n), "id {raw:#x} len {n}");
            }
        }
        for raw in [0, 0x1555_5555, 0x1FFF_FFFF, 0x0C03_3000] {
            for n in 0..=8 {
                let worst = classic_worst_case_bits(ext_id(raw), n);
                assert!(worst >= 67 + 8 * n as u32, "id {raw:#x} len {n}");
                assert!(worst <= classic_bound_bits(true, n), "id {raw:#x} len {n}");
            }
        }
    }

    #[test]
    fn worst_case_equals_brute_force_over_all_crc_values_of_empty_frames() {
        let ids = IDS
            .iter()
            .map(|&raw| std_id(raw))
            .chain([0x555, 0x3E0].map(std_id))
            .chain([0, 0x1FFF_FFFF, 0x1234_5678].map(ext_id));
        for id in ids {
            assert_eq!(
                classic_worst_case_bits(id, 0),
                brute_force_classic(id, 0),
                "{id:?}"
            );
        }
    }

    #[test]
    fn worst_case_equals_brute_force_over_all_23_free_bits_of_one_byte_frames() {
        assert_eq!(
            classic_worst_case_bits(std_id(0x080), 1),
            brute_force_classic(std_id(0x080), 1)
        );
    }

    #[test]
    fn concrete_frames_match_an_explicit_wire_and_stay_within_worst_case_and_bound() {
        let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
        for _ in 0..4000 {
            let r = rng.next();
            let extended = r & 1 == 1;
            let id = if extended {
                ext_id((r >> 8) as u32 & 0x1FFF_FFFF)
            } else {
                std_id((r >> 8) as u16 & 0x7FF)
            };
            let n = (r >> 40) as usize % 9;
            let data = rng.next().to_le_bytes();
            let data = &data[..n];

            let (mut bits, mut len) = classic_header_bits(id, n as u64);
            for &byte in data {
                push_field(&mut bits, &mut len, byte.into(), 8);
            }
            let crc = crc15_long_division(&bits[..len]);
            push_field(&mut bits, &mut len, crc.into(), 15);
            let expected = stuffed_len(&bits[..len]) as u32 + TRAILER_BITS;

            let exact = classic_frame_bits(id, data);
            let worst = classic_worst_case_bits(id, n);
            assert_eq!(exact, expected, "{id:?} {data:02x?}");
            assert!(exact <= worst, "{id:?} {data:02x?}");
            assert!(
                worst <= classic_bound_bits(extended, n),
                "{id:?} {data:02x?}"
            );
        }
    }

    #[test]
    fn all_zero_empty_standard_frame_is_53_bits() {
        // Id 0x000, no data: SOF, 11 id bits, RTR, IDE, r0 and DLC 0000 are 19
        // zeros, and the CRC of all zeros is 0, so SOF..CRC is 34 zeros. Every
        // 5 zeros get a stuff 1, which is a run of one 1; the next zero starts
        // a new zero run. So stuff bits follow zeros 5, 10, 15, 20, 25 and 30
        // and zeros 31..=34 are a run of 4: 6 stuff bits.
        // 34 + 6 + 13 (delimiter, ACK, EOF, IFS) = 53.
        assert_eq!(classic_frame_bits(std_id(0), &[]), 53);
        // Worst case: after the header's 3 stuff bits the run is 4 zeros, so
        // the first free CRC bit can close it and every 4 more add one: stuff
        // after CRC bits 1, 5, 9, 13 → 7 in all, 47 + 7 = 54.
        assert_eq!(classic_worst_case_bits(std_id(0), 0), 54);
    }

    #[test]
    fn payload_beyond_8_bytes_counts_as_8() {
        let id = std_id(0x181);
        let data = [0xA5; 12];
        assert_eq!(
            classic_frame_bits(id, &data),
            classic_frame_bits(id, &data[..8])
        );
        assert_eq!(
            classic_worst_case_bits(id, 12),
            classic_worst_case_bits(id, 8)
        );
    }

    #[test]
    fn crc15_matches_long_division_and_the_catalogue_check_value() {
        // CRC-15/CAN check value (reveng catalogue): ASCII "123456789" → 0x059E.
        let mut bits = [false; WIRE];
        let mut len = 0;
        for &byte in b"123456789" {
            push_field(&mut bits, &mut len, byte.into(), 8);
        }
        let message = &bits[..len];
        assert_eq!(crc15_long_division(message), 0x059E);
        let word = b"123456789"
            .iter()
            .fold(0u128, |w, &byte| (w << 8) | u128::from(byte));
        assert_eq!(crc15_word(word, 72), 0x059E);
        let bytewise = b"123456789".iter().fold(0u16, |crc, &byte| {
            ((crc << 8) & 0x7FFF) ^ CRC15_TABLE[usize::from(((crc >> 7) as u8) ^ byte)]
        });
        assert_eq!(bytewise, 0x059E);
        assert_eq!(crc15_word(1, 1), CRC15_POLY);
        assert_eq!(crc15_word(0, 40), 0);
    }

    #[test]
    fn fd_8_bytes_with_brs_splits_into_32_nominal_and_112_data_bits() {
        // Id 0x000. Nominal: SOF, 11 id bits, RRS, IDE are 14 zeros → stuff
        // after zeros 5 and 10, then 4 zeros and FDF = 1, res = 0, BRS = 1:
        // 17 bits + 2 stuff + 13 trailer = 32.
        // Data: ESI = 0, DLC = 1000 leaves a run of 3 zeros; 2 more free zeros
        // close it, then every 4 free bits equal to the last stuff bit add one:
        // stuff after data bits 2, 6, …, 62 → 16 (the next would be after 66).
        // 5 + 64 + 16 + stuff count 4 + CRC-17 + 6 fixed stuff bits = 112.
        let bits = fd_worst_case_bits(std_id(0), 8, true);
        assert_eq!(
            bits,
            FdFrameBits {
                nominal_bits: 32,
                data_bits: 112
            }
        );
    }

    #[test]
    fn fd_over_16_bytes_uses_crc21_with_7_fixed_stuff_bits() {
        // 17 bytes round up to 20, DLC 1011. After BRS = 1: ESI = 0, DLC
        // 1,0,1,1 leaves a run of 2 ones; stuff after data bits 3, 7, …, 159
        // → 40. 5 + 160 + 40 + 4 + CRC-21 + 7 = 237.
        let twenty = fd_worst_case_bits(std_id(0), 17, true);
        assert_eq!(twenty, fd_worst_case_bits(std_id(0), 20, true));
        assert_eq!(twenty.data_bits, 237);
        // 16 bytes, DLC 1010: ESI, DLC leave a run of one zero; stuff after data
        // bits 4, 8, …, 128, but the one after bit 128, the last, is left out
        // → 31. 5 + 128 + 31 + 4 + CRC-17 + 6 = 191.
        assert_eq!(fd_worst_case_bits(std_id(0), 16, true).data_bits, 191);
    }

    #[test]
    fn fd_dynamic_stuff_bit_after_the_last_data_or_dlc_bit_is_left_out() {
        // 1 byte, DLC 0001: a run of one 1; 4 free ones → stuff 0, then 4 free
        // zeros would need a stuff bit after data bit 8, the last: left out.
        // 5 + 8 + 1 + 4 + 17 + 6 = 41.
        assert_eq!(fd_worst_case_bits(std_id(0), 1, true).data_bits, 41);
        // 0 bytes: BRS = 1, then ESI and DLC 0000 are five zeros ending the
        // dynamic part, so their stuff bit is left out: 5 + 4 + 17 + 6 = 32.
        assert_eq!(
            fd_worst_case_bits(std_id(0), 0, true),
            FdFrameBits {
                nominal_bits: 32,
                data_bits: 32
            }
        );
    }

    #[test]
    fn fd_worst_case_equals_brute_force_for_1_and_2_byte_payloads() {
        for raw in IDS {
            for (n, dlc) in [(1, 1), (2, 2)] {
                for brs in [false, true] {
                    let (header, header_len) = fd_header_bits(raw, dlc, brs);
                    let mut wire = [false; WIRE];
                    let len = header[..header_len]
                        .iter()
                        .fold(0, |len, &bit| send(&mut wire, len, bit, true));
                    let expected = longest(&mut wire, len, 8 * n, true) as u32 + 27 + TRAILER_BITS;
                    let bits = fd_worst_case_bits(std_id(raw), n as usize, brs);
                    assert_eq!(
                        bits.nominal_bits + bits.data_bits,
                        expected,
                        "{raw:#x} {n} {brs}"
                    );
                }
            }
        }
    }

    #[test]
    fn fd_without_brs_is_all_nominal() {
        // With BRS = 0, res, BRS and ESI are a run of 3 zeros ended by the DLC's
        // leading 1, so the stuffing and the total match the BRS frame.
        let switched = fd_worst_case_bits(std_id(0), 8, true);
        let plain = fd_worst_case_bits(std_id(0), 8, false);
        assert_eq!(plain.data_bits, 0);
        assert_eq!(
            plain.nominal_bits,
            switched.nominal_bits + switched.data_bits
        );
        for raw in IDS {
            for n in [0, 5, 12, 64] {
                assert_eq!(fd_worst_case_bits(std_id(raw), n, false).data_bits, 0);
            }
        }
    }

    #[test]
    fn fd_extended_header_has_36_nominal_bits() {
        // Id 0x1555_5555 alternates bits, so the header has no stuff bits
        // before BRS: 36 + 13 = 49 nominal bits.
        let bits = fd_worst_case_bits(ext_id(0x1555_5555), 64, true);
        assert_eq!(bits.nominal_bits, 49);
        assert!(bits.data_bits > 5 + 512 + 4 + 21 + 7);
    }

    #[test]
    fn fd_duration_adds_both_phases() {
        let bits = FdFrameBits {
            nominal_bits: 32,
            data_bits: 112,
        };
        let duration_s = bits.duration_s(500e3, 2e6);
        assert!((duration_s - 120e-6).abs() < 1e-12);
        let plain = FdFrameBits {
            nominal_bits: 144,
            data_bits: 0,
        };
        assert!((plain.duration_s(500e3, 0.0) - 288e-6).abs() < 1e-12);
    }
}
