//! The SDO codec on arbitrary bytes: it never panics, and what it reads
//! writes back to bytes that read the same.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use pamrig_protocol::sdo::{BlockSegment, Expedited, Initiate, SdoDecodeError, Segment};
use pamrig_protocol::{AbortCode, SdoRequest, SdoResponse};
use proptest::prelude::*;

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5D0_0301),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

fn request() -> impl Strategy<Value = SdoRequest> {
    let exp = proptest::collection::vec(any::<u8>(), 1..=4)
        .prop_map(|d| Initiate::Expedited(Expedited::new(&d).unwrap()));
    let seg = proptest::option::of(any::<u32>()).prop_map(Initiate::Segmented);
    let segment = (
        proptest::collection::vec(any::<u8>(), 0..=7),
        any::<bool>(),
        any::<bool>(),
    )
        .prop_map(|(d, t, c)| Segment::new(&d, t, c).unwrap());
    prop_oneof![
        (any::<u16>(), any::<u8>(), prop_oneof![exp, seg]).prop_map(|(index, subindex, data)| {
            SdoRequest::InitiateDownload {
                index,
                subindex,
                data,
            }
        }),
        segment.prop_map(SdoRequest::DownloadSegment),
        (any::<u16>(), any::<u8>())
            .prop_map(|(index, subindex)| SdoRequest::InitiateUpload { index, subindex }),
        any::<bool>().prop_map(|toggle| SdoRequest::UploadSegment { toggle }),
        (any::<u16>(), any::<u8>(), any::<u32>()).prop_map(|(index, subindex, c)| {
            SdoRequest::Abort {
                index,
                subindex,
                code: AbortCode(c),
            }
        }),
        (
            any::<u16>(),
            any::<u8>(),
            any::<bool>(),
            proptest::option::of(any::<u32>())
        )
            .prop_map(
                |(index, subindex, crc, size)| SdoRequest::InitiateBlockDownload {
                    index,
                    subindex,
                    crc,
                    size,
                }
            ),
        (0u8..=7, any::<u16>())
            .prop_map(|(unused, crc)| SdoRequest::EndBlockDownload { unused, crc }),
    ]
}

fn response() -> impl Strategy<Value = SdoResponse> {
    prop_oneof![
        (any::<u16>(), any::<u8>(), any::<bool>(), 1u8..=127).prop_map(
            |(index, subindex, crc, blksize)| SdoResponse::InitiateBlockDownload {
                index,
                subindex,
                crc,
                blksize,
            }
        ),
        (0u8..=127, 1u8..=127)
            .prop_map(|(ackseq, blksize)| SdoResponse::BlockAck { ackseq, blksize }),
        Just(SdoResponse::EndBlockDownload),
    ]
}

proptest! {
    #![proptest_config(config(50_000))]

    #[test]
    fn any_eight_bytes_read_as_request_and_response_or_are_refused_and_reads_are_stable(
        bytes in any::<[u8; 8]>(),
    ) {
        match SdoRequest::from_bytes(&bytes) {
            Ok(r) => prop_assert_eq!(SdoRequest::from_bytes(&r.to_bytes()), Ok(r)),
            // Block upload and the reserved specifier.
            Err(SdoDecodeError::UnsupportedCommand(cs)) => prop_assert!(cs == 5 || cs == 7),
            Err(e) => prop_assert!(false, "{e}"),
        }
        match SdoResponse::from_bytes(&bytes) {
            Ok(r) => prop_assert_eq!(SdoResponse::from_bytes(&r.to_bytes()), Ok(r)),
            Err(SdoDecodeError::UnsupportedCommand(cs)) => prop_assert!(cs >= 6),
            // Only block download responses have fields to refuse.
            Err(_) => prop_assert_eq!(bytes[0] >> 5, 5),
        }
        match BlockSegment::from_bytes(&bytes) {
            Ok(s) => prop_assert_eq!(s.to_bytes(), bytes),
            Err(e) => prop_assert_eq!(
                (e, bytes[0] & 0x7F),
                (SdoDecodeError::SequenceNumber(0), 0)
            ),
        }
    }

    #[test]
    fn every_block_response_survives_its_bytes(r in response()) {
        prop_assert_eq!(SdoResponse::from_bytes(&r.to_bytes()), Ok(r));
    }

    #[test]
    fn every_request_survives_its_bytes(r in request()) {
        prop_assert_eq!(SdoRequest::from_bytes(&r.to_bytes()), Ok(r));
    }
}

#[test]
fn an_expedited_request_without_size_carries_four_bytes() {
    // e = 1, s = 0: CiA 301 leaves the size unspecified; all four bytes count.
    let r = SdoRequest::from_bytes(&[0x22, 0x00, 0x20, 0x01, 1, 2, 3, 4]).unwrap();
    let SdoRequest::InitiateDownload {
        data: Initiate::Expedited(e),
        ..
    } = r
    else {
        panic!("{r:?}")
    };
    assert_eq!(e.as_bytes(), &[1, 2, 3, 4]);
}
