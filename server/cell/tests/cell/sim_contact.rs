//! Contact and fastening are physical: the arm lowers the 100 kg panel onto the structure's pins
//! and face; at every settled step the weight the arm carries (measured from the sensor samples)
//! plus what the structure carries is the weight of fixture + panel. Fastening and gravity unload
//! move the load path to the structure; friction and pins resist sideways motion.

use featherlift_cell::driver::{RobotCommand, RobotLink, WrenchSample, WrenchSensor};
use featherlift_cell::sim::{
    SimCell, SimConfig, SimControlError, SimParts, load_load_spec, load_robot_model,
};
use featherlift_core::Kinematics;
use featherlift_core::kinematics::RobotModel;
use nalgebra::{Isometry3, Translation3, Vector3};
use std::path::PathBuf;
use std::time::Duration;

struct Rig {
    parts: SimParts,
    model: RobotModel,
    q_cmd: [f64; 6],
    flange_cmd: Isometry3<f64>,
}

impl Rig {
    fn new(standoff_m: f64, pins: bool) -> Self {
        Self::with("cabin_panel_100kg.toml", None, standoff_m, pins)
    }

    fn with(payload: &str, joints: Option<[f64; 6]>, standoff_m: f64, pins: bool) -> Self {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../config");
        let model = load_robot_model(dir.join("robots/kr300_r2500_ultra.toml")).unwrap();
        let fixture = load_load_spec(dir.join("loads/fixture_frame.toml")).unwrap();
        let payload = load_load_spec(dir.join("loads").join(payload)).unwrap();
        let mut config = SimConfig::new(model.clone(), Some(fixture), None, standoff_m);
        if let Some(q) = joints {
            config.initial_joints_rad = q;
        }
        config.payload = Some(featherlift_cell::sim::MountedLoad {
            load: payload,
            sensor_from_load: Isometry3::translation(0.0, 0.0, 0.12),
        });
        config.structure = config.structure_below_payload(standoff_m);
        config.sensor = config.sensor.noiseless();
        if !pins {
            config.structure.as_mut().unwrap().pins.clear();
        }
        let q_cmd = config.initial_joints_rad;
        let flange_cmd = model.base_from_flange(&q_cmd);
        Self {
            parts: SimCell::new(config, 21).unwrap(),
            model,
            q_cmd,
            flange_cmd,
        }
    }

    fn cycle(&mut self) -> Vec<WrenchSample> {
        self.parts
            .link
            .wait_state(Duration::from_millis(10))
            .unwrap();
        let mut samples = Vec::new();
        self.parts.sensor.poll(&mut |s| samples.push(*s)).unwrap();
        self.parts
            .link
            .send_command(&RobotCommand::JointTarget(self.q_cmd))
            .unwrap();
        samples
    }

    /// Moves the flange by `delta` (base frame) along a straight line at `speed_m_per_s`.
    fn move_by(&mut self, delta: Vector3<f64>, speed_m_per_s: f64) {
        let steps = ((delta.norm() / speed_m_per_s) / 0.004).ceil().max(1.0) as usize;
        for _ in 0..steps {
            self.flange_cmd = Translation3::from(delta / steps as f64) * self.flange_cmd;
            self.q_cmd = self.model.inverse(&self.flange_cmd, &self.q_cmd).unwrap();
            self.cycle();
        }
    }

    fn settle(&mut self, seconds: f64) -> Vec<WrenchSample> {
        let mut last = Vec::new();
        for _ in 0..(seconds / 0.004) as usize {
            last = self.cycle();
        }
        last
    }

    /// The upward force the arm exerts, from the sensor samples of one settled cycle.
    fn arm_weight_from_samples(&mut self) -> f64 {
        let samples = self.settle(0.12);
        let truth = self.parts.control.truth();
        let down = Vector3::new(0.0, 0.0, -1.0);
        samples
            .iter()
            .map(|s| {
                (truth.base_from_sensor.rotation
                    * (s.wrench_in_sensor.force - truth.sensor_offset.force))
                    .dot(&down)
            })
            .sum::<f64>()
            / samples.len() as f64
    }

    fn check_balance(&mut self) -> (f64, f64) {
        let arm = self.arm_weight_from_samples();
        let truth = self.parts.control.truth();
        let structure = truth.weight_carried_by_structure_n;
        // Quantisation: 0.5 N counts on three axes, rotated. The truth (unquantised) balances to
        // what is left of the settling motion.
        assert!(
            (arm + structure - truth.total_weight_n).abs() < 0.8,
            "arm {arm:.2} N + structure {structure:.2} N != weight {:.2} N",
            truth.total_weight_n
        );
        assert!((truth.weight_carried_by_arm_n + structure - truth.total_weight_n).abs() < 0.05);
        (arm, structure)
    }
}

