//! The seating readout: how far the part still is from its seated pose on the structure, and
//! how far the fixture has come off a part left on the structure. What the technician watches
//! while guiding the part onto its pins by hand, and while guiding the arm clear after the
//! clamps opened.
//!
//! Pure functions of the structure (`GET /api/sim/structure`: the face, its pins, the payload's
//! seated pose and where the fixture grips the part) and of the live poses in the telemetry frame.

use crate::i18n::T;
use crate::telemetry_scene::isometry;
use featherlift_protocol::WirePose;
use featherlift_protocol::telemetry::{SimFlags, SimStructure};
use nalgebra::{Point3, Vector3};

/// The fixture is clear of the part on the structure from this distance, mm: the fixture's
/// grip (the clamped part's frame in the tool frame) at least this far from the part. The
/// collision model's clearance margin (`[cell] clearance_margin_mm`, 50 mm in the shipped
/// configuration).
pub const CLEAR_OF_PART_MM: f64 = 50.0;

/// Every hole within this of its pin's axis, mm, and the part within [`ALIGNED_DEG`] of its
/// seated turn: the part is over its pins, ready to go onto them along the face normal.
pub const ALIGNED_MM: f64 = 2.0;
/// See [`ALIGNED_MM`], degrees.
pub const ALIGNED_DEG: f64 = 1.0;

/// One locating pin, seen from the hole that goes onto it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinReadout {
    /// The hole's centre from the pin's axis, across the face, mm.
    pub lateral_mm: f64,
    /// The hole's mouth above the pin's tip, along the face normal, mm (negative: on the pin).
    pub above_tip_mm: f64,
}

/// The part against its seated pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Seating {
    /// The move still to make, base frame, mm (seated − now).
    pub to_seat_mm: [f64; 3],
    /// Its length, mm.
    pub distance_mm: f64,
    /// The turn still to make, degrees.
    pub angle_deg: f64,
    /// The part's mating face above the structure's face, along its normal, mm.
    pub gap_mm: f64,
    /// Each pin (in the order the structure lists them).
    pub pins: Vec<PinReadout>,
}

/// The part at `part_now` against its seated pose on `structure`; None without a seated pose.
pub fn seating(structure: &SimStructure, part_now: &WirePose) -> Option<Seating> {
    let seated = isometry(structure.payload_seated_pose_in_base.as_ref()?)?;
    let now = isometry(part_now)?;
    let face = isometry(&structure.face_pose_in_base)?;
    let to_seat = (seated.translation.vector - now.translation.vector) * 1e3;
    let angle_deg = (seated.rotation.inverse() * now.rotation)
        .angle()
        .to_degrees();
    // Where the part is now, carried from the seated pose: a point of the part that sits at
    // `p` when seated is at `now · seated⁻¹ · p` now.
    let moved = now * seated.inverse();
    let in_face = |p: Point3<f64>| face.inverse_transform_point(&(moved * face * p));
    let gap_mm = in_face(Point3::origin()).z * 1e3;
    let pins = structure
        .pins
        .iter()
        .map(|pin| {
            let [x, y] = pin.position_on_face_mm;
            let base = Point3::new(x, y, 0.0) / 1e3;
            let hole = in_face(base);
            PinReadout {
                lateral_mm: Vector3::new(hole.x - base.x, hole.y - base.y, 0.0).norm() * 1e3,
                above_tip_mm: hole.z * 1e3 - pin.length_mm,
            }
        })
        .collect();
    Some(Seating {
        distance_mm: to_seat.norm(),
        to_seat_mm: to_seat.into(),
        angle_deg,
        gap_mm,
        pins,
    })
}

/// How far the fixture's grip (tool at `tool_now`) is from the part at `part_now`, mm; None
/// when the structure does not say where the fixture grips the part.
pub fn fixture_clearance_mm(
    structure: &SimStructure,
    tool_now: &WirePose,
    part_now: &WirePose,
) -> Option<f64> {
    let tool_from_part = isometry(structure.payload_in_tool.as_ref()?)?;
    let grip_now = isometry(tool_now)? * tool_from_part;
    let part = isometry(part_now)?;
    Some((grip_now.translation.vector - part.translation.vector).norm() * 1e3)
}

impl Seating {
    /// Every hole over its pin and the part turned as when seated (see [`ALIGNED_MM`]).
    pub fn aligned(&self) -> bool {
        self.angle_deg <= ALIGNED_DEG && self.pins.iter().all(|p| p.lateral_mm <= ALIGNED_MM)
    }
}

