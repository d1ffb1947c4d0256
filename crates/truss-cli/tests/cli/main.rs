//! The `truss` binary as a user runs it: one test binary, a module per area (as ripgrep lays its tests out).

mod common;
mod detect;
mod grow;
mod layout;
mod pick;
mod pick_sim;
mod recording;
mod reliability;
mod ripeness;
mod row;
mod stereo;
mod stereo_sim;
mod store;
mod val;
