#![no_main]
//! Any bytes as the CDR of a `trajectory_msgs/msg/JointTrajectory` on
//! `servoease ros`'s `~/joint_trajectory` (the host tool's
//! `ros/msgs.rs` and `ros/trajectory.rs`, compiled in here on their own:
//! the whole tool with Zenoh would build for minutes): no panic; a
//! trajectory accepted names only known joints, each once, and samples
//! to one value per joint; one refused says why with the action's codes.
use libfuzzer_sys::fuzz_target;

// At the crate's root, as `super::msgs` in trajectory.rs expects.
#[allow(dead_code, unreachable_pub)]
#[path = "../../../host-cli/src/ros/msgs.rs"]
mod msgs;
#[allow(dead_code, unreachable_pub)]
#[path = "../../../host-cli/src/ros/trajectory.rs"]
mod trajectory;

fuzz_target!(|data: &[u8]| {
    let Ok(msg) = msgs::decode::<msgs::JointTrajectory>(data) else {
        return;
    };
    let names = ["a".to_string(), "b".to_string(), "c".to_string()];
    let scale = [57.29577951308232, 1.0, 1000.0];
    let start = |k: usize| (k as f64, 0.0);
    match trajectory::Plan::new(&msg, &names, &scale, &start) {
        Ok(plan) => {
            let mut seen = plan.axes.clone();
            seen.sort_unstable();
            seen.dedup();
            assert_eq!(seen.len(), plan.axes.len());
            assert!(plan.axes.iter().all(|&k| k < names.len()));
            let end = plan.duration();
            assert!(end.is_finite() && end >= 0.0);
            for i in 0..=8 {
                let t = end * f64::from(i) / 8.0;
                assert_eq!(plan.sample(t).len(), plan.axes.len());
            }
            let _ = plan.index(end / 2.0);
        }
        Err(r) => {
            assert!(
                r.code == trajectory::code::INVALID_GOAL
                    || r.code == trajectory::code::INVALID_JOINTS
            );
            assert!(!r.message.is_empty());
        }
    }
});
