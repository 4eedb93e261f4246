//! The `featherlift-emulator` binary's command line: a bad real-time priority is refused at once,
//! naming the range; `--help` documents it and every fault knob.

use std::process::Command;

fn emulator(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_featherlift-emulator"))
        .args(args)
        .output()
        .expect("the emulator binary runs")
}

#[test]
fn a_real_time_priority_outside_1_to_99_is_refused_naming_the_range() {
    for bad in ["0", "100", "-3", "high"] {
        let out = emulator(&["--plain", "--no-kuka", "--realtime-priority", bad]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{bad} accepted");
        assert!(
            stderr.contains("--realtime-priority") && stderr.contains("1..=99"),
            "{bad}: {stderr}"
        );
    }
    let out = emulator(&["--plain", "--no-kuka", "--realtime-priority"]);
    assert!(!out.status.success(), "a missing value accepted");
}

#[test]
fn help_documents_the_real_time_priority() {
    let out = emulator(&["--help"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("--realtime-priority <1..99>"), "{text}");
    assert!(text.contains("SCHED_FIFO"), "{text}");
}

#[test]
fn help_lists_every_fault_knob() {
    let out = emulator(&["--help"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--rsi-loss-percent",
        "--rsi-duplicate-percent",
        "--rsi-reorder-percent",
        "--rsi-stale-ipoc-percent",
        "--rsi-delay-us",
        "--rsi-jitter-us",
        "--rsi-fault-seed",
        "--netft-loss-percent",
        "--netft-duplicate-percent",
        "--netft-reorder-percent",
        "--netft-stall-after-records",
        "--netft-stall-ms",
        "--netft-saturate",
        "--netft-fault-seed",
    ] {
        assert!(text.contains(flag), "{flag} missing from --help:\n{text}");
    }
}

#[test]
fn an_unknown_flag_and_a_bad_percentage_are_refused_naming_the_flag() {
    let out = emulator(&["--plain", "--no-kuka", "--rsi-loss", "5"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--rsi-loss"));
    let out = emulator(&["--plain", "--no-kuka", "--netft-loss-percent", "lots"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--netft-loss-percent"));
}
