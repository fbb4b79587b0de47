//! Rendering, view building and explorer tests (run on Mesa lavapipe without a GPU).
#![cfg(feature = "render")]

#[cfg(feature = "gui")]
mod app;
mod common;
#[cfg(feature = "gui")]
mod flow;
mod frame;
#[cfg(feature = "gui")]
mod kittest;
#[cfg(all(feature = "gui", feature = "rerun"))]
mod kittest_rerun;
#[cfg(all(feature = "gui", feature = "rerun"))]
#[path = "../record/receiver.rs"]
mod receiver;
mod video;
mod view;
