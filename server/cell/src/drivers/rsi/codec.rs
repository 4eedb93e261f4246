//! Bytes ⇄ RSI messages, both directions, without I/O and without heap allocation.
//!
//! - [`decode_rob`]: a `<Rob>` datagram → [`RobFrame`] (driver side). Reads `RIst`, `RSol`,
//!   `AIPos`, `ASPos`, `Delay` and `IPOC`; `Type`/`TYPE`, whitespace, order and unknown elements
//!   are tolerated; `IPOC` is required; every number must be finite.
//! - [`encode_sen`]: a [`SenReply`] → `<Sen>` bytes in a caller's buffer (driver side), with the
//!   configured tag names: `<Sen Type=".."><Stop>0</Stop><AK A1=".." …/><IPOC>n</IPOC></Sen>`.
//! - [`decode_sen`] and [`encode_rob`] (in `controller_side`, re-exported here): the controller's
//!   side of the same, for the emulator and the fuzz targets.
//!
//! Values stay in KUKA units (mm, degrees) here; the session converts to SI.

use super::types::{CorrectionSpace, RobFrame, RsiTags, SenReply};
use super::xml::{Visitor, walk};
use featherlift_core::frames::KukaFrame;
use std::io::Write;

/// Attribute names of a Cartesian element (`RIst`, `RSol`, `RKorr`).
pub const POSE_ATTRIBUTES: [&str; 6] = ["X", "Y", "Z", "A", "B", "C"];
/// Attribute names of an axis element (`AIPos`, `ASPos`, `AK`).
pub const AXIS_ATTRIBUTES: [&str; 6] = ["A1", "A2", "A3", "A4", "A5", "A6"];

/// Why a datagram could not be decoded or a message not encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RsiCodecError {
    /// The datagram is not UTF-8.
    #[error("datagram is not UTF-8 (invalid byte at offset {offset})")]
    NotUtf8 {
        /// First invalid byte.
        offset: usize,
    },
    /// The datagram is not well-formed XML.
    #[error("datagram is not well-formed XML (near column {offset})")]
    Xml {
        /// Where the tokenizer gave up.
        offset: usize,
    },
    /// The root element is not the expected one.
    #[error("root element is not <{expected}>")]
    WrongRoot {
        /// `Rob` or `Sen`.
        expected: &'static str,
    },
    /// The document ended before its root element was closed.
    #[error("datagram ends before the root element is closed")]
    Truncated,
    /// Elements nest deeper than RSI messages do.
    #[error("elements nest deeper than {max} levels")]
    TooDeep {
        /// The limit.
        max: u32,
    },
    /// `<IPOC>` is missing.
    #[error("no <IPOC> element")]
    MissingIpoc,
    /// A known element lacks one of its attributes.
    #[error("<{element}> lacks attribute {attribute}")]
    MissingAttribute {
        /// Element name.
        element: &'static str,
        /// Attribute name.
        attribute: &'static str,
    },
    /// A value is not a number, or not a finite one.
    #[error("<{element}> {attribute} is not a finite number")]
    BadNumber {
        /// Element name.
        element: &'static str,
        /// Attribute name, or `text` for element content.
        attribute: &'static str,
    },
    /// A value to encode is not finite.
    #[error("correction {index} is not finite")]
    NotFinite {
        /// Index 0..6 of the value.
        index: usize,
    },
    /// The output buffer is too small.
    #[error("output buffer of {capacity} bytes is too small")]
    BufferTooSmall {
        /// Its size.
        capacity: usize,
    },
}

// Slots of the `<Rob>` children the driver reads.
const RIST: usize = 0;
const RSOL: usize = 1;
const AIPOS: usize = 2;
const ASPOS: usize = 3;
const DELAY: usize = 4;
const IPOC: usize = 5;
const ROB_CHILDREN: [&str; 6] = ["RIst", "RSol", "AIPos", "ASPos", "Delay", "IPOC"];

/// Decoding state of one `<Rob>`: six values and a mask per six-valued element.
struct RobVisitor {
    values: [[f64; 6]; 4],
    masks: [u8; 4],
    seen: [bool; 4],
    delay: Option<u64>,
    ipoc: Option<u64>,
}

impl Visitor for RobVisitor {
    fn child(&mut self, name: &str) -> Option<usize> {
        let slot = ROB_CHILDREN.iter().position(|c| *c == name)?;
        if slot < 4 {
            self.masks[slot] = 0;
            self.seen[slot] = true;
        }
        Some(slot)
    }

    fn attribute(&mut self, slot: usize, name: &str, value: &str) -> Result<(), RsiCodecError> {
        let element = ROB_CHILDREN[slot];
        let names: &[&'static str; 6] = match slot {
            RIST | RSOL => &POSE_ATTRIBUTES,
            AIPOS | ASPOS => &AXIS_ATTRIBUTES,
            DELAY if name == "D" => {
                self.delay = Some(parse_u64(value, element, "D")?);
                return Ok(());
            }
            _ => return Ok(()),
        };
        if let Some(i) = names.iter().position(|n| *n == name) {
            self.values[slot][i] = parse_f64(value, element, names[i])?;
            self.masks[slot] |= 1 << i;
        }
        Ok(())
    }

