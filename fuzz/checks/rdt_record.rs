//! Fuzzes the Net F/T decoders (RDT datagram and record, request, READCALINFO response):
//! never panic; a datagram decodes to exactly len / 36 records that re-encode to the same bytes.
//!
//! The check itself, shared by the cargo-fuzz target and the corpus replay test
//! (`cargo test -p featherlift-tests --test fuzz_corpora`).

use featherlift_cell::drivers::netft::codec::{
    RECORD_BYTES, decode_calinfo_response, decode_datagram, decode_request, encode_record,
};

/// Runs one input; panics on a property violation.
#[allow(clippy::unwrap_used, clippy::expect_used)]
pub fn check(data: &[u8]) {
    let _ = decode_request(data);
    if let Ok(info) = decode_calinfo_response(data) {
        let _ = info.counts_per_unit();
    }
    let Ok(records) = decode_datagram(data) else {
        return;
    };
    let mut count = 0;
    for (record, chunk) in records.zip(data.chunks_exact(RECORD_BYTES)) {
        let mut out = [0u8; RECORD_BYTES];
        encode_record(&record, &mut out);
        assert_eq!(&out[..], chunk);
        count += 1;
    }
    assert_eq!(count, data.len() / RECORD_BYTES);
}
