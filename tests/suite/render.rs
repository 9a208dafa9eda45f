//! The camera: shape, range, and that the image shows the pose.

use p2t::env::{DoublePendulum, Env, Pendulum, Preset};

/// Direction (degrees, 0 = down, counter-clockwise, i.e. 90 = right) of the brightness-weighted
/// centroid relative to the image centre.
fn centroid_direction(frame: &[f32], side: usize) -> f64 {
    let (mut sx, mut sy, mut total) = (0.0, 0.0, 0.0);
    for (i, &v) in frame.iter().enumerate() {
        let (row, col) = (i / side, i % side);
        let x = col as f64 + 0.5 - side as f64 / 2.0;
        let y = row as f64 + 0.5 - side as f64 / 2.0;
        sx += v as f64 * x;
        sy += v as f64 * y;
        total += v as f64;
    }
    // "down" is +y in the image and angle 0; "right" is +x and 90°.
    (sx / total)
        .atan2(sy / total)
        .to_degrees()
        .rem_euclid(360.0)
}

fn angle_gap(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

#[test]
fn frames_have_the_camera_shape_and_range() {
    for preset in Preset::ALL {
        let config = preset.env_config();
        let env = p2t::env::make_env(&config).unwrap();
        let frame = env.render();
        assert_eq!(frame.len(), config.image_side * config.image_side);
        assert!(frame.iter().all(|v| (0.0..=1.0).contains(v)));
        assert!(frame.contains(&1.0), "the link is drawn at full intensity");
        assert!(
            frame.iter().filter(|&&v| v == 0.0).count() > frame.len() / 2,
            "background is black"
        );
    }
    assert_eq!(Preset::Pendulum.env_config().image_side, 40);
    assert_eq!(Preset::DoublePendulum.env_config().image_side, 48);
}

#[test]
fn the_centroid_points_along_the_link() {
    let mut env = Pendulum::new(Preset::Pendulum.env_config()).unwrap();
    for degrees in [0.0f64, 45.0, 90.0, 135.0, 180.0, 250.0, 300.0] {
        env.set_state(&[degrees.to_radians(), 0.0]).unwrap();
        let seen = centroid_direction(&env.render(), 40);
        assert!(
            angle_gap(seen, degrees) < 3.0,
            "angle {degrees}: centroid at {seen}"
        );
    }
}

#[test]
fn the_down_pose_is_below_the_pivot_and_the_target_above() {
    let env = Pendulum::new(Preset::Pendulum.env_config()).unwrap();
    let frame = env.render();
    let lower: f32 = frame[20 * 40..].iter().sum();
    let upper: f32 = frame[..20 * 40].iter().sum();
    assert!(
        lower > 10.0 * upper,
        "down: lower half {lower}, upper half {upper}"
    );
    let target = env.target_frame().expect("a preset has a goal frame");
    let lower: f32 = target[20 * 40..].iter().sum();
    let upper: f32 = target[..20 * 40].iter().sum();
    assert!(
        upper > 10.0 * lower,
        "target: upper half {upper}, lower half {lower}"
    );
}

#[test]
fn two_link_frames_change_with_either_angle() {
    let mut arm = DoublePendulum::new(Preset::DoublePendulum.env_config()).unwrap();
    let base = arm.render();
    arm.set_state(&[0.3, 0.0, 0.0, 0.0]).unwrap();
    let first_moved = arm.render();
    arm.set_state(&[0.0, 0.3, 0.0, 0.0]).unwrap();
    let second_moved = arm.render();
    let diff = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f32>();
    assert!(diff(&base, &first_moved) > 5.0);
    assert!(diff(&base, &second_moved) > 5.0);
    assert!(diff(&first_moved, &second_moved) > 1.0);
    // Straight up: the centroid points up.
    arm.set_state(&[std::f64::consts::PI, 0.0, 0.0, 0.0])
        .unwrap();
    assert!(angle_gap(centroid_direction(&arm.render(), 48), 180.0) < 3.0);
}

#[test]
fn rendering_is_smooth_in_the_angle() {
    let mut env = Pendulum::new(Preset::Pendulum.env_config()).unwrap();
    let mut prev = env.render();
    for k in 1..=36 {
        env.set_state(&[(k as f64 * 10.0).to_radians(), 0.0])
            .unwrap();
        let frame = env.render();
        let change: f32 = frame.iter().zip(&prev).map(|(a, b)| (a - b).abs()).sum();
        assert!(change > 1.0 && change < 60.0, "step {k}: change {change}");
        prev = frame;
    }
}
