//! Invariants, by property testing: S-curves monotone and C1, unload profile continuous and
//! monotone, the twist limiter never exceeding its limits whatever comes in (NaN, spikes, steps),
//! the dead band never stepping, and the external wrench exactly undoing the sensor model.

use featherlift_core::external::external_wrench_in_tool;
use featherlift_core::filter::{DeadBand, DeadBandSettings};
use featherlift_core::follow::{
    AxisLocks, FollowLaw, LockFrame, MotionLimits, SCurve, TwistLimiter,
};
use featherlift_core::unload::UnloadProfile;
use featherlift_core::{CompensationModel, LoadParameters, Thresholds, Twist, Wrench};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use proptest::prelude::*;

fn v3(r: f64) -> impl Strategy<Value = Vector3<f64>> {
    prop::array::uniform3(-r..r).prop_map(Vector3::from)
}

fn rotation() -> impl Strategy<Value = UnitQuaternion<f64>> {
    v3(3.1).prop_map(UnitQuaternion::from_scaled_axis)
}

fn curve() -> impl Strategy<Value = SCurve> {
    (0.1f64..50.0, 0.1f64..50.0, 0.01f64..2.0).prop_map(|(lo, width, y)| SCurve {
        x_min: lo,
        x_max: lo + width,
        y_max: y,
    })
}

