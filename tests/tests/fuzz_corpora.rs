//! Replays every cargo-fuzz seed corpus (`fuzz/corpus/<target>/`) through the same checks the
//! fuzz targets run (`fuzz/checks/`), as an ordinary test on stable Rust: a corpus entry that
//! breaks a parser's property fails here, without nightly or libFuzzer.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

#[path = "../../fuzz/checks/api_bodies.rs"]
mod api_bodies;
#[path = "../../fuzz/checks/rdt_record.rs"]
mod rdt_record;
#[path = "../../fuzz/checks/rob_parser.rs"]
mod rob_parser;
#[path = "../../fuzz/checks/sen_parser.rs"]
mod sen_parser;
#[path = "../../fuzz/checks/ws_messages.rs"]
mod ws_messages;

fn corpus(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/corpus")
        .join(target);
    let mut entries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.expect("a corpus entry").path())
        .filter(|path| path.is_file())
        .filter(|path| {
            !path
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with('.'))
        })
        .collect();
    entries.sort();
    entries
        .into_iter()
        .map(|path| {
            let bytes = std::fs::read(&path).expect("a readable corpus entry");
            (path, bytes)
        })
        .collect()
}

fn replay(target: &str, check: fn(&[u8])) {
    let inputs = corpus(target);
    assert!(!inputs.is_empty(), "the {target} seed corpus is empty");
    for (path, bytes) in &inputs {
        let outcome = std::panic::catch_unwind(|| check(bytes));
        assert!(
            outcome.is_ok(),
            "{target}: {} breaks the check",
            path.display()
        );
    }
    println!("{target}: {} seed inputs replayed", inputs.len());
}

#[test]
fn rob_parser_corpus() {
    replay("rob_parser", rob_parser::check);
}

#[test]
fn sen_parser_corpus() {
    replay("sen_parser", sen_parser::check);
}

#[test]
fn rdt_record_corpus() {
    replay("rdt_record", rdt_record::check);
}

#[test]
fn api_bodies_corpus() {
    replay("api_bodies", api_bodies::check);
}

#[test]
fn ws_messages_corpus() {
    replay("ws_messages", ws_messages::check);
}
