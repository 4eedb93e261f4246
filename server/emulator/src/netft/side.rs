//! The box's non-real-time side channels, each a small std TCP server on its own thread:
//! READCALINFO on TCP (port 49151 on the real box; 20-byte command, 24-byte response) and a
//! minimal HTTP/1.0 responder serving `/netftapi2.xml` with the same calibration.

use super::config::NetFtEmulatorConfig;
use featherlift_cell::drivers::netft::codec::{
    CalInfo, TCP_COMMAND_BYTES, encode_calinfo_response,
};
use std::io::{self, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Accepts connections until `shutdown`, handing each to `serve` (errors of one client are
/// that client's problem).
pub(crate) fn accept_loop(
    listener: TcpListener,
    shutdown: Arc<AtomicBool>,
    serve: impl Fn(TcpStream) -> io::Result<()>,
) {
    if listener.set_nonblocking(true).is_err() {
        return;
    }
    while !shutdown.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => {
                let _ = stream.set_nonblocking(false);
                let _ = stream.set_read_timeout(Some(Duration::from_secs(2)));
                let _ = serve(stream);
            }
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    }
}

fn calinfo(config: &NetFtEmulatorConfig) -> CalInfo {
    CalInfo {
        force_unit: config.force_unit,
        torque_unit: config.torque_unit,
        counts_per_force: config.counts_per_force,
        counts_per_torque: config.counts_per_torque,
        scale_factors: [1; 6],
    }
}

/// One TCP client: answers READCALINFO commands until it closes.
pub(crate) fn serve_tcp(mut stream: TcpStream, config: &NetFtEmulatorConfig) -> io::Result<()> {
    let mut command = [0u8; TCP_COMMAND_BYTES];
    loop {
        stream.read_exact(&mut command)?;
        match command[0] {
            1 => stream.write_all(&encode_calinfo_response(&calinfo(config)))?,
            // WRITETRANSFORM / WRITETHRESHOLD: acknowledge with status 0.
            2 | 3 => stream.write_all(&[0x12, 0x34, command[0], 0])?,
            _ => return Ok(()),
        }
    }
}

fn unit_names(config: &NetFtEmulatorConfig) -> (&'static str, &'static str) {
    let force = match config.force_unit {
        1 => "lbf",
        3 => "klbf",
        4 => "kN",
        5 => "kgf",
        6 => "gf",
        _ => "N",
    };
    let torque = match config.torque_unit {
        1 => "lbf-in",
        2 => "lbf-ft",
        4 => "N-mm",
        5 => "kgf-cm",
        6 => "kN-m",
        _ => "N-m",
    };
    (force, torque)
}

/// The netftapi2.xml document of this box.
pub fn netftapi2_xml(config: &NetFtEmulatorConfig) -> String {
    let (fu, tu) = unit_names(config);
    format!(
        "<?xml version=\"1.0\" encoding=\"utf-8\"?>\r\n<netft>\r\n<prodname>Featherlift Net F/T emulator \
         (Omega191)</prodname>\r\n<cfgcpf>{}</cfgcpf>\r\n<cfgcpt>{}</cfgcpt>\r\n<scfgfu>{fu}</scfgfu>\r\n\
         <scfgtu>{tu}</scfgtu>\r\n<comrdtrate>{}</comrdtrate>\r\n<setbias>0;0;0;0;0;0</setbias>\r\n</netft>\r\n",
        config.counts_per_force, config.counts_per_torque, config.rate_hz
    )
}

/// One HTTP/1.0 request: `GET /netftapi2.xml` → 200 with the document; anything else → 404.
pub(crate) fn serve_http(mut stream: TcpStream, config: &NetFtEmulatorConfig) -> io::Result<()> {
    let mut request = Vec::with_capacity(512);
    let mut byte = [0u8; 1];
    while !request.ends_with(b"\r\n\r\n") && request.len() < 8192 {
        if stream.read(&mut byte)? == 0 {
            break;
        }
        request.push(byte[0]);
    }
    let line = String::from_utf8_lossy(&request);
    let mut parts = line.split_whitespace();
    let (method, path) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    let (status, body) = if method == "GET" && path.split('?').next() == Some("/netftapi2.xml") {
        ("200 OK", netftapi2_xml(config))
    } else {
        ("404 Not Found", "not found\r\n".to_owned())
    };
    let content_type = if status.starts_with("200") {
        "text/xml"
    } else {
        "text/plain"
    };
    write!(
        stream,
        "HTTP/1.0 {status}\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )?;
    stream.flush()
}
