//! An ensemble of predictors planned on together: its NMPC problem is the mean of its members'
//! problems over one torque sequence, and one member is that member, bit for bit.

use crate::control_support::{orthogonal_predictor, predictor_sizes_for, random_vector};
use p2t::control::{Ensemble, LatentModel, MlpPredictor, NmpcProblem};
use p2t::ddm::{RewardFit, RewardHead};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const U_MAX: f64 = 4.0;
const HORIZON: usize = 5;
const LAMBDA: f64 = 0.01;
const RATE: f64 = 0.3;

/// One member: a random predictor, its reward head, its target and its two features.
struct Member {
    predictor: MlpPredictor,
    head: RewardHead,
    z_ref: Vec<f64>,
    z_prev: Vec<f64>,
    z_now: Vec<f64>,
}

fn member(links: usize, seed: u64) -> Member {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sizes = predictor_sizes_for(links, true);
    let n_z = *sizes.last().unwrap();
    let mlp = orthogonal_predictor(&sizes, &mut rng);
    let width = RewardHead::input(n_z, links).width();
    let net = orthogonal_predictor(&[width, 16, 16, 1], &mut rng);
    let fit = RewardFit {
        rmse: 0.1,
        r2: 0.9,
        train_periods: 90,
        validation_periods: 10,
    };
    let goal_scale = rng.random_range(0.5..2.0);
    Member {
        predictor: MlpPredictor::new(&mlp, &vec![U_MAX; links]).unwrap(),
        head: RewardHead::from_parts(net, n_z, links, -1.0, 2.0, goal_scale, fit).unwrap(),
        z_ref: random_vector(n_z, &mut rng),
        z_prev: random_vector(n_z, &mut rng),
        z_now: random_vector(n_z, &mut rng),
    }
}

/// A member's own problem, with its reward head and the feature-rate penalty.
fn alone<M: LatentModel>(model: M, m: &Member, links: usize, u_prev: &[f64]) -> NmpcProblem<M> {
    let mut problem = NmpcProblem::new(model, HORIZON, LAMBDA, &vec![U_MAX; links], &m.z_ref)
        .unwrap()
        .with_rate_weight(RATE)
        .unwrap()
        .with_reward(&m.head, 0.7, true)
        .unwrap();
    problem.set_features(&m.z_prev, &m.z_now, u_prev).unwrap();
    problem
}

/// The members' features, targets or anything else of theirs, end to end.
fn joined(members: &[Member], part: impl Fn(&Member) -> &[f64]) -> Vec<f64> {
    members.iter().flat_map(|m| part(m).to_vec()).collect()
}

/// The ensemble's problem, averaged over its members.
fn together(
    members: &[Member],
    links: usize,
    u_prev: &[f64],
) -> NmpcProblem<Ensemble<MlpPredictor>> {
    let model = Ensemble::new(members.iter().map(|m| m.predictor.clone()).collect()).unwrap();
    let heads: Vec<(&RewardHead, usize)> =
        members.iter().map(|m| (&m.head, m.z_ref.len())).collect();
    let z_ref = joined(members, |m| &m.z_ref);
    let mut problem = NmpcProblem::new(model, HORIZON, LAMBDA, &vec![U_MAX; links], &z_ref)
        .unwrap()
        .with_rate_weight(RATE)
        .unwrap()
        .with_rewards(&heads, 0.7, true)
        .unwrap()
        .averaged_over(members.len())
        .unwrap();
    problem
        .set_features(
            &joined(members, |m| &m.z_prev),
            &joined(members, |m| &m.z_now),
            u_prev,
        )
        .unwrap();
    problem
}

fn torques(links: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut draw =
        |n: usize| -> Vec<f64> { (0..n).map(|_| rng.random_range(-U_MAX..U_MAX)).collect() };
    (draw(links), draw(HORIZON * links))
}

#[test]
fn one_member_is_that_member_bit_for_bit() {
    for links in [1, 2] {
        let m = member(links, 11 + links as u64);
        let (u_prev, u) = torques(links, 3);
        let mut bare = alone(m.predictor.clone(), &m, links, &u_prev);
        let mut single = together(std::slice::from_ref(&m), links, &u_prev);
        let (mut g_bare, mut g_single) = (vec![0.0; u.len()], vec![0.0; u.len()]);
        let c_bare = bare.cost_and_gradient(&u, &mut g_bare).unwrap();
        let c_single = single.cost_and_gradient(&u, &mut g_single).unwrap();
        assert_eq!(c_bare.to_bits(), c_single.to_bits(), "links {links}");
        assert_eq!(g_bare, g_single, "links {links}");
        assert_eq!(bare.predictions(), single.predictions());
    }
}

#[test]
fn the_ensembles_cost_and_gradient_are_the_mean_of_its_members() {
    for links in [1, 2] {
        let members: Vec<Member> = (0..3).map(|j| member(links, 40 + j)).collect();
        let (u_prev, u) = torques(links, 5);
        let mut ensemble = together(&members, links, &u_prev);
        let mut gradient = vec![0.0; u.len()];
        let cost = ensemble.cost_and_gradient(&u, &mut gradient).unwrap();
        let (mut mean_cost, mut mean_gradient) = (0.0, vec![0.0; u.len()]);
        let n = members.len() as f64;
        for m in &members {
            let mut own = alone(m.predictor.clone(), m, links, &u_prev);
            let mut g = vec![0.0; u.len()];
            mean_cost += own.cost_and_gradient(&u, &mut g).unwrap() / n;
            mean_gradient
                .iter_mut()
                .zip(&g)
                .for_each(|(a, b)| *a += b / n);
        }
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0);
        assert!(
            close(cost, mean_cost),
            "links {links}: {cost} vs {mean_cost}"
        );
        for (i, (a, b)) in gradient.iter().zip(&mean_gradient).enumerate() {
            assert!(close(*a, *b), "links {links}, coordinate {i}: {a} vs {b}");
        }
        // Members that disagree: the ensemble's cost is not any one member's.
        let first = alone(members[0].predictor.clone(), &members[0], links, &u_prev)
            .cost(&u)
            .unwrap();
        assert!(!close(cost, first), "links {links}");
    }
}

#[test]
fn members_must_take_the_same_torques_and_reward_heads_fill_the_feature() {
    let (one, two) = (member(1, 1), member(2, 2));
    let err = Ensemble::new(vec![one.predictor.clone(), two.predictor.clone()])
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("torque"), "{err}");
    assert!(Ensemble::<MlpPredictor>::new(Vec::new()).is_err());
    let model = Ensemble::new(vec![one.predictor.clone(), one.predictor.clone()]).unwrap();
    let z_ref = joined(&[member(1, 1), member(1, 1)], |m| &m.z_ref);
    let err = NmpcProblem::new(model, HORIZON, LAMBDA, &[U_MAX], &z_ref)
        .unwrap()
        .with_rewards(&[(&one.head, one.z_ref.len())], 1.0, true)
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("reward heads read"), "{err}");
}
