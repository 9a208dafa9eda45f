//! Datasets (§3): recording, triples that never cross episodes, and the `.npy` folder format.

use p2t::data::{collect_random, npy, record_episode, Dataset};
use p2t::env::{make_env, Preset};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn random_dataset(preset: Preset, episodes: usize, steps: usize, seed: u64) -> Dataset {
    let config = preset.env_config();
    let mut env = make_env(&config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut data = Dataset::for_env(env.as_ref(), seed).unwrap();
    let mut start = ChaCha8Rng::seed_from_u64(seed + 1000);
    data.extend(collect_random(env.as_mut(), episodes, steps, &mut rng, &mut start).unwrap())
        .unwrap();
    data
}

fn seeded(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

#[test]
fn an_episode_has_one_more_frame_than_steps_and_ends_with_zero_torque() {
    let config = Preset::DoublePendulum.env_config();
    let mut env = make_env(&config).unwrap();
    let mut seen = Vec::new();
    let mut start = ChaCha8Rng::seed_from_u64(0);
    let episode = record_episode(env.as_mut(), 5, &mut start, |t, frames| {
        seen.push(frames.len() / (48 * 48));
        Ok(vec![100.0, -(t as f64)])
    })
    .unwrap();
    assert_eq!(seen, vec![1, 2, 3, 4, 5]);
    assert_eq!(episode.frames.len(), 6 * 48 * 48);
    assert_eq!(episode.states.len(), 6 * 4);
    assert_eq!(episode.states[..4], [0.0; 4]);
    // Clamped to the 6 N·m limit, recorded as applied; nothing after the last frame.
    assert_eq!(episode.controls[..2], [6.0, 0.0]);
    assert_eq!(episode.controls[8..10], [6.0, -4.0]);
    assert_eq!(episode.controls[10..], [0.0, 0.0]);
}

#[test]
fn random_torques_stay_in_the_limits_and_change_every_period() {
    let data = random_dataset(Preset::Pendulum, 2, 50, 4);
    assert_eq!(data.len(), 102);
    assert_eq!(data.episode_starts(), &[0, 51]);
    let u: Vec<f64> = data.controls().to_vec();
    assert!(u.iter().all(|v| v.abs() <= 6.0));
    assert!(u[..50].windows(2).all(|w| w[0] != w[1]));
    assert_eq!(u[50], 0.0);
    assert_eq!(data, random_dataset(Preset::Pendulum, 2, 50, 4));
    assert_ne!(data, random_dataset(Preset::Pendulum, 2, 50, 5));
}

#[test]
fn triples_never_cross_an_episode_boundary() {
    let mut data = random_dataset(Preset::Pendulum, 3, 4, 1);
    data.append(&random_dataset(Preset::Pendulum, 1, 2, 2))
        .unwrap();
    let starts = data.episode_starts().to_vec();
    assert_eq!(starts, vec![0, 5, 10, 15]);
    let triples = data.triples();
    assert_eq!(triples.len(), 3 * 4 + 2);
    let episode_of = |row: usize| starts.iter().rposition(|&s| s <= row).unwrap();
    for t in &triples {
        assert_eq!(episode_of(t.prev), episode_of(t.next), "{t:?}");
        assert_eq!(t.now + 1, t.next);
        let at_start = starts.contains(&t.now);
        assert_eq!(t.prev, if at_start { t.now } else { t.now - 1 }, "{t:?}");
    }
    // No triple predicts an episode's first frame from the previous episode.
    assert!(triples.iter().all(|t| !starts.contains(&t.next)));
}

#[test]
fn npy_round_trip_keeps_everything() {
    let dir = tempfile::tempdir().unwrap();
    let data = random_dataset(Preset::DoublePendulum, 2, 3, 9);
    data.save(dir.path()).unwrap();
    let back = Dataset::load(dir.path()).unwrap();
    assert_eq!(back, data);
    let frames = npy::read_f32(&dir.path().join("frames.npy")).unwrap();
    assert_eq!(frames.shape, vec![8, 48 * 48]);
    let starts = npy::read_i64(&dir.path().join("episodes.npy")).unwrap();
    assert_eq!(starts.data, vec![0, 4]);
    let meta = std::fs::read_to_string(dir.path().join("meta.json")).unwrap();
    assert!(
        meta.contains("\"name\": \"double-pendulum\"") && meta.contains("\"maker\": \"preset\""),
        "{meta}"
    );
}

#[test]
fn truncated_or_mismatched_files_are_named_in_the_error() {
    let dir = tempfile::tempdir().unwrap();
    random_dataset(Preset::Pendulum, 1, 3, 0)
        .save(dir.path())
        .unwrap();
    let frames = dir.path().join("frames.npy");
    let bytes = std::fs::read(&frames).unwrap();
    std::fs::write(&frames, &bytes[..bytes.len() - 10]).unwrap();
    let err = Dataset::load(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("frames.npy") && err.contains("truncated"),
        "{err}"
    );

    std::fs::write(&frames, &bytes).unwrap();
    let states = dir.path().join("states.npy");
    let good_states = std::fs::read(&states).unwrap();
    npy::write_f64(&states, &[4, 3], &[0.0; 12]).unwrap();
    let err = Dataset::load(dir.path()).unwrap_err().to_string();
    assert!(
        err.contains("states.npy") && err.contains("[4, 3]"),
        "{err}"
    );

    std::fs::write(&states, good_states).unwrap();
    std::fs::remove_file(dir.path().join("controls.npy")).unwrap();
    let err = Dataset::load(dir.path()).unwrap_err().to_string();
    assert!(err.contains("controls.npy"), "{err}");

    std::fs::write(&frames, b"not numpy").unwrap();
    let err = Dataset::load(dir.path()).unwrap_err().to_string();
    assert!(err.contains("frames.npy") && err.contains("magic"), "{err}");
}

#[test]
fn push_episode_rejects_an_episode_of_another_shape() {
    let mut data = random_dataset(Preset::Pendulum, 1, 2, 0);
    let other = random_dataset(Preset::DoublePendulum, 1, 2, 0);
    let episode = p2t::data::Episode {
        frames: other.frames().to_vec(),
        states: other.states().to_vec(),
        controls: other.controls().to_vec(),
        rewards: other.rewards().to_vec(),
        angles: other.angles().to_vec(),
    };
    assert!(data.push_episode(episode).is_err());
    assert!(data.append(&other).is_err());
}

#[test]
fn held_random_torques_change_every_hold_periods() {
    let config = Preset::PendulumGravity.env_config();
    let mut env = make_env(&config).unwrap();
    let held =
        p2t::data::collect_random_held(env.as_mut(), 2, 10, 3, &mut seeded(4), &mut seeded(0))
            .unwrap();
    for episode in &held {
        let u = &episode.controls;
        assert_eq!(u.len(), 11);
        for t in 0..10 {
            if t % 3 != 0 {
                assert_eq!(u[t], u[t - 1], "period {t} keeps the torque");
            }
        }
        assert_ne!(u[0], u[3], "a new draw every 3 periods");
        assert_eq!(u[10], 0.0);
    }
    // Holding for one period is exactly the fresh-draw collection.
    let once =
        p2t::data::collect_random_held(env.as_mut(), 2, 10, 1, &mut seeded(4), &mut seeded(0))
            .unwrap();
    let fresh = collect_random(env.as_mut(), 2, 10, &mut seeded(4), &mut seeded(0)).unwrap();
    assert_eq!(once, fresh);
    assert!(
        p2t::data::collect_random_held(env.as_mut(), 1, 5, 0, &mut seeded(4), &mut seeded(0))
            .is_err()
    );
}

#[test]
fn the_mirror_flips_each_frame_negates_each_input_and_is_what_the_system_gives_mirrored() {
    let data = random_dataset(Preset::CartpoleSwingup, 2, 6, 3);
    let both = data.with_mirror().unwrap();
    assert_eq!(both.len(), 2 * data.len());
    assert_eq!(both.episode_starts(), &[0, 7, 14, 21][..]);
    let side = data.image_side();
    let flip = |frame: &[f32]| -> Vec<f32> {
        frame
            .chunks_exact(side)
            .flat_map(|row| row.iter().rev().copied())
            .collect()
    };
    for i in 0..data.len() {
        let j = data.len() + i;
        assert_eq!(both.frame(j), flip(data.frame(i)).as_slice());
        assert_eq!(both.control(j), [-data.control(i)[0]]);
        assert_eq!(
            both.state(j),
            data.state(i),
            "states are copied for the records"
        );
    }
    // The cart-pole seen in a mirror is the cart-pole in the mirrored state: pole angle
    // −θ, cart at −x. So the mirrored episodes are ones it could have given.
    let config = Preset::CartpoleSwingup.env_config();
    let mut env = make_env(&config).unwrap();
    for i in [3, 5, 9] {
        let s = data.state(i).to_vec();
        env.set_state(&[-s[0], -s[1], -s[2], -s[3]]).unwrap();
        let mirrored = env.render();
        let gap = mirrored
            .iter()
            .zip(both.frame(data.len() + i))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(gap < 1e-4, "row {i}: the mirrored frame is off by {gap}");
    }
}
