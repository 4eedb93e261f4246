//! Bytes ⇄ Net F/T messages, without I/O and without allocation: the 8-byte RDT request, the
//! 36-byte big-endian RDT record (one or several per datagram), and the TCP port 49151
//! READCALINFO request (20 bytes) and response (24 bytes) with its unit codes.

use super::types::{CountsPerUnit, RdtRecord};

/// Every request and TCP response starts with this header.
pub const HEADER: u16 = 0x1234;
/// Size of one RDT record.
pub const RECORD_BYTES: usize = 36;
/// Size of an RDT request.
pub const REQUEST_BYTES: usize = 8;
/// Size of a TCP command.
pub const TCP_COMMAND_BYTES: usize = 20;
/// Size of the READCALINFO response.
pub const CALINFO_RESPONSE_BYTES: usize = 24;

/// RDT command codes (Net F/T manual, table 10.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RdtCommand {
    /// 0x0000: stop streaming.
    Stop,
    /// 0x0002: start high-speed real-time streaming.
    StartRealTime,
    /// 0x0003: start high-speed buffered streaming (several records per datagram).
    StartBuffered,
    /// 0x0004: start multi-unit streaming.
    StartMultiUnit,
    /// 0x0041: reset the threshold latch.
    ResetThresholdLatch,
    /// 0x0042: set the sensor's own bias (tare).
    SetBias,
}

impl RdtCommand {
    /// The wire code.
    pub fn code(self) -> u16 {
        match self {
            Self::Stop => 0x0000,
            Self::StartRealTime => 0x0002,
            Self::StartBuffered => 0x0003,
            Self::StartMultiUnit => 0x0004,
            Self::ResetThresholdLatch => 0x0041,
            Self::SetBias => 0x0042,
        }
    }

    /// The command of a wire code (Axia's 0x0001 single-block start reads as real-time).
    pub fn from_code(code: u16) -> Option<Self> {
        Some(match code {
            0x0000 => Self::Stop,
            0x0001 | 0x0002 => Self::StartRealTime,
            0x0003 => Self::StartBuffered,
            0x0004 => Self::StartMultiUnit,
            0x0041 => Self::ResetThresholdLatch,
            0x0042 => Self::SetBias,
            _ => return None,
        })
    }
}

/// Why bytes did not decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum NetFtCodecError {
    /// The length is wrong.
    #[error("{what} has {len} bytes, expected {expected}")]
    Length {
        /// What was decoded.
        what: &'static str,
        /// Its length.
        len: usize,
        /// What is allowed.
        expected: &'static str,
    },
    /// The header is not 0x1234.
    #[error("header is {found:#06x}, expected 0x1234")]
    Header {
        /// The header found.
        found: u16,
    },
    /// An unknown command code.
    #[error("unknown RDT command {code:#06x}")]
    UnknownCommand {
        /// The code.
        code: u16,
    },
    /// A unit code outside the table.
    #[error("unknown {what} unit code {code}")]
    UnknownUnit {
        /// force or torque.
        what: &'static str,
        /// The code.
        code: u8,
    },
    /// Counts per unit of zero.
    #[error("counts per {what} is zero")]
    ZeroScale {
        /// force or torque.
        what: &'static str,
    },
}

fn be_u16(b: &[u8], at: usize) -> u16 {
    u16::from_be_bytes([b[at], b[at + 1]])
}

fn be_u32(b: &[u8], at: usize) -> u32 {
    u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// An RDT request: command and sample count (0 = until stopped), all 4 bytes big-endian.
pub fn encode_request(command: RdtCommand, sample_count: u32) -> [u8; REQUEST_BYTES] {
    let mut out = [0u8; REQUEST_BYTES];
    out[0..2].copy_from_slice(&HEADER.to_be_bytes());
    out[2..4].copy_from_slice(&command.code().to_be_bytes());
    out[4..8].copy_from_slice(&sample_count.to_be_bytes());
    out
}

/// Decodes an RDT request (the sensor's side). Extended 14-byte requests are refused.
pub fn decode_request(bytes: &[u8]) -> Result<(RdtCommand, u32), NetFtCodecError> {
    if bytes.len() != REQUEST_BYTES {
        return Err(NetFtCodecError::Length {
            what: "RDT request",
            len: bytes.len(),
            expected: "8",
        });
    }
    let header = be_u16(bytes, 0);
    if header != HEADER {
        return Err(NetFtCodecError::Header { found: header });
    }
    let code = be_u16(bytes, 2);
    let command = RdtCommand::from_code(code).ok_or(NetFtCodecError::UnknownCommand { code })?;
    Ok((command, be_u32(bytes, 4)))
}

/// Writes one record into 36 bytes.
pub fn encode_record(record: &RdtRecord, out: &mut [u8; RECORD_BYTES]) {
    out[0..4].copy_from_slice(&record.rdt_sequence.to_be_bytes());
    out[4..8].copy_from_slice(&record.ft_sequence.to_be_bytes());
    out[8..12].copy_from_slice(&record.status.to_be_bytes());
    for (i, c) in record.counts.iter().enumerate() {
        out[12 + 4 * i..16 + 4 * i].copy_from_slice(&c.to_be_bytes());
    }
}

/// Decodes one 36-byte record.
pub fn decode_record(bytes: &[u8]) -> Result<RdtRecord, NetFtCodecError> {
    if bytes.len() != RECORD_BYTES {
        return Err(NetFtCodecError::Length {
            what: "RDT record",
            len: bytes.len(),
            expected: "36",
        });
    }
    Ok(RdtRecord {
        rdt_sequence: be_u32(bytes, 0),
        ft_sequence: be_u32(bytes, 4),
        status: be_u32(bytes, 8),
        counts: std::array::from_fn(|i| be_u32(bytes, 12 + 4 * i) as i32),
    })
}

/// The records of one datagram (one, or several in buffered mode), oldest first.
pub fn decode_datagram(
    bytes: &[u8],
) -> Result<impl Iterator<Item = RdtRecord> + '_, NetFtCodecError> {
    if bytes.is_empty() || !bytes.len().is_multiple_of(RECORD_BYTES) {
        return Err(NetFtCodecError::Length {
            what: "RDT datagram",
            len: bytes.len(),
            expected: "a non-zero multiple of 36",
        });
    }
    Ok(bytes
        .chunks_exact(RECORD_BYTES)
        .filter_map(|c| decode_record(c).ok()))
}

