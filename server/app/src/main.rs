//! `featherlift`: the server binary.

fn main() {
    eprintln!("featherlift: the server is not built yet");
    std::process::exit(2);
}
