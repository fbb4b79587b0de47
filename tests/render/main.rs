//! Rendering, view building and explorer tests (run on Mesa lavapipe without a GPU).
#![cfg(feature = "render")]

mod common;
mod frame;
mod view;
#[cfg(feature = "gui")]
mod app;
