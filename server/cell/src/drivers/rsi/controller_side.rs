//! The controller's side of the RSI codec: decoding `<Sen>` replies and encoding `<Rob>`
//! datagrams, for the emulated KUKA controller (and the fuzz targets). Same tolerant,
//! allocation-free XML walk as the driver's side; re-exported from [`super::codec`].

use super::codec::{
    AXIS_ATTRIBUTES, POSE_ATTRIBUTES, RsiCodecError, SenLayout, check_complete, parse_f64,
    parse_u64,
};
use super::types::RobFrame;
use super::xml::{Visitor, walk};
use featherlift_core::frames::KukaFrame;
use std::io::Write;

/// One decoded `<Sen>` (controller side).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SenFrame {
    /// The echoed IPOC.
    pub ipoc: u64,
    /// The correction element's six values, if present.
    pub correction: Option<[f64; 6]>,
    /// The stop element's value, if present.
    pub stop: Option<bool>,
}

struct SenVisitor<'a> {
    layout: &'a SenLayout<'a>,
    values: [f64; 6],
    mask: u8,
    seen_correction: bool,
    stop: Option<bool>,
    ipoc: Option<u64>,
}

const SEN_CORRECTION: usize = 0;
const SEN_STOP: usize = 1;
const SEN_IPOC: usize = 2;

impl Visitor for SenVisitor<'_> {
    fn child(&mut self, name: &str) -> Option<usize> {
        if name == self.layout.correction().0 {
            self.seen_correction = true;
            self.mask = 0;
            Some(SEN_CORRECTION)
        } else if self.layout.tags.stop.as_deref() == Some(name) {
            Some(SEN_STOP)
        } else {
            (name == "IPOC").then_some(SEN_IPOC)
        }
    }
    fn attribute(&mut self, slot: usize, name: &str, value: &str) -> Result<(), RsiCodecError> {
        let names = self.layout.correction().1;
        if slot == SEN_CORRECTION
            && let Some(i) = names.iter().position(|n| *n == name)
        {
            self.values[i] = parse_f64(value, "correction", names[i])?;
            self.mask |= 1 << i;
        }
        Ok(())
    }
    fn child_attributes_done(&mut self, slot: usize) -> Result<(), RsiCodecError> {
        if slot == SEN_CORRECTION {
            check_complete(self.mask, "correction", self.layout.correction().1)?;
        }
        Ok(())
    }
    fn text(&mut self, slot: usize, text: &str) -> Result<(), RsiCodecError> {
        let text = text.trim();
        match slot {
            SEN_STOP if !text.is_empty() => {
                self.stop = Some(match text {
                    "1" | "TRUE" | "true" => true,
                    "0" | "FALSE" | "false" => false,
                    _ => {
                        return Err(RsiCodecError::BadNumber {
                            element: "Stop",
                            attribute: "text",
                        });
                    }
                });
            }
            SEN_IPOC if !text.is_empty() => self.ipoc = Some(parse_u64(text, "IPOC", "text")?),
            _ => {}
        }
        Ok(())
    }
}

/// Decodes one `<Sen>` with the given layout (controller side). Allocation-free.
pub fn decode_sen(bytes: &[u8], layout: &SenLayout<'_>) -> Result<SenFrame, RsiCodecError> {
    let mut v = SenVisitor {
        layout,
        values: [0.0; 6],
        mask: 0,
        seen_correction: false,
        stop: None,
        ipoc: None,
    };
    walk(bytes, "Sen", &mut v)?;
    Ok(SenFrame {
        ipoc: v.ipoc.ok_or(RsiCodecError::MissingIpoc)?,
        correction: v.seen_correction.then_some(v.values),
        stop: v.stop,
    })
}

/// How the emulated controller writes `<Rob>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RobStyle {
    /// Decimals per value (the ETHERNET object's `Precision`).
    pub decimals: usize,
    /// `TYPE="KUKA"` as the public simulators write, instead of the controller's `Type="KUKA"`.
    pub upper_case_type: bool,
    /// Newlines and indentation between elements (simulator style) instead of compact.
    pub pretty: bool,
}

/// Writes `frame` as a `<Rob>` into `out` (controller side); returns the length.
pub fn encode_rob(
    frame: &RobFrame,
    style: &RobStyle,
    out: &mut [u8],
) -> Result<usize, RsiCodecError> {
    let capacity = out.len();
    let mut w = std::io::Cursor::new(out);
    let d = style.decimals;
    let sep = if style.pretty { "\n  " } else { "" };
    let six = |w: &mut std::io::Cursor<&mut [u8]>, tag: &str, names: &[&str; 6], v: &[f64; 6]| {
        write!(w, "{sep}<{tag}")?;
        for (n, x) in names.iter().zip(v.iter()) {
            write!(w, " {n}=\"{x:.d$}\"")?;
        }
        write!(w, "{}/>", if style.pretty { " " } else { "" })
    };
    let result = (|| -> std::io::Result<()> {
        let type_attr = if style.upper_case_type {
            "TYPE"
        } else {
            "Type"
        };
        write!(w, "<Rob {type_attr}=\"KUKA\">")?;
        let as_array = |p: &KukaFrame| [p.x_mm, p.y_mm, p.z_mm, p.a_deg, p.b_deg, p.c_deg];
        if let Some(p) = &frame.measured_pose {
            six(&mut w, "RIst", &POSE_ATTRIBUTES, &as_array(p))?;
        }
        if let Some(p) = &frame.setpoint_pose {
            six(&mut w, "RSol", &POSE_ATTRIBUTES, &as_array(p))?;
        }
        if let Some(a) = &frame.measured_axes_deg {
            six(&mut w, "AIPos", &AXIS_ATTRIBUTES, a)?;
        }
        if let Some(a) = &frame.setpoint_axes_deg {
            six(&mut w, "ASPos", &AXIS_ATTRIBUTES, a)?;
        }
        if let Some(delay) = frame.delay {
            write!(w, "{sep}<Delay D=\"{delay}\"/>")?;
        }
        let end = if style.pretty { "\n" } else { "" };
        write!(w, "{sep}<IPOC>{}</IPOC>{end}</Rob>", frame.ipoc)
    })();
    result.map_err(|_| RsiCodecError::BufferTooSmall { capacity })?;
    usize::try_from(w.position()).map_err(|_| RsiCodecError::BufferTooSmall { capacity })
}