    fn child_attributes_done(&mut self, slot: usize) -> Result<(), RsiCodecError> {
        let names = match slot {
            RIST | RSOL => &POSE_ATTRIBUTES,
            AIPOS | ASPOS => &AXIS_ATTRIBUTES,
            _ => return Ok(()),
        };
        check_complete(self.masks[slot], ROB_CHILDREN[slot], names)
    }

    fn text(&mut self, slot: usize, text: &str) -> Result<(), RsiCodecError> {
        if slot == IPOC && !text.trim().is_empty() {
            self.ipoc = Some(parse_u64(text, "IPOC", "text")?);
        }
        Ok(())
    }
}

pub(super) fn check_complete(
    mask: u8,
    element: &'static str,
    names: &[&'static str; 6],
) -> Result<(), RsiCodecError> {
    match (0..6).find(|i| mask & (1 << i) == 0) {
        Some(i) => Err(RsiCodecError::MissingAttribute {
            element,
            attribute: names[i],
        }),
        None => Ok(()),
    }
}

pub(super) fn parse_f64(
    value: &str,
    element: &'static str,
    attribute: &'static str,
) -> Result<f64, RsiCodecError> {
    match value.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(RsiCodecError::BadNumber { element, attribute }),
    }
}

pub(super) fn parse_u64(
    value: &str,
    element: &'static str,
    attribute: &'static str,
) -> Result<u64, RsiCodecError> {
    value
        .trim()
        .parse::<u64>()
        .map_err(|_| RsiCodecError::BadNumber { element, attribute })
}

fn pose(values: &[f64; 6]) -> KukaFrame {
    KukaFrame {
        x_mm: values[0],
        y_mm: values[1],
        z_mm: values[2],
        a_deg: values[3],
        b_deg: values[4],
        c_deg: values[5],
    }
}

/// Decodes one `<Rob>` datagram. Allocation-free.
pub fn decode_rob(bytes: &[u8]) -> Result<RobFrame, RsiCodecError> {
    let mut v = RobVisitor {
        values: [[0.0; 6]; 4],
        masks: [0; 4],
        seen: [false; 4],
        delay: None,
        ipoc: None,
    };
    walk(bytes, "Rob", &mut v)?;
    let ipoc = v.ipoc.ok_or(RsiCodecError::MissingIpoc)?;
    let take = |slot: usize| v.seen[slot].then_some(v.values[slot]);
    Ok(RobFrame {
        ipoc,
        measured_pose: take(RIST).map(|a| pose(&a)),
        setpoint_pose: take(RSOL).map(|a| pose(&a)),
        measured_axes_deg: take(AIPOS),
        setpoint_axes_deg: take(ASPOS),
        delay: v.delay,
    })
}

/// The layout of a `<Sen>` reply: element names and number format.
#[derive(Debug, Clone, Copy)]
pub struct SenLayout<'a> {
    /// Tag names from the ETHERNET config.
    pub tags: &'a RsiTags,
    /// Joint (`AK` A1..A6) or Cartesian (`RKorr` X..C).
    pub space: CorrectionSpace,
    /// Decimals per value.
    pub decimals: usize,
}

impl SenLayout<'_> {
    pub(super) fn correction(&self) -> (&str, &[&'static str; 6]) {
        match self.space {
            CorrectionSpace::Joint => (&self.tags.joint_correction, &AXIS_ATTRIBUTES),
            CorrectionSpace::Cartesian => (&self.tags.cartesian_correction, &POSE_ATTRIBUTES),
        }
    }
}

/// Writes `reply` as a compact `<Sen>` into `out`; returns the length. Allocation-free.
pub fn encode_sen(
    reply: &SenReply,
    layout: &SenLayout<'_>,
    out: &mut [u8],
) -> Result<usize, RsiCodecError> {
    if let Some(index) = reply.correction.iter().position(|v| !v.is_finite()) {
        return Err(RsiCodecError::NotFinite { index });
    }
    let capacity = out.len();
    let mut w = std::io::Cursor::new(out);
    let (tag, names) = layout.correction();
    let d = layout.decimals;
    let result = (|| -> std::io::Result<()> {
        write!(w, "<Sen Type=\"{}\">", layout.tags.sen_type)?;
        if let Some(stop) = &layout.tags.stop {
            write!(w, "<{stop}>{}</{stop}>", u8::from(reply.stop))?;
        }
        write!(w, "<{tag}")?;
        for (name, value) in names.iter().zip(reply.correction.iter()) {
            write!(w, " {name}=\"{value:.d$}\"")?;
        }
        write!(w, "/><IPOC>{}</IPOC></Sen>", reply.ipoc)
    })();
    result.map_err(|_| RsiCodecError::BufferTooSmall { capacity })?;
    usize::try_from(w.position()).map_err(|_| RsiCodecError::BufferTooSmall { capacity })
}

pub use super::controller_side::{RobStyle, SenFrame, decode_sen, encode_rob};