/// The READCALINFO command (TCP 49151): command 1, 19 reserved zero bytes.
pub fn encode_calinfo_request() -> [u8; TCP_COMMAND_BYTES] {
    let mut out = [0u8; TCP_COMMAND_BYTES];
    out[0] = 1;
    out
}

/// The READCALINFO response as sent on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CalInfo {
    /// Force unit code: 1 lbf, 2 N, 3 klbf, 4 kN, 5 kgf, 6 gf.
    pub force_unit: u8,
    /// Torque unit code: 1 lbf·in, 2 lbf·ft, 3 N·m, 4 N·mm, 5 kgf·cm, 6 kN·m.
    pub torque_unit: u8,
    /// Counts per force unit.
    pub counts_per_force: u32,
    /// Counts per torque unit.
    pub counts_per_torque: u32,
    /// The 16-bit scale factors of READFT.
    pub scale_factors: [u16; 6],
}

/// Newtons per force unit code.
pub fn newtons_per_force_unit(code: u8) -> Option<f64> {
    const LBF: f64 = 4.448_221_615_260_5;
    Some(match code {
        1 => LBF,
        2 => 1.0,
        3 => 1000.0 * LBF,
        4 => 1000.0,
        5 => 9.806_65,
        6 => 0.009_806_65,
        _ => return None,
    })
}

/// Newton-metres per torque unit code.
pub fn newton_metres_per_torque_unit(code: u8) -> Option<f64> {
    const LBF_IN: f64 = 4.448_221_615_260_5 * 0.0254;
    Some(match code {
        1 => LBF_IN,
        2 => LBF_IN * 12.0,
        3 => 1.0,
        4 => 0.001,
        5 => 0.098_066_5,
        6 => 1000.0,
        _ => return None,
    })
}

impl CalInfo {
    /// Counts per N and N·m, converting the sensor's units.
    pub fn counts_per_unit(&self) -> Result<CountsPerUnit, NetFtCodecError> {
        let n = newtons_per_force_unit(self.force_unit).ok_or(NetFtCodecError::UnknownUnit {
            what: "force",
            code: self.force_unit,
        })?;
        let nm = newton_metres_per_torque_unit(self.torque_unit).ok_or(
            NetFtCodecError::UnknownUnit {
                what: "torque",
                code: self.torque_unit,
            },
        )?;
        if self.counts_per_force == 0 {
            return Err(NetFtCodecError::ZeroScale { what: "force" });
        }
        if self.counts_per_torque == 0 {
            return Err(NetFtCodecError::ZeroScale { what: "torque" });
        }
        Ok(CountsPerUnit {
            counts_per_newton: f64::from(self.counts_per_force) / n,
            counts_per_newton_metre: f64::from(self.counts_per_torque) / nm,
        })
    }
}

/// Writes a READCALINFO response (the sensor's side).
pub fn encode_calinfo_response(info: &CalInfo) -> [u8; CALINFO_RESPONSE_BYTES] {
    let mut out = [0u8; CALINFO_RESPONSE_BYTES];
    out[0..2].copy_from_slice(&HEADER.to_be_bytes());
    out[2] = info.force_unit;
    out[3] = info.torque_unit;
    out[4..8].copy_from_slice(&info.counts_per_force.to_be_bytes());
    out[8..12].copy_from_slice(&info.counts_per_torque.to_be_bytes());
    for (i, s) in info.scale_factors.iter().enumerate() {
        out[12 + 2 * i..14 + 2 * i].copy_from_slice(&s.to_be_bytes());
    }
    out
}

/// Decodes a READCALINFO response.
pub fn decode_calinfo_response(bytes: &[u8]) -> Result<CalInfo, NetFtCodecError> {
    if bytes.len() != CALINFO_RESPONSE_BYTES {
        return Err(NetFtCodecError::Length {
            what: "READCALINFO response",
            len: bytes.len(),
            expected: "24",
        });
    }
    let header = be_u16(bytes, 0);
    if header != HEADER {
        return Err(NetFtCodecError::Header { found: header });
    }
    Ok(CalInfo {
        force_unit: bytes[2],
        torque_unit: bytes[3],
        counts_per_force: be_u32(bytes, 4),
        counts_per_torque: be_u32(bytes, 8),
        scale_factors: std::array::from_fn(|i| be_u16(bytes, 12 + 2 * i)),
    })
}
