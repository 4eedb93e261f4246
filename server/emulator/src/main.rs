//! `featherlift-emulator`: plays the KUKA controller (RSI) and the ATI Net F/T box on loopback.

fn main() {
    eprintln!("featherlift-emulator: not built yet");
    std::process::exit(2);
}
