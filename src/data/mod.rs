//! Trajectories and datasets (§3), and the plain-text formats of the command-line tool.

mod csv;
mod dataset;
pub mod npy;
mod trajectory;

pub use csv::{parse_number_list, read_controls_csv};
pub use dataset::{
    collect_random, collect_random_held, record_episode, Dataset, DatasetMeta, Episode, Triple,
};
pub use trajectory::Trajectory;
pub use trajectory::{episode_csv, has_cart};
