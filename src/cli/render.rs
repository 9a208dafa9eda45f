//! `p2t render`: what the camera sees.

use std::path::PathBuf;

use anyhow::{bail, Result};

use p2t::data::{parse_number_list, Trajectory};
use p2t::env::Renderer;
use p2t::report::{write_gif, write_gray_png, GifFrame};

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["angles", "trajectory"])))]
pub struct Args {
    /// Environment preset: pendulum, double-pendulum, pendulum-gravity, pendulum-swingup
    /// or cartpole-swingup.
    #[arg(long, default_value = "pendulum")]
    pub env: String,
    /// Joint angles in radians, `q1` or `q1,q2` (q2 relative to link 1); writes one PNG frame.
    #[arg(long, allow_hyphen_values = true)]
    pub angles: Option<String>,
    /// Cart position in metres from the mark, with --angles (cartpole-swingup only; default 0).
    #[arg(long, allow_hyphen_values = true, requires = "angles")]
    pub cart: Option<f64>,
    /// A trajectory CSV written by `p2t simulate`; writes an animated GIF.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Output file: `.png` for --angles, `.gif` for --trajectory.
    #[arg(long)]
    pub out: PathBuf,
    /// Enlarge the image this many times (nearest neighbour); 1 keeps the camera's resolution.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=32))]
    pub scale: u32,
}

pub fn run(args: Args) -> Result<()> {
    let (_, config) = super::env_config(&args.env)?;
    let renderer = Renderer::new(&config);
    let side = config.image_side;
    let scale = args.scale as usize;
    if let Some(text) = &args.angles {
        let joints = parse_number_list(text, "--angles")?;
        if joints.len() != config.links {
            bail!(
                "--angles: {} has {} joint(s), got {} angle(s)",
                args.env,
                config.links,
                joints.len()
            );
        }
        if args.cart.is_some() && config.cart.is_none() {
            bail!("--cart: {} has no cart", args.env);
        }
        let frame = renderer.render_at(&to_absolute(&joints), args.cart.unwrap_or(0.0));
        write_gray_png(&args.out, &frame, side, side, scale)?;
        eprintln!("rendered {side}×{side} frame -> {}", args.out.display());
    } else if let Some(path) = &args.trajectory {
        let trajectory = Trajectory::read_csv(path)?;
        if trajectory.links != config.links || trajectory.cart != config.cart.is_some() {
            let cart = |has: bool| if has { " on a cart" } else { "" };
            bail!(
                "{}: the trajectory has {} link(s){} but {} has {}{}",
                path.display(),
                trajectory.links,
                cart(trajectory.cart),
                args.env,
                config.links,
                cart(config.cart.is_some())
            );
        }
        let frames: Vec<Vec<f32>> = (0..trajectory.states.len())
            .map(|i| {
                renderer.render_at(&trajectory.absolute_angles(i), trajectory.cart_position(i))
            })
            .collect();
        let gif_frames: Vec<GifFrame> = frames
            .iter()
            .map(|f| GifFrame {
                pixels: f,
                width: side,
                height: side,
            })
            .collect();
        let seconds = if trajectory.dt > 0.0 {
            trajectory.dt
        } else {
            config.dt
        };
        write_gif(&args.out, &gif_frames, seconds, scale)?;
        eprintln!("rendered {} frames -> {}", frames.len(), args.out.display());
    }
    Ok(())
}

/// Joint angles (q2 relative to link 1) to absolute link angles.
fn to_absolute(joints: &[f64]) -> Vec<f64> {
    joints
        .iter()
        .scan(0.0, |acc, q| {
            *acc += q;
            Some(*acc)
        })
        .collect()
}
