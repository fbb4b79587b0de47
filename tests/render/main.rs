//! Rendering, view building and explorer tests (run on Mesa lavapipe without a GPU).
#![cfg(feature = "render")]

#[cfg(feature = "gui")]
mod app;
mod common;
mod frame;
#[cfg(feature = "gui")]
mod kittest;
mod view;
