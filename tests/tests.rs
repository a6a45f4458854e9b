//! windcap's integration tests, one binary, one module per stage.

mod author;
mod bind;
mod cli;
mod cluster;
mod common;
mod footage;
mod golden;
mod hardening;
mod mask;
mod mesh;
mod render;
mod skeleton;
mod synth;
mod track;