/// A target component: ordinary values, spikes, NaN and infinities.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -2.0f64..2.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(-f64::INFINITY),
        1 => -1e6f64..1e6,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, ..ProptestConfig::default() })]

    #[test]
    fn s_curve_is_monotone_continuous_and_c1(c in curve(), a in 0.0f64..1.2, b in 0.0f64..1.2) {
        let span = c.x_max - c.x_min;
        let (xa, xb) = (c.x_min - 0.1 * span + a * span, c.x_min - 0.1 * span + b * span);
        let (lo, hi) = if xa <= xb { (xa, xb) } else { (xb, xa) };
        prop_assert!(c.value(lo) <= c.value(hi) + 1e-15);
        prop_assert!(c.value(lo) >= 0.0 && c.value(hi) <= c.y_max + 1e-15);
        // Continuity of value and slope: a small step changes both by at most max slope/curvature.
        let h = span * 1e-6;
        let dv = (c.value(xa + h) - c.value(xa)).abs();
        prop_assert!(dv <= c.max_slope() * h * 1.0001 + 1e-15);
        let max_curvature = 5.774 * c.y_max / (span * span); // max |s''| of smootherstep = 10/sqrt(3)
        let ds = (c.slope(xa + h) - c.slope(xa)).abs();
        prop_assert!(ds <= max_curvature * h * 1.01 + 1e-12, "slope jump {ds}");
        // The analytic slope is the derivative.
        if xa > c.x_min + 2.0 * h && xa < c.x_max - 2.0 * h {
            let numeric = (c.value(xa + h) - c.value(xa - h)) / (2.0 * h);
            prop_assert!((numeric - c.slope(xa)).abs() <= 1e-5 * c.max_slope() + 1e-9);
        }
    }

    #[test]
    fn unload_profile_is_continuous_and_monotone(w in 1.0f64..2000.0, d in 0.1f64..60.0, a in -0.2f64..1.2, b in -0.2f64..1.2) {
        let p = UnloadProfile::new(w, d).unwrap_or_else(|e| panic!("{e}"));
        let (ta, tb) = (a * d, b * d);
        let (lo, hi) = if ta <= tb { (ta, tb) } else { (tb, ta) };
        prop_assert!(p.supported_force_n(lo) >= p.supported_force_n(hi) - 1e-9);
        prop_assert!((0.0..=w).contains(&p.supported_force_n(ta)));
        let h = d * 1e-7;
        let jump = (p.supported_force_n(ta + h) - p.supported_force_n(ta)).abs();
        prop_assert!(jump <= 1.875 * w / d * h * 1.0001 + 1e-9);
    }

    #[test]
    fn twist_limiter_never_exceeds_its_limits(
        targets in prop::collection::vec(prop::array::uniform6(wild()), 1..200),
        dt in prop_oneof![Just(0.004), 0.0005f64..0.02],
    ) {
        let t = Thresholds::default();
        let l = MotionLimits::from(&t);
        let mut lim = TwistLimiter::new(l);
        let mut prev = Twist::ZERO;
        let mut prev_acc = Twist::ZERO;
        for v in targets {
            let target = Twist::new(Vector3::new(v[0], v[1], v[2]), Vector3::new(v[3], v[4], v[5]));
            let out = lim.update(&target, dt);
            prop_assert!(out.is_finite());
            prop_assert!(out.linear.norm() <= l.linear.speed_max * (1.0 + 1e-12));
            prop_assert!(out.angular.norm() <= l.angular.speed_max * (1.0 + 1e-12));
            let acc = lim.acceleration();
            prop_assert!((out.linear - prev.linear).norm() <= l.linear.accel_max * dt * (1.0 + 1e-9));
            prop_assert!((out.angular - prev.angular).norm() <= l.angular.accel_max * dt * (1.0 + 1e-9));
            prop_assert!((acc.linear - prev_acc.linear).norm() <= l.linear.jerk_max * dt * (1.0 + 1e-9));
            prop_assert!((acc.angular - prev_acc.angular).norm() <= l.angular.jerk_max * dt * (1.0 + 1e-9));
            prev = out;
            prev_acc = acc;
        }
    }

    #[test]
    fn twist_limiter_settles_on_a_held_target(v in v3(0.3), w in v3(0.5)) {
        let mut lim = TwistLimiter::new(MotionLimits::from(&Thresholds::default()));
        let target = Twist::new(v, w);
        let mut out = Twist::ZERO;
        for _ in 0..2000 {
            out = lim.update(&target, 0.004);
        }
        let l = MotionLimits::from(&Thresholds::default());
        let clamp = |x: Vector3<f64>, m: f64| if x.norm() > m { x * (m / x.norm()) } else { x };
        prop_assert!((out.linear - clamp(v, l.linear.speed_max)).norm() < 1e-6, "{out:?}");
        prop_assert!((out.angular - clamp(w, l.angular.speed_max)).norm() < 1e-6);
    }

    #[test]
    fn dead_band_output_never_steps(forces in prop::collection::vec(0.0f64..20.0, 2..300)) {
        // Feed a slowly varying force (each step at most 0.05 N): the output changes by at most
        // the input change plus the fade step times the force.
        let t = Thresholds::default();
        let mut db = DeadBand::new(DeadBandSettings::from(&t));
        let dt = 0.004;
        let fade_step = dt / t.deadband_fade_s;
        let mut x = forces[0];
        let mut prev_out = db.update(&Wrench::new(Vector3::new(x, 0.0, 0.0), Vector3::zeros()), dt).force.x;
        for f in forces {
            let next = x + (f - x).clamp(-0.05, 0.05);
            let out = db.update(&Wrench::new(Vector3::new(next, 0.0, 0.0), Vector3::zeros()), dt).force.x;
            prop_assert!((out - prev_out).abs() <= (next - x).abs() + fade_step * next.abs() + 1e-12);
            x = next;
            prev_out = out;
        }
    }

    #[test]
    fn external_wrench_undoes_the_sensor_model(
        r in rotation(), tool_r in rotation(), tool_t in v3(0.4), com in v3(0.5),
        mass in 0.0f64..150.0, off_f in v3(50.0), off_t in v3(5.0),
        hand_f in v3(40.0), hand_t in v3(8.0), down in v3(1.0),
    ) {
        prop_assume!(down.norm() > 0.1);
        let model = CompensationModel {
            offset_in_sensor: Wrench::new(off_f, off_t),
            load: LoadParameters { mass_kg: mass, com_in_sensor: com },
            down_in_base: Unit::new_normalize(down),
            sensor_from_tool: Isometry3::from_parts(Translation3::from(tool_t), tool_r),
        };
        let base_from_tool = Isometry3::from_parts(Translation3::new(1.0, 0.5, 1.0), r);
        let hand_in_tool = Wrench::new(hand_f, hand_t);
        let base_from_sensor = model.base_from_sensor_rotation(&base_from_tool);
        let reading = model.predicted_reading_in_sensor(&base_from_sensor) + hand_in_tool.transformed(&model.sensor_from_tool);
        let ext = external_wrench_in_tool(&model, &base_from_tool, &reading, &Wrench::ZERO);
        prop_assert!((ext - hand_in_tool).to_array().iter().all(|d| d.abs() < 1e-8), "{ext:?}");
        // Frame round trip of the centre of mass.
        let back = model.sensor_from_tool * nalgebra::Point3::from(model.com_in_tool());
        prop_assert!((back.coords - com).norm() < 1e-12);
    }

    #[test]
    fn follow_law_respects_locks_and_speed_limits(f in v3(40.0), m in v3(8.0), r in rotation(),
        lin in prop::array::uniform3(any::<bool>()), ang in prop::array::uniform3(any::<bool>()), base in any::<bool>()) {
        let locks = AxisLocks { frame: if base { LockFrame::Base } else { LockFrame::Tool }, linear: lin, angular: ang };
        let t = Thresholds { locks, ..Thresholds::default() };
        let law = FollowLaw::new(&t);
        let c = law.command(&Wrench::new(f, m), &r);
        let (lin_v, ang_v) = if base {
            (r * c.twist_in_tool.linear, r * c.twist_in_tool.angular)
        } else {
            (c.twist_in_tool.linear, c.twist_in_tool.angular)
        };
        for i in 0..3 {
            if lin[i] { prop_assert!(lin_v[i].abs() < 1e-12); }
            if ang[i] { prop_assert!(ang_v[i].abs() < 1e-12); }
        }
        prop_assert!(c.twist_in_tool.linear.norm() <= t.linear_speed_max_m_per_s + 1e-12);
        prop_assert!(c.twist_in_tool.angular.norm() <= t.angular_speed_max_rad_per_s + 1e-12);
        if f.norm() > t.force_max_n || m.norm() > t.torque_max_nm {
            prop_assert!(c.stop.is_some() && c.twist_in_tool.is_zero());
        } else {
            prop_assert!(c.stop.is_none());
            // Translation is along the (locked) force: never against the hand.
            prop_assert!(c.twist_in_tool.linear.dot(&f) >= -1e-12);
        }
    }
}
