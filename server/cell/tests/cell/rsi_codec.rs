//! Golden `<Rob>`/`<Sen>` packets in the styles of several controller generations and of the
//! public simulators (tests/fixtures/rsi), checked field by field, each parsed repeatedly; the
//! encoder reproduces the golden replies byte for byte; round trips; arbitrary bytes never panic.

use featherlift_cell::drivers::rsi::codec::{
    RobStyle, RsiCodecError, SenLayout, decode_rob, decode_sen, encode_rob, encode_sen,
};
use featherlift_cell::drivers::rsi::{CorrectionSpace, RobFrame, RsiTags, SenReply};
use featherlift_core::frames::KukaFrame;
use proptest::prelude::*;

fn fixture(name: &str) -> Vec<u8> {
    let path = format!(
        "{}/../../tests/fixtures/rsi/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// Parses `name` five times and checks every parse gives the same frame.
fn parse(name: &str) -> RobFrame {
    let bytes = fixture(name);
    let first = decode_rob(&bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
    for _ in 0..4 {
        assert_eq!(decode_rob(&bytes), Ok(first), "{name} parsed differently");
    }
    first
}

fn frame(v: [f64; 6]) -> KukaFrame {
    KukaFrame {
        x_mm: v[0],
        y_mm: v[1],
        z_mm: v[2],
        a_deg: v[3],
        b_deg: v[4],
        c_deg: v[5],
    }
}

#[test]
fn kss87_sdk_compact_style() {
    let f = parse("kss87_sdk_compact.xml");
    assert_eq!(f.ipoc, 4_208_637_172);
    assert_eq!(
        f.measured_pose,
        Some(frame([1200.5, 0.0, 1650.2, 0.0, 90.0, 0.0]))
    );
    assert_eq!(f.setpoint_pose, None);
    assert_eq!(
        f.measured_axes_deg,
        Some([0.0, -90.0, 90.0, 0.0, 90.0, 0.0])
    );
    assert_eq!(f.setpoint_axes_deg, None);
    assert_eq!(f.delay, Some(0));
}

#[test]
fn krc4_rosi_compact_style() {
    let f = parse("krc4_rosi_compact.xml");
    assert_eq!(f.ipoc, 123_645_634_563);
    assert_eq!(
        f.measured_pose,
        Some(frame([845.1234, -12.5, 1404.0, 179.9, -0.5, -179.25]))
    );
    assert_eq!(
        f.setpoint_pose,
        Some(frame([845.0, -12.5, 1404.0, 180.0, -0.5, -179.25]))
    );
    assert_eq!(
        f.measured_axes_deg,
        Some([-1.25, -92.0, 88.75, 0.1, 93.25, -45.0])
    );
    assert_eq!(
        f.setpoint_axes_deg,
        Some([-1.0, -92.0, 88.75, 0.0, 93.25, -45.0])
    );
    assert_eq!(f.delay, Some(3));
}

#[test]
fn fzi_pretty_style_with_feedback_elements() {
    let f = parse("fzi_pretty.xml");
    assert_eq!(f.ipoc, 123_645_634_563);
    assert_eq!(
        f.measured_pose,
        Some(frame([500.0, 100.25, 900.5, 10.0, 20.0, 30.0]))
    );
    assert_eq!(
        f.setpoint_pose,
        Some(frame([500.0, 100.0, 900.5, 10.0, 20.0, 30.0]))
    );
    assert_eq!(
        f.measured_axes_deg,
        Some([1.0, -80.0, 70.0, 2.0, 45.0, 3.0])
    );
    assert_eq!(
        f.setpoint_axes_deg,
        Some([1.0, -80.0, 70.0, 2.0, 45.0, 3.0])
    );
    assert_eq!(f.delay, Some(0));
}

#[test]
fn simulator_style_reordered_with_declaration_comment_and_spaces() {
    let f = parse("ros_simulator_reordered.xml");
    assert_eq!(f.ipoc, 987_654);
    assert_eq!(f.measured_axes_deg, Some([1.5, 2.5, 3.5, 4.5, 5.5, 6.5]));
    assert_eq!(f.setpoint_axes_deg, Some([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]));
    assert_eq!(f.measured_pose, Some(frame([0.0; 6])));
    assert_eq!(f.delay, None);
}

#[test]
fn cartesian_example_with_unknown_elements() {
    let f = parse("rsipi_cartesian_extra.xml");
    assert_eq!(f.ipoc, 1);
    assert_eq!(f.delay, Some(12));
    assert_eq!(
        f.measured_pose,
        Some(frame([1000.0, 0.0, 1500.0, 0.0, 90.0, 0.0]))
    );
    assert_eq!(
        f.measured_axes_deg,
        Some([10.0, -100.0, 110.0, 0.0, 80.0, 0.0])
    );
}

#[test]
fn empty_first_frame_of_old_rsi_is_refused_for_lack_of_ipoc() {
    assert_eq!(
        decode_rob(&fixture("rsi23_empty_first.xml")),
        Err(RsiCodecError::MissingIpoc)
    );
}

#[test]
fn broken_packets_give_precise_errors() {
    let cases: [(&[u8], RsiCodecError); 6] = [
        (
            b"<Sen Type=\"x\"><IPOC>1</IPOC></Sen>",
            RsiCodecError::WrongRoot { expected: "Rob" },
        ),
        (b"<Rob><IPOC>1</IPOC>", RsiCodecError::Truncated),
        (
            b"<Rob><IPOC>-1</IPOC></Rob>",
            RsiCodecError::BadNumber {
                element: "IPOC",
                attribute: "text",
            },
        ),
        (
            b"<Rob><AIPos A1=\"1\" A2=\"2\" A3=\"3\" A4=\"4\" A5=\"5\"/><IPOC>1</IPOC></Rob>",
            RsiCodecError::MissingAttribute {
                element: "AIPos",
                attribute: "A6",
            },
        ),
        (
            b"<Rob><RIst X=\"nan\" Y=\"0\" Z=\"0\" A=\"0\" B=\"0\" C=\"0\"/><IPOC>1</IPOC></Rob>",
            RsiCodecError::BadNumber {
                element: "RIst",
                attribute: "X",
            },
        ),
        (
            b"<Rob><Delay D=\"x\"/><IPOC>1</IPOC></Rob>",
            RsiCodecError::BadNumber {
                element: "Delay",
                attribute: "D",
            },
        ),
    ];
    for (bytes, expected) in cases {
        assert_eq!(
            decode_rob(bytes),
            Err(expected),
            "{}",
            String::from_utf8_lossy(bytes)
        );
    }
    assert!(matches!(
        decode_rob(&[0xff, 0xfe]),
        Err(RsiCodecError::NotUtf8 { .. })
    ));
    assert!(matches!(
        decode_rob(b"<Rob><IPOC>1</IPOC></Rob><Rob/>"),
        Err(RsiCodecError::Xml { .. })
    ));
}

fn joint_layout(tags: &RsiTags) -> SenLayout<'_> {
    SenLayout {
        tags,
        space: CorrectionSpace::Joint,
        decimals: 6,
    }
}

#[test]
fn encoder_reproduces_golden_replies() {
    let tags = RsiTags::default();
    let mut buf = [0u8; 512];
    let reply = SenReply {
        ipoc: 4_208_637_172,
        correction: [0.01, 0.0, 0.0, 0.0, 0.0, 0.0],
        stop: false,
    };
    let n = encode_sen(&reply, &joint_layout(&tags), &mut buf).unwrap();
    assert_eq!(&buf[..n], &fixture("sen_joint.xml")[..]);

    let stop = SenReply {
        ipoc: u64::MAX,
        correction: [0.0; 6],
        stop: true,
    };
    let n = encode_sen(&stop, &joint_layout(&tags), &mut buf).unwrap();
    assert_eq!(&buf[..n], &fixture("sen_stop_max_ipoc.xml")[..]);

    let kroshu = RsiTags {
        sen_type: "KROSHU".into(),
        stop: None,
        ..RsiTags::default()
    };
    let layout = SenLayout {
        tags: &kroshu,
        space: CorrectionSpace::Cartesian,
        decimals: 6,
    };
    let cart = SenReply {
        ipoc: 123_645_634_563,
        correction: [1.5, -0.25, 0.0, 0.1, 0.0, -0.1],
        stop: false,
    };
    let n = encode_sen(&cart, &layout, &mut buf).unwrap();
    assert_eq!(&buf[..n], &fixture("sen_cartesian_nostop.xml")[..]);
}

#[test]
fn golden_replies_decode_on_the_controller_side() {
    let tags = RsiTags::default();
    let s = decode_sen(&fixture("sen_joint.xml"), &joint_layout(&tags)).unwrap();
    assert_eq!(s.ipoc, 4_208_637_172);
    assert_eq!(s.correction, Some([0.01, 0.0, 0.0, 0.0, 0.0, 0.0]));
    assert_eq!(s.stop, Some(false));
    let s = decode_sen(&fixture("sen_stop_max_ipoc.xml"), &joint_layout(&tags)).unwrap();
    assert_eq!((s.ipoc, s.stop), (u64::MAX, Some(true)));
}

#[test]
fn encoder_refuses_non_finite_and_small_buffers() {
    let tags = RsiTags::default();
    let reply = SenReply {
        ipoc: 1,
        correction: [0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0],
        stop: false,
    };
    let mut buf = [0u8; 512];
    assert_eq!(
        encode_sen(&reply, &joint_layout(&tags), &mut buf),
        Err(RsiCodecError::NotFinite { index: 1 })
    );
    let ok = SenReply {
        correction: [0.0; 6],
        ..reply
    };
    let mut small = [0u8; 20];
    assert_eq!(
        encode_sen(&ok, &joint_layout(&tags), &mut small),
        Err(RsiCodecError::BufferTooSmall { capacity: 20 })
    );
}

fn finite() -> impl Strategy<Value = f64> {
    -1.0e4..1.0e4f64
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        let _ = decode_rob(&bytes);
        let tags = RsiTags::default();
        let _ = decode_sen(&bytes, &joint_layout(&tags));
    }

    #[test]
    fn arbitrary_xml_like_text_never_panics(text in "[<>/=\" a-zA-Z0-9.\\-]{0,200}") {
        let _ = decode_rob(text.as_bytes());
        let _ = decode_rob(format!("<Rob>{text}<IPOC>1</IPOC></Rob>").as_bytes());
    }

    #[test]
    fn rob_round_trips_in_both_styles(
        axes in proptest::array::uniform6(finite()),
        pose in proptest::array::uniform6(finite()),
        ipoc in any::<u64>(),
        delay in any::<u64>(),
        simulator in any::<bool>(),
    ) {
        let f = RobFrame {
            ipoc,
            measured_pose: Some(frame(pose)),
            setpoint_pose: None,
            measured_axes_deg: Some(axes),
            setpoint_axes_deg: Some(axes),
            delay: Some(delay),
        };
        let style = RobStyle { decimals: 12, upper_case_type: simulator, pretty: simulator };
        let mut buf = [0u8; 2048];
        let n = encode_rob(&f, &style, &mut buf).unwrap();
        let back = decode_rob(&buf[..n]).unwrap();
        prop_assert_eq!(back.ipoc, ipoc);
        prop_assert_eq!(back.delay, Some(delay));
        for (a, b) in back.measured_axes_deg.unwrap().iter().zip(axes.iter()) {
            prop_assert!((a - b).abs() < 1e-9);
        }
        prop_assert!((back.measured_pose.unwrap().c_deg - pose[5]).abs() < 1e-9);
    }

    #[test]
    fn sen_round_trips(correction in proptest::array::uniform6(finite()), ipoc in any::<u64>(), stop in any::<bool>()) {
        let tags = RsiTags::default();
        let layout = SenLayout { tags: &tags, space: CorrectionSpace::Cartesian, decimals: 9 };
        let mut buf = [0u8; 1024];
        let n = encode_sen(&SenReply { ipoc, correction, stop }, &layout, &mut buf).unwrap();
        let back = decode_sen(&buf[..n], &layout).unwrap();
        prop_assert_eq!(back.ipoc, ipoc);
        prop_assert_eq!(back.stop, Some(stop));
        for (a, b) in back.correction.unwrap().iter().zip(correction.iter()) {
            prop_assert!((a - b).abs() < 1e-8);
        }
    }
}
