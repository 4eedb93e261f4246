//! Golden Net F/T packets (tests/fixtures/netft, hex): requests, RDT records (one, and a buffered
//! datagram across the sequence wrap with a saturation status), the READCALINFO response and a
//! netftapi2.xml page, checked field by field and decoded repeatedly; round trips; arbitrary
//! bytes never panic.

use featherlift_cell::drivers::netft::StatusWord;
use featherlift_cell::drivers::netft::calibration::{
    force_unit_code, parse_netftapi2, torque_unit_code,
};
use featherlift_cell::drivers::netft::codec::{
    CalInfo, NetFtCodecError, RdtCommand, decode_calinfo_response, decode_datagram, decode_record,
    decode_request, encode_calinfo_request, encode_calinfo_response, encode_record, encode_request,
};
use featherlift_cell::drivers::netft::{CountsPerUnit, RdtRecord};
use proptest::prelude::*;

fn text(name: &str) -> String {
    let path = format!(
        "{}/../../tests/fixtures/netft/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn hex(name: &str) -> Vec<u8> {
    let digits: String = text(name).chars().filter(char::is_ascii_hexdigit).collect();
    (0..digits.len() / 2)
        .map(|i| u8::from_str_radix(&digits[2 * i..2 * i + 2], 16).unwrap())
        .collect()
}

#[test]
fn requests_match_the_golden_bytes() {
    let golden = [
        ("request_start_realtime.hex", RdtCommand::StartRealTime, 0),
        (
            "request_start_buffered_100.hex",
            RdtCommand::StartBuffered,
            100,
        ),
        ("request_stop.hex", RdtCommand::Stop, 0),
        ("request_bias.hex", RdtCommand::SetBias, 0),
    ];
    for (name, command, count) in golden {
        let bytes = hex(name);
        assert_eq!(
            encode_request(command, count).as_slice(),
            bytes.as_slice(),
            "{name}"
        );
        for _ in 0..3 {
            assert_eq!(decode_request(&bytes), Ok((command, count)), "{name}");
        }
    }
    assert_eq!(
        decode_request(&[0x12, 0x35, 0, 2, 0, 0, 0, 0]),
        Err(NetFtCodecError::Header { found: 0x1235 })
    );
    assert_eq!(
        decode_request(&[0x12, 0x34, 0, 9, 0, 0, 0, 0]),
        Err(NetFtCodecError::UnknownCommand { code: 9 })
    );
}

#[test]
fn realtime_record_field_by_field() {
    let bytes = hex("record_realtime.hex");
    assert_eq!(bytes.len(), 36);
    let expected = RdtRecord {
        rdt_sequence: 1,
        ft_sequence: 0x00AB_CDEF,
        status: 0,
        counts: [16, -32, 160_000, 1000, -2500, 0],
    };
    for _ in 0..5 {
        assert_eq!(decode_record(&bytes), Ok(expected));
    }
    let mut out = [0u8; 36];
    encode_record(&expected, &mut out);
    assert_eq!(out.as_slice(), bytes.as_slice());
    let scale = CountsPerUnit {
        counts_per_newton: 16.0,
        counts_per_newton_metre: 1000.0,
    };
    let w = scale.wrench(&expected.counts);
    assert_eq!(w.to_array(), [1.0, -2.0, 10_000.0, 1.0, -2.5, 0.0]);
}

#[test]
fn buffered_datagram_across_the_wrap_with_saturation() {
    let bytes = hex("records_buffered_wrap.hex");
    let records: Vec<RdtRecord> = decode_datagram(&bytes).unwrap().collect();
    assert_eq!(records.len(), 3);
    assert_eq!(
        records.iter().map(|r| r.rdt_sequence).collect::<Vec<_>>(),
        [u32::MAX, 0, 1]
    );
    assert_eq!(records[0].counts, [1, 2, 3, 4, 5, 6]);
    assert_eq!(records[1].counts, [i32::MAX, i32::MIN, 0, 0, 0, 0]);
    assert_eq!(records[2].counts, [-2, -3, -4, -5, -6, -7]);
    let status = StatusWord(records[1].status);
    assert!(status.is_saturated() && !status.is_healthy() && !status.is_warning_only());
    assert_eq!(
        status.set_bits().collect::<Vec<_>>(),
        ["error summary", "transducer saturation or A/D error"]
    );
    assert!(StatusWord(0x8001_0000).is_warning_only());
    assert!(decode_datagram(&bytes[..35]).is_err());
    assert!(decode_datagram(&[]).is_err());
}

#[test]
fn calinfo_response_and_units() {
    let bytes = hex("calinfo_response.hex");
    let info = decode_calinfo_response(&bytes).unwrap();
    assert_eq!(
        info,
        CalInfo {
            force_unit: 2,
            torque_unit: 3,
            counts_per_force: 16,
            counts_per_torque: 1000,
            scale_factors: [1, 2, 3, 4, 5, 6]
        }
    );
    assert_eq!(encode_calinfo_response(&info).as_slice(), bytes.as_slice());
    assert_eq!(
        info.counts_per_unit().unwrap(),
        CountsPerUnit {
            counts_per_newton: 16.0,
            counts_per_newton_metre: 1000.0
        }
    );
    let request = encode_calinfo_request();
    assert_eq!(
        (
            request.len(),
            request[0],
            request[1..].iter().all(|b| *b == 0)
        ),
        (20, 1, true)
    );
    // lbf and lbf-in: 1 lbf = 4.448 N, so counts per N are fewer than counts per lbf.
    let imperial = CalInfo {
        force_unit: 1,
        torque_unit: 1,
        ..info
    }
    .counts_per_unit()
    .unwrap();
    assert!((imperial.counts_per_newton - 16.0 / 4.448_221_615_260_5).abs() < 1e-12);
    assert!((imperial.counts_per_newton_metre - 1000.0 / 0.112_984_829_027_616_7).abs() < 1e-6);
    assert!(
        CalInfo {
            force_unit: 9,
            ..info
        }
        .counts_per_unit()
        .is_err()
    );
    assert!(
        CalInfo {
            counts_per_force: 0,
            ..info
        }
        .counts_per_unit()
        .is_err()
    );
}

#[test]
fn netftapi2_page() {
    let scale = parse_netftapi2(&text("netftapi2.xml")).unwrap();
    assert_eq!(
        scale,
        CountsPerUnit {
            counts_per_newton: 16.0,
            counts_per_newton_metre: 1000.0
        }
    );
    assert_eq!(
        (
            force_unit_code("N"),
            torque_unit_code("N-m"),
            torque_unit_code("Nm")
        ),
        (Some(2), Some(3), Some(3))
    );
    assert_eq!(
        (force_unit_code("lbf"), torque_unit_code("lbf-in")),
        (Some(1), Some(1))
    );
    let missing = text("netftapi2.xml").replace("<cfgcpt>1000</cfgcpt>", "");
    assert_eq!(parse_netftapi2(&missing), Err("no <cfgcpt>".to_owned()));
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = decode_request(&bytes);
        let _ = decode_record(&bytes);
        if let Ok(records) = decode_datagram(&bytes) {
            prop_assert_eq!(records.count(), bytes.len() / 36);
        }
        let _ = decode_calinfo_response(&bytes);
        let _ = parse_netftapi2(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn records_round_trip(seq in any::<u32>(), ft in any::<u32>(), status in any::<u32>(), counts in proptest::array::uniform6(any::<i32>())) {
        let r = RdtRecord { rdt_sequence: seq, ft_sequence: ft, status, counts };
        let mut out = [0u8; 36];
        encode_record(&r, &mut out);
        prop_assert_eq!(decode_record(&out), Ok(r));
    }
}
