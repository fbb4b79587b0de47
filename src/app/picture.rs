//! The 3-D view's pictures drawn on their own wgpu device, in their own thread, for windows on a
//! software rasterizer.
//!
//! Lavapipe presents a window frame by waiting for everything its queue holds and then sending
//! the pixels to the X server, all inside the window thread's present. A picture drawn on the
//! window's own queue therefore sits in every frame's critical path: egui's layout, then the
//! spheres and egui's shapes rasterized, then the copy to the server, one after the other. Here
//! the spheres are rasterized on a second device while the window lays out and presents; the
//! window uploads the finished pixels (a 2.8 MB copy at most) and blits them.

use super::sim::Latest;
use crate::render::view::{ViewData, ViewOptions};
use crate::render::{Camera, MSAA_SAMPLES, Renderer};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};

/// What a picture shows: step, options, camera, size in pixels, antialiased.
pub type PictureKey = (u64, ViewOptions, Camera, (u32, u32), bool);

/// A picture to draw.
pub struct PictureJob {
    pub key: PictureKey,
    pub view: Arc<ViewData>,
}

/// A drawn picture (RGBA, sRGB-encoded, no colour bar), or why it could not be drawn.
pub struct Picture {
    pub key: PictureKey,
    pub image: Result<image::RgbaImage, String>,
}

#[derive(Default)]
struct Inbox {
    job: Option<PictureJob>,
    quit: bool,
}

/// The window's side of the picture thread. Jobs are latest-wins: a job not yet started is
/// replaced by a newer one (the camera moved on), so the thread never works on a stale view.
pub struct PictureThread {
    inbox: Arc<(Mutex<Inbox>, Condvar)>,
    done: Latest<Picture>,
    /// A job was sent and its picture has not been taken yet.
    pending: Option<PictureKey>,
    /// The device could not be made or a picture failed: the window draws in its own frame.
    failed: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl PictureThread {
    /// Starts the thread; it makes its device at once. `notify` is called when a picture is
    /// ready (the window repaints to show it).
    pub fn spawn(notify: Box<dyn Fn() + Send>) -> PictureThread {
        let inbox: Arc<(Mutex<Inbox>, Condvar)> = Arc::default();
        let done = Latest::default();
        let failed = Arc::new(AtomicBool::new(false));
        let (inbox2, done2, failed2) = (inbox.clone(), done.clone(), failed.clone());
        let thread = std::thread::Builder::new()
            .name("fivefold-picture".into())
            .spawn(move || {
                let mut renderer = match Renderer::new_headless() {
                    Ok(r) => r,
                    Err(_) => {
                        failed2.store(true, Ordering::SeqCst);
                        notify();
                        return;
                    }
                };
                loop {
                    let job = {
                        let (lock, cv) = &*inbox2;
                        let mut g = lock.lock().unwrap_or_else(|e| e.into_inner());
                        loop {
                            if g.quit {
                                return;
                            }
                            if let Some(j) = g.job.take() {
                                break j;
                            }
                            g = cv.wait(g).unwrap_or_else(|e| e.into_inner());
                        }
                    };
                    let (_, opts, camera, (w, h), fine) = job.key;
                    let mut frame = job.view.frame(&opts, camera);
                    // The window paints its own colour bar over the picture.
                    frame.colorbar = None;
                    let samples = if fine { MSAA_SAMPLES } else { 1 };
                    let image = renderer
                        .render_rgba_samples(&frame, w, h, samples)
                        .map_err(|e| e.to_string());
                    if image.is_err() {
                        failed2.store(true, Ordering::SeqCst);
                    }
                    done2.put(Arc::new(Picture {
                        key: job.key,
                        image,
                    }));
                    notify();
                }
            })
            .expect("spawning the picture thread");
        PictureThread {
            inbox,
            done,
            pending: None,
            failed,
            thread: Some(thread),
        }
    }

    /// Asks for `key` unless it is already asked for.
    pub fn request(&mut self, key: PictureKey, view: &Arc<ViewData>) {
        if self.pending.as_ref() == Some(&key) {
            return;
        }
        let (lock, cv) = &*self.inbox;
        lock.lock().unwrap_or_else(|e| e.into_inner()).job = Some(PictureJob {
            key,
            view: view.clone(),
        });
        cv.notify_one();
        self.pending = Some(key);
    }

    /// The newest finished picture, if one came since the last call.
    pub fn take(&mut self) -> Option<Arc<Picture>> {
        let p = self.done.take()?;
        if self.pending.as_ref() == Some(&p.key) {
            self.pending = None;
        }
        Some(p)
    }

    /// A picture is asked for and not yet taken.
    pub fn busy(&self) -> bool {
        self.pending.is_some() && !self.failed()
    }

    /// The thread cannot draw (no device, or a picture failed).
    pub fn failed(&self) -> bool {
        self.failed.load(Ordering::SeqCst)
    }
}

impl Drop for PictureThread {
    fn drop(&mut self) {
        let (lock, cv) = &*self.inbox;
        lock.lock().unwrap_or_else(|e| e.into_inner()).quit = true;
        cv.notify_one();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
