//! The camera's blur chosen by the system's reward rather than written into its description
//! (design §4).
//!
//! The goal cost is a distance to the goal frame, and whether nearer frames are better frames
//! depends on the camera: a pole 1–2 pixels wide (dm_control's pendulum) is as far from the goal
//! frame 30° off it as hanging, until the frames are blurred; a thick one (Pendulum-v1's) loses
//! what it shows under the same blur. Where the system reports a reward, the data already say
//! which view agrees with the task: each candidate blur ranks the frames by their blurred
//! distance to the blurred goal frame, and the one whose order agrees best with minus the
//! reward (Spearman's ρ, as the cost agreement) is what the trial's PCA sees.

use crate::data::Dataset;
use crate::ddm::feature_distance_sq;
use crate::pca::GaussianBlur;
use crate::settings::LearnConfig;

use super::cost_agreement::rank_correlation;

/// The frames a choice ranks at most, evenly spread over the data: enough for ρ to two
/// decimals, and a few seconds of blurring at most.
const FRAMES_RANKED: usize = 2_000;

/// What a trial's blur choice found: the blur chosen, and each candidate's agreement.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct BlurChoice {
    pub blur: f32,
    /// `(candidate, ρ)`, in the order of `blur_candidates`.
    pub agreements: Vec<(f32, f64)>,
}

impl BlurChoice {
    /// The line a run prints: each candidate's ρ, the chosen one marked.
    pub fn describe(&self) -> String {
        let each: Vec<String> = self
            .agreements
            .iter()
            .map(|(b, rho)| {
                let mark = if *b == self.blur { " (chosen)" } else { "" };
                format!("{b} px ρ {rho:.2}{mark}")
            })
            .collect();
        format!("  frame blur by the reward: {}", each.join(", "))
    }
}

/// The blur among `config.blur_candidates` whose view of `data` agrees best with the reward,
/// for the goal frame `target`; none where there are no candidates, no goal frame, or no
/// reward that varies over the data (the system's `frame_blur` then stands). A tie keeps the
/// candidate listed first.
pub(crate) fn choose_blur(
    config: &LearnConfig,
    data: &Dataset,
    target: Option<&[f32]>,
) -> Option<BlurChoice> {
    let target = target?;
    if config.blur_candidates.is_empty() || !config.system.measure.reports_reward() {
        return None;
    }
    let rows = ranked_rows(data);
    let task: Vec<f64> = rows.iter().map(|&row| -data.rewards()[row]).collect();
    let side = data.image_side();
    let agreements: Vec<(f32, f64)> = config
        .blur_candidates
        .iter()
        .map(|&blur| {
            let kernel = (blur > 0.0).then(|| GaussianBlur::new(side, blur));
            let view = |frame: &[f32]| -> Vec<f32> {
                match &kernel {
                    Some(kernel) => kernel.apply(frame),
                    None => frame.to_vec(),
                }
            };
            let goal = view(target);
            let distances: Vec<f64> = rows
                .iter()
                .map(|&row| feature_distance_sq(&view(data.frame(row)), &goal))
                .collect();
            (blur, rank_correlation(&distances, &task))
        })
        .collect();
    let best = agreements.iter().filter(|(_, rho)| rho.is_finite()).fold(
        None::<(f32, f64)>,
        |best, &(b, rho)| match best {
            Some((_, top)) if top >= rho => best,
            _ => Some((b, rho)),
        },
    )?;
    Some(BlurChoice {
        blur: best.0,
        agreements,
    })
}

/// The frames a period's reward led to (episode starts, which no step led to, left out), at
/// most [`FRAMES_RANKED`] of them evenly spread.
fn ranked_rows(data: &Dataset) -> Vec<usize> {
    let rows: Vec<usize> = data.rewarded_rows().collect();
    let stride = rows.len().div_ceil(FRAMES_RANKED).max(1);
    rows.into_iter().step_by(stride).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Episode;
    use crate::env::Preset;

    /// A camera that shows a thin thing: one bright pixel on the middle row, at column `at`.
    fn dot(side: usize, at: usize) -> Vec<f32> {
        let mut frame = vec![0.0; side * side];
        frame[(side / 2) * side + at] = 1.0;
        frame
    }

    /// The dot crossing the frame and back, rewarded by its nearness to the middle column:
    /// unblurred, every frame but the goal's is equally far from the goal frame.
    fn thin_data(config: &LearnConfig, rewards: impl Fn(usize) -> f64) -> Dataset {
        let side = config.system.image_side;
        let mut data = Dataset::new(config.system.clone(), 0, 0, 1).unwrap();
        for _ in 0..2 {
            let columns: Vec<usize> = (0..side).chain((0..side).rev()).collect();
            data.push_episode(Episode {
                frames: columns.iter().flat_map(|&c| dot(side, c)).collect(),
                states: Vec::new(),
                controls: vec![0.0; columns.len()],
                rewards: columns.iter().map(|&c| rewards(c)).collect(),
                angles: Vec::new(),
            })
            .unwrap();
        }
        data
    }

    #[test]
    fn a_thin_things_camera_is_blurred_where_the_reward_says_nearer_is_better() {
        let mut config = LearnConfig::for_preset(Preset::CartpoleSwingup);
        config.blur_candidates = vec![0.0, 3.0];
        let side = config.system.image_side;
        let middle = side / 2;
        let data = thin_data(&config, |c| -(c as f64 - middle as f64).abs());
        let goal = dot(side, middle);
        let choice = choose_blur(&config, &data, Some(&goal)).expect("a choice");
        assert_eq!(choice.blur, 3.0, "{choice:?}");
        let rho = |b: f32| choice.agreements.iter().find(|(c, _)| *c == b).unwrap().1;
        assert!(rho(3.0) > 0.6 && rho(0.0) < 0.3, "{choice:?}");
        assert!(
            choice.describe().contains("3 px ρ"),
            "{}",
            choice.describe()
        );

        // Nothing to choose by: no goal frame, no candidates, a reward that never varies.
        assert_eq!(choose_blur(&config, &data, None), None);
        let constant = thin_data(&config, |_| -1.0);
        assert_eq!(choose_blur(&config, &constant, Some(&goal)), None);
        config.blur_candidates.clear();
        assert_eq!(choose_blur(&config, &data, Some(&goal)), None);
    }
}
