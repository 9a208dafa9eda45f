//! `p2t info`: a preset's parameters.

use anyhow::Result;

use p2t::settings::ModelChoiceRule;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Environment preset: pendulum, double-pendulum, pendulum-gravity, pendulum-swingup
    /// or cartpole-swingup.
    #[arg(long, default_value = "pendulum")]
    pub env: String,
}

pub fn run(args: Args) -> Result<()> {
    let (preset, c) = super::env_config(&args.env)?;
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!("environment   {preset}");
    println!("links         {}", c.links);
    println!("gravity       {} m/s²", c.gravity);
    println!("length        {} m", list(&c.length));
    println!("mass          {} kg", list(&c.mass));
    println!("friction      {} N·m·s/rad", list(&c.friction));
    match &c.cart {
        Some(cart) => {
            println!(
                "cart          {} kg, friction {} N·s/m, rail ±{} m between stops",
                cart.mass, cart.friction, cart.rail_half_length
            );
            println!("force limit   ±{} N on the cart", list(&c.u_max));
        }
        None => println!("torque limit  ±{} N·m", list(&c.u_max)),
    }
    println!(
        "control       {} s per period (zero-order hold), RK4 with {} sub-steps",
        c.dt, c.substeps
    );
    println!(
        "image         {0}×{0} grayscale, values in [0, 1]",
        c.image_side
    );
    let ddm = p2t::settings::paper_ddm(preset);
    let widths = |s: &[usize]| {
        s.iter()
            .map(|w| w.to_string())
            .collect::<Vec<_>>()
            .join("×")
    };
    println!(
        "model         PCA {}, encoder {}, decoder {}, predictor {}",
        ddm.pca_dim,
        widths(&ddm.encoder_sizes()),
        widths(&ddm.decoder_sizes()),
        widths(&ddm.predictor_sizes(c.links))
    );
    let origin = match preset {
        p2t::env::Preset::CartpoleSwingup => "p2t's architecture for the cart-pole",
        _ => "the paper's architecture",
    };
    println!(
        "parameters    {} ({origin}; trainable, PCA excluded)",
        ddm.n_params(c.links)
    );
    let learn = p2t::settings::LearnConfig::for_preset(preset);
    println!(
        "measure       {}, success {}",
        learn.system.measure.label(),
        learn.system.measure.success_rule()
    );
    if learn.ddm.previous_torque {
        println!(
            "p2t learn     predictor {} reading the previous torque too: {} parameters",
            widths(&learn.ddm.predictor_sizes(c.links)),
            learn.ddm.n_params(c.links)
        );
    }
    println!(
        "learning      {} trials of {} episodes × {} steps ({} frames per trial)",
        learn.trials,
        learn.episodes_per_trial,
        learn.episode_steps,
        learn.frames_per_trial()
    );
    println!("training      {}", training_budget(&learn.train));
    println!(
        "matmul        {}",
        p2t::nn::MatmulKernels::in_use().describe()
    );
    println!(
        "controller    NMPC over K = {} periods ({} s), λ = {}, at most {} L-BFGS-B iterations per solve",
        learn.nmpc.horizon,
        learn.nmpc.horizon as f64 * c.dt,
        learn.nmpc.lambda,
        learn.nmpc.max_iter
    );
    if learn.explore_hold > 1 || learn.pca_include_target {
        println!(
            "exploration   random torques held {} period(s){}",
            learn.explore_hold,
            if learn.pca_include_target {
                "; the target frame is part of the PCA fit"
            } else {
                ""
            }
        );
    }
    match learn.model_choice {
        ModelChoiceRule::Retrained => {}
        ModelChoiceRule::BetterPrediction => println!(
            "model choice  the previous trial's model where it predicts the newest episodes \
             better (better-prediction)"
        ),
        ModelChoiceRule::BetterEpisodes => println!(
            "model choice  the previous trial's model where its episodes ended nearer the \
             target, or scored better by the rewards the plan steers by (better-episodes)"
        ),
        ModelChoiceRule::BetterGreedy => println!(
            "model choice  the previous trial's model where its greedy data episode, from the \
             start the retrained model's had, fell less short of the task (better-greedy)"
        ),
        ModelChoiceRule::PairedEpisodes => println!(
            "model choice  the previous trial's model where its half of the trial's data \
             episodes, in pairs from one start with the retrained model's, fell less short of \
             the task (paired-episodes)"
        ),
    }
    Ok(())
}

/// A trial's training in words: its steps, step size and initialisation probes.
fn training_budget(train: &p2t::ddm::TrainConfig) -> String {
    let step_size = if train.lr_final < 1.0 {
        format!(
            "{:e} falling to {} of it along a half cosine",
            train.lr, train.lr_final
        )
    } else {
        format!("{:e}", train.lr)
    };
    let probes = if train.init_candidates > 1 {
        format!(
            ", after {} initialisations tried for {} steps each",
            train.init_candidates, train.init_probe_steps
        )
    } else {
        String::new()
    };
    format!(
        "at most {} Adam steps a trial at batch {}, step size {step_size}{probes}",
        train.max_steps, train.batch_size
    )
}