#[test]
fn lowering_onto_the_structure_moves_the_weight_and_the_sum_stays_the_weight() {
    let mut rig = Rig::new(0.030, true);
    let weight = rig.parts.control.truth().total_weight_n;
    assert!((weight - 118.0 * 9.80665).abs() < 1e-9);
    assert_eq!(rig.parts.control.fasten(), Err(SimControlError::NotSeated));
    // Approach: 29.5 mm down at 20 mm/s; the pins enter their holes, the face is not touched.
    rig.move_by(Vector3::new(0.0, 0.0, -0.0295), 0.02);
    let (arm, structure) = rig.check_balance();
    assert!(rig.parts.control.truth().pins_engaged);
    assert!(structure.abs() < 1e-6 && (arm - weight).abs() < 0.8);
    // Seat it in 0.1 mm steps: the structure takes more and more.
    let mut last_structure = structure;
    for _ in 0..10 {
        rig.move_by(Vector3::new(0.0, 0.0, -0.0001), 0.005);
        let (_, structure) = rig.check_balance();
        assert!(structure >= last_structure - 1e-9);
        last_structure = structure;
    }
    assert!(
        last_structure > 0.3 * weight,
        "structure carries {last_structure} N"
    );
    // Fasten, then unload: lower until the arm carries (almost) nothing.
    rig.parts.control.fasten().unwrap();
    rig.settle(0.01);
    assert!(rig.parts.control.truth().fastened);
    for _ in 0..100 {
        let (arm, _) = rig.check_balance();
        if arm < 0.5 * 1.0 {
            break;
        }
        rig.move_by(Vector3::new(0.0, 0.0, -0.00002), 0.002);
    }
    let (arm, structure) = rig.check_balance();
    assert!(arm.abs() < 60.0, "unloaded arm still carries {arm} N");
    assert!((structure - weight).abs() < 60.0);
    // Open the clamps: the panel stays on the structure, the arm carries only the fixture.
    rig.parts.control.release_payload();
    rig.settle(0.05);
    let truth = rig.parts.control.truth();
    assert!(!truth.payload_on_arm && truth.fastened);
    let parked = truth
        .base_from_payload
        .expect("the structure holds the panel");
    assert!((parked.translation.vector - truth.base_from_sensor.translation.vector).norm() < 0.2);
    let arm = rig.arm_weight_from_samples();
    assert!(
        (arm - 18.0 * 9.80665).abs() < 0.8,
        "arm carries {arm} N after release"
    );
    rig.check_balance();
    // Grip it again where it is, unfasten, lift: the arm carries everything again.
    let sensor_from_panel_before = rig.parts.control.loads()[1]
        .clone()
        .unwrap()
        .sensor_from_load;
    rig.parts.control.grip_payload();
    rig.parts.control.unfasten();
    rig.settle(0.01);
    assert!(rig.parts.control.truth().payload_on_arm && !rig.parts.control.truth().fastened);
    rig.move_by(Vector3::new(0.0, 0.0, 0.005), 0.01);
    let (arm, structure) = rig.check_balance();
    assert!((arm - weight).abs() < 0.8 && structure.abs() < 1e-6);
    // The ground-truth loads follow: the panel is re-gripped slightly lower (it was unloaded).
    let sensor_from_panel = rig.parts.control.loads()[1]
        .clone()
        .unwrap()
        .sensor_from_load;
    let shift = sensor_from_panel.translation.vector - sensor_from_panel_before.translation.vector;
    assert!(
        shift.norm() > 0.0 && shift.norm() < 1e-3,
        "re-gripped {shift:?}"
    );
}

#[test]
fn friction_resists_sliding_on_the_face() {
    let mut rig = Rig::new(0.010, false);
    rig.move_by(Vector3::new(0.0, 0.0, -0.0103), 0.01);
    let (_, normal) = rig.check_balance();
    assert!(normal > 200.0, "pressed with {normal} N");
    rig.move_by(Vector3::new(0.003, 0.0, 0.0), 0.01);
    let truth = rig.parts.control.truth();
    let lateral = truth.contact_on_part_in_base.force.x;
    let normal = truth.contact_on_part_in_base.force.z;
    // Sliding in +x: kinetic friction −μ·N on the part.
    assert!(
        (lateral + 0.3 * normal).abs() < 0.05 * 0.3 * normal,
        "friction {lateral} N at normal {normal} N"
    );
    // The sensor sees it (sliding at constant speed: no inertial force).
    let measured = truth.base_from_sensor.rotation * truth.true_wrench_in_sensor.force;
    assert!((measured.x - lateral).abs() < 1.0);
    // Without pins, touching the face is seated: fastening is allowed.
    assert!(rig.parts.control.truth().seated);
    rig.parts.control.fasten().unwrap();
    rig.settle(0.01);
    assert!(rig.parts.control.truth().fastened);
}

#[test]
fn pins_stop_sideways_motion_beyond_the_clearance() {
    let mut rig = Rig::new(0.030, true);
    rig.move_by(Vector3::new(0.0, 0.0, -0.020), 0.02);
    assert!(rig.parts.control.truth().pins_engaged);
    rig.move_by(Vector3::new(0.0, 0.0005, 0.0), 0.002);
    rig.settle(0.1);
    let truth = rig.parts.control.truth();
    let lateral = truth.contact_on_part_in_base.force.y;
    // Two pins, 0.4 mm past the 0.1 mm clearance, 5e5 N/m each: about −400 N on the part.
    assert!((lateral + 400.0).abs() < 40.0, "pin force {lateral} N");
}

