//! Fuzz the SDO codec: any 8 bytes as a request, as a response and as a
//! block download segment.
//!
//! A frame that reads must write back to bytes that read the same.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pamrig_protocol::sdo::BlockSegment;
use pamrig_protocol::{SdoRequest, SdoResponse};

fuzz_target!(|input: &[u8]| {
    let Some((bytes, _)) = input.split_first_chunk::<8>() else {
        return;
    };
    if let Ok(request) = SdoRequest::from_bytes(bytes) {
        assert_eq!(SdoRequest::from_bytes(&request.to_bytes()), Ok(request));
    }
    if let Ok(response) = SdoResponse::from_bytes(bytes) {
        assert_eq!(SdoResponse::from_bytes(&response.to_bytes()), Ok(response));
    }
    if let Ok(segment) = BlockSegment::from_bytes(bytes) {
        assert_eq!(&segment.to_bytes(), bytes);
    }
});
