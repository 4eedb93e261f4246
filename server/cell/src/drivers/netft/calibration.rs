//! Reading counts-per-force and counts-per-torque from the sensor, once, before streaming:
//! READCALINFO over TCP (port 49151) or `GET /netftapi2.xml` over HTTP/1.0 (a minimal std
//! client: one request, read to end of stream). Not on the real-time path; allocation is fine.

use super::codec::{
    CALINFO_RESPONSE_BYTES, NetFtCodecError, decode_calinfo_response, encode_calinfo_request,
    newton_metres_per_torque_unit, newtons_per_force_unit,
};
use super::types::CountsPerUnit;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

/// Why the calibration could not be read.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// Connecting, sending or receiving failed.
    #[error("{what} at {address}: {source}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// The sensor's address.
        address: SocketAddr,
        /// The OS error.
        source: std::io::Error,
    },
    /// The response did not decode.
    #[error("READCALINFO response from {address}: {source}")]
    Codec {
        /// The sensor's address.
        address: SocketAddr,
        /// What was wrong.
        source: NetFtCodecError,
    },
    /// The HTTP answer was not a usable netftapi2.xml.
    #[error("netftapi2.xml from {address}: {reason}")]
    Http {
        /// The sensor's address.
        address: SocketAddr,
        /// What was wrong.
        reason: String,
    },
}

const TIMEOUT: Duration = Duration::from_secs(2);

fn connect(address: SocketAddr) -> Result<TcpStream, CalibrationError> {
    let io = |what| {
        move |source| CalibrationError::Io {
            what,
            address,
            source,
        }
    };
    let stream = TcpStream::connect_timeout(&address, TIMEOUT).map_err(io("connect"))?;
    stream
        .set_read_timeout(Some(TIMEOUT))
        .map_err(io("set timeout"))?;
    stream
        .set_write_timeout(Some(TIMEOUT))
        .map_err(io("set timeout"))?;
    Ok(stream)
}

/// Sends READCALINFO to `address` (the sensor's TCP port 49151) and converts its units to SI.
pub fn read_calinfo(address: SocketAddr) -> Result<CountsPerUnit, CalibrationError> {
    let mut stream = connect(address)?;
    let io = |what| {
        move |source| CalibrationError::Io {
            what,
            address,
            source,
        }
    };
    stream
        .write_all(&encode_calinfo_request())
        .map_err(io("send READCALINFO"))?;
    let mut response = [0u8; CALINFO_RESPONSE_BYTES];
    stream
        .read_exact(&mut response)
        .map_err(io("read READCALINFO response"))?;
    decode_calinfo_response(&response)
        .and_then(|info| info.counts_per_unit())
        .map_err(|source| CalibrationError::Codec { address, source })
}

/// Fetches `/netftapi2.xml` from `address` (the sensor's HTTP port) and reads `cfgcpf`, `cfgcpt`,
/// `scfgfu` and `scfgtu`.
pub fn read_netftapi2(address: SocketAddr) -> Result<CountsPerUnit, CalibrationError> {
    let mut stream = connect(address)?;
    let io = |what| {
        move |source| CalibrationError::Io {
            what,
            address,
            source,
        }
    };
    let request = format!(
        "GET /netftapi2.xml HTTP/1.0\r\nHost: {}\r\n\r\n",
        address.ip()
    );
    stream
        .write_all(request.as_bytes())
        .map_err(io("send HTTP request"))?;
    let mut response = Vec::new();
    stream
        .take(1 << 20)
        .read_to_end(&mut response)
        .map_err(io("read HTTP response"))?;
    let http = |reason: String| CalibrationError::Http { address, reason };
    let text = String::from_utf8(response).map_err(|_| http("response is not UTF-8".to_owned()))?;
    let (head, body) = text
        .split_once("\r\n\r\n")
        .ok_or_else(|| http("no end of HTTP header".to_owned()))?;
    let status = head.lines().next().unwrap_or_default();
    if status.split_whitespace().nth(1) != Some("200") {
        return Err(http(format!("HTTP status line {status:?}, expected 200")));
    }
    parse_netftapi2(body).map_err(http)
}

/// Extracts the scale from the text of a netftapi2.xml document.
pub fn parse_netftapi2(xml: &str) -> Result<CountsPerUnit, String> {
    let mut current: Option<&str> = None;
    let (mut cpf, mut cpt, mut fu, mut tu) = (None, None, None, None);
    for token in xmlparser::Tokenizer::from(xml) {
        match token.map_err(|e| format!("not well-formed XML: {e}"))? {
            xmlparser::Token::ElementStart { local, .. } => current = Some(local.as_str()),
            xmlparser::Token::ElementEnd {
                end: xmlparser::ElementEnd::Open,
                ..
            } => {}
            xmlparser::Token::ElementEnd { .. } => current = None,
            xmlparser::Token::Text { text } => {
                let value = text.as_str().trim();
                match current {
                    Some("cfgcpf") => cpf = Some(value),
                    Some("cfgcpt") => cpt = Some(value),
                    Some("scfgfu") => fu = Some(value),
                    Some("scfgtu") => tu = Some(value),
                    _ => {}
                }
            }
            _ => {}
        }
    }
    let number = |name: &str, v: Option<&str>| -> Result<f64, String> {
        let v = v.ok_or_else(|| format!("no <{name}>"))?;
        match v.parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
            _ => Err(format!("<{name}> is {v:?}, expected a positive number")),
        }
    };
    let cpf = number("cfgcpf", cpf)?;
    let cpt = number("cfgcpt", cpt)?;
    let fu = fu.ok_or("no <scfgfu>")?;
    let tu = tu.ok_or("no <scfgtu>")?;
    let n = force_unit_code(fu)
        .and_then(newtons_per_force_unit)
        .ok_or_else(|| format!("unknown force unit {fu:?}"))?;
    let nm = torque_unit_code(tu)
        .and_then(newton_metres_per_torque_unit)
        .ok_or_else(|| format!("unknown torque unit {tu:?}"))?;
    Ok(CountsPerUnit {
        counts_per_newton: cpf / n,
        counts_per_newton_metre: cpt / nm,
    })
}

fn normalise(unit: &str) -> String {
    unit.chars()
        .filter(|c| !matches!(c, '-' | '·' | ' ' | '*' | '.'))
        .flat_map(char::to_lowercase)
        .collect()
}

/// The READCALINFO code of a force unit string (`N`, `lbf`, `kN`, …).
pub fn force_unit_code(unit: &str) -> Option<u8> {
    Some(match normalise(unit).as_str() {
        "lbf" | "lb" => 1,
        "n" => 2,
        "klbf" => 3,
        "kn" => 4,
        "kgf" | "kg" => 5,
        "gf" | "g" => 6,
        _ => return None,
    })
}

/// The READCALINFO code of a torque unit string (`Nm`, `N-m`, `lbf-in`, …).
pub fn torque_unit_code(unit: &str) -> Option<u8> {
    Some(match normalise(unit).as_str() {
        "lbfin" | "inlbf" | "inlb" => 1,
        "lbfft" | "ftlbf" | "ftlb" => 2,
        "nm" => 3,
        "nmm" => 4,
        "kgfcm" => 5,
        "knm" => 6,
        _ => return None,
    })
}