/// The pins' lead-in: the holes 3 mm off the pins' axes (the clearance is 0.1 mm) lowered
/// until their mouths are 2 mm down the 45° chamfer meet the cone, which pushes the part back up
/// and across towards the axes by as much.
#[test]
fn a_hole_off_its_pin_within_the_lead_in_is_pushed_back_and_across_by_the_cone() {
    let mut rig = Rig::new(0.030, true);
    rig.move_by(Vector3::new(0.0, 0.003, 0.0), 0.01);
    // The face 30 mm below the part's mating face, the pins 20 mm proud of it: their tips 10 mm
    // below; 12 mm down puts the mouths 2 mm below the tips.
    rig.move_by(Vector3::new(0.0, 0.0, -0.012), 0.01);
    rig.settle(0.1);
    let f = rig.parts.control.truth().contact_on_part_in_base.force;
    assert!(
        f.y < -50.0 && f.z > 50.0 && (f.y.abs() - f.z).abs() < 0.05 * f.z,
        "the cone's force on the part {f:?} N"
    );
}

#[test]
fn side_mounted_unit_hangs_on_pins_and_fastener_after_unload() {
    // Flange pointing horizontally (+x of the base): the mounting face is vertical.
    let q = [
        0.0,
        -90f64.to_radians(),
        60f64.to_radians(),
        0.0,
        30f64.to_radians(),
        0.0,
    ];
    let mut rig = Rig::with("onboard_unit_46kg.toml", Some(q), 0.020, true);
    let face_normal = rig.parts.control.truth().base_from_sensor.rotation * Vector3::z();
    assert!(
        (face_normal - Vector3::x()).norm() < 1e-9,
        "approach along +x"
    );
    let fixture_weight = 18.0 * 9.80665;
    let unit_weight = 46.0 * 9.80665;
    rig.move_by(Vector3::new(0.0195, 0.0, 0.0), 0.02);
    let (arm, structure) = rig.check_balance();
    assert!(rig.parts.control.truth().pins_engaged);
    assert!(structure.abs() < 1e-6 && (arm - fixture_weight - unit_weight).abs() < 0.8);
    rig.parts.control.fasten().unwrap();
    rig.settle(0.01);
    // Unload: lower the arm until it carries only the fixture; the pins and fastener take the unit.
    // (A test-side controller: step by the excess over an overestimated stiffness.)
    let mut arm = arm;
    for _ in 0..20 {
        let excess = arm - fixture_weight;
        if excess.abs() < 2.0 {
            break;
        }
        rig.move_by(Vector3::new(0.0, 0.0, -excess / 4.0e6), 0.001);
        arm = rig.check_balance().0;
    }
    let (arm, structure) = rig.check_balance();
    assert!((arm - fixture_weight).abs() < 3.0, "arm carries {arm} N");
    assert!(
        (structure - unit_weight).abs() < 3.0,
        "structure carries {structure} N"
    );
}

#[test]
fn the_structure_can_leave_the_cell_unless_the_part_is_fastened_to_it() {
    let mut rig = Rig::new(-0.0005, true); // pressed 0.5 mm onto the face from the start
    rig.settle(0.02);
    let weight = rig.parts.control.truth().total_weight_n;
    let (arm, structure) = rig.check_balance();
    assert!(structure > 100.0 && arm < weight - 100.0);
    rig.parts.control.set_structure_present(false).unwrap();
    let (arm, structure) = rig.check_balance();
    let truth = rig.parts.control.truth();
    assert!(!truth.structure_present && !truth.in_contact && structure == 0.0);
    assert!((arm - weight).abs() < 0.8);
    rig.parts.control.set_structure_present(true).unwrap();
    rig.check_balance();
    assert!(rig.parts.control.truth().in_contact);
    rig.parts.control.fasten().unwrap();
    rig.settle(0.01);
    assert_eq!(
        rig.parts.control.set_structure_present(false),
        Err(SimControlError::Fastened)
    );
}

/// The lead-in's cone is narrower than the hole above its base: a hole 2 mm off the pin's axis
/// whose mouth is 1 mm down the 4 mm chamfer is clear of the cone (it meets it 3.1 mm down), so
/// nothing touches; the pin's full radius begins only below the chamfer.
#[test]
fn a_hole_clear_of_the_cone_on_the_lead_in_feels_no_force() {
    let mut rig = Rig::new(0.030, true);
    rig.move_by(Vector3::new(0.0, 0.002, 0.0), 0.01);
    // The tips 10 mm below the mouths: 11 mm down puts them 1 mm below the tips.
    rig.move_by(Vector3::new(0.0, 0.0, -0.011), 0.01);
    rig.settle(0.1);
    let truth = rig.parts.control.truth();
    assert!(truth.pins_engaged, "the holes are over the pins' tips");
    let f = truth.contact_on_part_in_base.force;
    assert!(f.norm() < 1e-9, "no contact on the lead-in: {f:?} N");
}
