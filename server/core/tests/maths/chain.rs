//! The guiding chain in closed loop with an ideal arm that executes the commanded twist: the
//! sensor reads offset + gravity + hand − inertial wrench of the 100 kg panel actually accelerated.

use featherlift_core::chain::GuidingChain;
use featherlift_core::follow::StopReason;
use featherlift_core::inertial::RigidBodyInertia;
use featherlift_core::{CompensationModel, LoadParameters, Thresholds, Twist, Wrench};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

const DT: f64 = 0.004;

fn panel() -> (CompensationModel, RigidBodyInertia) {
    let com = Vector3::new(0.0, 0.05, 0.3);
    let model = CompensationModel {
        offset_in_sensor: Wrench::from_array([6.0, -4.0, 11.0, 0.5, -0.3, 0.2]),
        load: LoadParameters {
            mass_kg: 100.0,
            com_in_sensor: com,
        },
        down_in_base: -Vector3::z_axis(),
        sensor_from_tool: Isometry3::from_parts(
            Translation3::new(0.0, 0.05, 0.3),
            UnitQuaternion::identity(),
        ),
    };
    let body = RigidBodyInertia::solid_box(
        100.0,
        Vector3::new(1.5, 1.5, 0.03),
        com,
        &UnitQuaternion::identity(),
    );
    (model, body)
}

/// Runs `cycles` cycles with the hand pushing `hand_in_tool` (at the tool origin); returns the
/// largest estimate error and the final twist.
fn run(
    chain: &mut GuidingChain,
    model: &CompensationModel,
    body: &RigidBodyInertia,
    hand_in_tool: Wrench,
    cycles: usize,
) -> (f64, Twist) {
    let mut base_from_tool = Isometry3::from_parts(
        Translation3::new(1.5, 0.0, 1.2),
        featherlift_core::rotation_from_abc_deg(0.0, 0.0, 180.0),
    );
    let (mut v, mut a) = (Twist::ZERO, Twist::ZERO);
    let mut worst: f64 = 0.0;
    for _ in 0..cycles {
        let base_from_sensor = model.base_from_sensor_rotation(&base_from_tool);
        // True motion of the sensor: pure translation at the commanded acceleration.
        let motion = featherlift_core::inertial::Motion {
            linear_accel_in_sensor: model.sensor_from_tool.rotation * a.linear,
            ..featherlift_core::inertial::Motion::REST
        };
        let d = body.inertial_wrench_in_sensor(&motion);
        let reading = model.predicted_reading_in_sensor(&base_from_sensor)
            + hand_in_tool.transformed(&model.sensor_from_tool)
            - d;
        let out = chain.step(&base_from_tool, &reading, None, DT);
        assert_eq!(out.stop, None);
        worst = worst.max((out.external_in_tool - hand_in_tool).force.norm());
        a = Twist::new((out.twist_in_tool.linear - v.linear) / DT, Vector3::zeros());
        v = out.twist_in_tool;
        base_from_tool.translation.vector += base_from_tool.rotation * v.linear * DT;
    }
    (worst, v)
}

#[test]
fn the_hand_feels_no_push_back_while_the_panel_accelerates() {
    let (model, body) = panel();
    let t = Thresholds::default();
    let hand = Wrench::new(Vector3::new(20.0, 0.0, 0.0), Vector3::zeros());
    let mut chain = GuidingChain::new(&t, model, body).unwrap_or_else(|e| panic!("{e}"));
    let (worst, v) = run(&mut chain, &model, &body, hand, 1500);
    // Settles at S(20 N) = v_max / 2 along the push.
    assert!(
        (v.linear - Vector3::new(0.125, 0.0, 0.0)).norm() < 1e-6,
        "{v:?}"
    );
    // The ideal arm does exactly what was commanded, so the estimate is the hand wrench.
    assert!(worst < 0.01, "estimate error {worst} N");
    // Without the inertial term the hand feels the panel push back (100 kg accelerated at up to
    // 0.5 m/s² is up to 50 N; the push-back itself slows the acceleration, so it peaks lower).
    let mut blind =
        GuidingChain::new(&t, model, RigidBodyInertia::none()).unwrap_or_else(|e| panic!("{e}"));
    let (worst_blind, _) = run(&mut blind, &model, &body, hand, 1500);
    eprintln!("estimate error: compensated {worst:.3} N, without inertial term {worst_blind:.3} N");
    assert!(worst_blind > 5.0, "{worst_blind}");
}

#[test]
fn over_limit_and_nan_readings_request_a_stop() {
    let (model, body) = panel();
    let mut chain =
        GuidingChain::new(&Thresholds::default(), model, body).unwrap_or_else(|e| panic!("{e}"));
    let pose = Isometry3::from_parts(
        Translation3::new(1.5, 0.0, 1.2),
        featherlift_core::rotation_from_abc_deg(0.0, 0.0, 180.0),
    );
    let rest = model.predicted_reading_in_sensor(&model.base_from_sensor_rotation(&pose));
    let shove = Wrench::new(Vector3::new(0.0, 45.0, 0.0), Vector3::zeros())
        .transformed(&model.sensor_from_tool);
    let out = chain.step(&pose, &(rest + shove), None, DT);
    assert!(
        matches!(out.stop, Some(StopReason::ForceAboveMax { force_n, .. }) if (force_n - 45.0).abs() < 1e-6),
        "{out:?}"
    );
    assert!(out.twist_in_tool.is_zero());
    let nan = Wrench::from_array([f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(
        chain.step(&pose, &nan, None, DT).stop,
        Some(StopReason::NonFiniteWrench)
    );
    assert_eq!(
        chain.step(&pose, &rest, None, f64::NAN).stop,
        Some(StopReason::NonFiniteWrench)
    );
    chain.reset();
    let out = chain.step(&pose, &rest, None, DT);
    assert!(out.stop.is_none() && out.twist_in_tool.is_zero());
    assert!(
        GuidingChain::new(
            &Thresholds {
                force_min_n: -1.0,
                ..Thresholds::default()
            },
            model,
            body
        )
        .is_err()
    );
}

#[test]
fn a_stalled_arm_ends_in_a_stop_not_a_runaway() {
    // The arm does not move although commanded: the reading never shows the inertial wrench.
    let (model, body) = panel();
    let mut chain =
        GuidingChain::new(&Thresholds::default(), model, body).unwrap_or_else(|e| panic!("{e}"));
    let pose = Isometry3::from_parts(
        Translation3::new(1.5, 0.0, 1.2),
        featherlift_core::rotation_from_abc_deg(0.0, 0.0, 180.0),
    );
    let hand = Wrench::new(Vector3::new(15.0, 0.0, 0.0), Vector3::zeros());
    let reading = model.predicted_reading_in_sensor(&model.base_from_sensor_rotation(&pose))
        + hand.transformed(&model.sensor_from_tool);
    let limits = featherlift_core::follow::MotionLimits::from(&Thresholds::default());
    let mut stopped = false;
    for _ in 0..500 {
        let out = chain.step(&pose, &reading, None, DT);
        assert!(out.twist_in_tool.linear.norm() <= limits.linear.speed_max);
        if let Some(reason) = out.stop {
            assert!(
                matches!(reason, StopReason::ForceAboveMax { .. }),
                "{reason:?}"
            );
            stopped = true;
            break;
        }
    }
    assert!(stopped);
}
