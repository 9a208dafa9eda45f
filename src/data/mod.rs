//! Trajectories and datasets (§3), and the plain-text formats of the command-line tool.

mod csv;
mod trajectory;

pub use csv::{parse_number_list, read_controls_csv};
pub use trajectory::Trajectory;