/// What the technician does next on the guiding card once its preconditions hold, from what
/// the simulated cell shows: bring the part over its pins, onto them, then (seated) end the
/// guiding and fasten; with the part left on the structure, guide the arm clear of it.
pub fn guide_next(sim: &SimFlags, seating: Option<&Seating>, clearance_mm: Option<f64>) -> T {
    if !sim.payload_on_arm {
        return match clearance_mm {
            _ if !sim.fastened => T::NextGuide,
            Some(c) if c >= CLEAR_OF_PART_MM => T::NextReleaseDone,
            _ => T::NextGuideClear,
        };
    }
    match seating {
        _ if sim.seated => T::NextSeatedEnd,
        Some(s) if s.aligned() => T::NextInsert,
        Some(_) => T::NextGuideToFace,
        None => T::NextGuide,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use featherlift_protocol::telemetry::SimPin;

    fn pose(mm: [f64; 3], abc: [f64; 3]) -> WirePose {
        WirePose {
            position_mm: mm,
            abc_deg: abc,
        }
    }

    /// A face at z = 100 mm facing up, two 20 mm pins; the part seated with its frame 40 mm
    /// above the face, upside down (its +z into the face).
    fn structure() -> SimStructure {
        SimStructure {
            face_pose_in_base: pose([1000.0, 0.0, 100.0], [0.0, 0.0, 0.0]),
            half_extent_mm: [500.0, 500.0],
            pins: vec![
                SimPin {
                    position_on_face_mm: [200.0, 0.0],
                    radius_mm: 8.0,
                    length_mm: 20.0,
                    chamfer_mm: 5.0,
                },
                SimPin {
                    position_on_face_mm: [-200.0, 0.0],
                    radius_mm: 8.0,
                    length_mm: 20.0,
                    chamfer_mm: 5.0,
                },
            ],
            payload_seated_pose_in_base: Some(pose([1000.0, 0.0, 140.0], [0.0, 0.0, 180.0])),
            payload_in_tool: Some(pose([0.0, 0.0, 30.0], [0.0, 0.0, 0.0])),
        }
    }

    #[test]
    fn seated_reads_zero_everywhere_and_the_pins_inside_their_holes() {
        let s = seating(&structure(), &pose([1000.0, 0.0, 140.0], [0.0, 0.0, 180.0])).unwrap();
        assert!(s.distance_mm < 1e-9 && s.angle_deg < 1e-6 && s.gap_mm.abs() < 1e-9);
        for pin in &s.pins {
            assert!(pin.lateral_mm < 1e-9 && (pin.above_tip_mm + 20.0).abs() < 1e-9);
        }
    }

    #[test]
    fn a_part_above_and_aside_reads_the_move_left_and_each_pin() {
        // 150 mm up, 3 mm along +y, not turned.
        let s = seating(&structure(), &pose([1000.0, 3.0, 290.0], [0.0, 0.0, 180.0])).unwrap();
        assert!((s.to_seat_mm[2] + 150.0).abs() < 1e-9 && (s.to_seat_mm[1] + 3.0).abs() < 1e-9);
        assert!((s.gap_mm - 150.0).abs() < 1e-9);
        for pin in &s.pins {
            assert!((pin.lateral_mm - 3.0).abs() < 1e-9, "{pin:?}");
            assert!((pin.above_tip_mm - 130.0).abs() < 1e-9, "{pin:?}");
        }
        // Turned 2 degrees about the face normal: the outer pins see the turn as lateral offset.
        let s = seating(&structure(), &pose([1000.0, 0.0, 290.0], [2.0, 0.0, 180.0])).unwrap();
        assert!((s.angle_deg - 2.0).abs() < 1e-6);
        let expect = 200.0 * 2.0_f64.to_radians();
        assert!((s.pins[0].lateral_mm - expect).abs() < 0.05, "{:?}", s.pins);
    }

    #[test]
    fn the_fixture_clearance_is_its_grip_from_the_part() {
        let st = structure();
        let part = pose([1000.0, 0.0, 140.0], [0.0, 0.0, 0.0]);
        let gripping = pose([1000.0, 0.0, 110.0], [0.0, 0.0, 0.0]);
        assert!(fixture_clearance_mm(&st, &gripping, &part).unwrap() < 1e-9);
        let up = pose([1000.0, 0.0, 170.0], [0.0, 0.0, 0.0]);
        assert!((fixture_clearance_mm(&st, &up, &part).unwrap() - 60.0).abs() < 1e-9);
        let mut none = st;
        none.payload_in_tool = None;
        assert_eq!(fixture_clearance_mm(&none, &up, &part), None);
    }

    fn flags(on_arm: bool, seated: bool, fastened: bool) -> SimFlags {
        SimFlags {
            payload_on_arm: on_arm,
            pins_engaged: seated,
            seated,
            fastened,
            in_contact: seated,
            structure_support_n: 0.0,
            arm_support_n: 0.0,
            payload_pose_in_base: None,
        }
    }

    #[test]
    fn the_guiding_card_leads_to_the_face_onto_the_pins_and_clear_of_the_part() {
        let st = structure();
        let above = seating(&st, &pose([1000.0, 30.0, 290.0], [0.0, 0.0, 180.0])).unwrap();
        let over = seating(&st, &pose([1000.0, 1.0, 200.0], [0.0, 0.0, 180.0])).unwrap();
        let on_arm = flags(true, false, false);
        assert_eq!(guide_next(&on_arm, Some(&above), None), T::NextGuideToFace);
        assert_eq!(guide_next(&on_arm, Some(&over), None), T::NextInsert);
        assert_eq!(
            guide_next(&flags(true, true, false), Some(&over), None),
            T::NextSeatedEnd
        );
        let left = flags(false, true, true);
        assert_eq!(guide_next(&left, None, Some(10.0)), T::NextGuideClear);
        assert_eq!(
            guide_next(&left, None, Some(CLEAR_OF_PART_MM)),
            T::NextReleaseDone
        );
        // No part in the cell: plain guiding.
        assert_eq!(
            guide_next(&flags(false, false, false), None, None),
            T::NextGuide
        );
    }
}
