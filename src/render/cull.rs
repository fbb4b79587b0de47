//! Conservative CPU occlusion culling for dense packings.
//!
//! The impostor shaders write `frag_depth`, which disables early depth testing, so every
//! sphere hidden deep inside a packing would still be shaded (on a software rasterizer
//! that dominates the frame time). Spheres are therefore processed front to back against a
//! coarse depth buffer: a sphere (or link) is dropped only if, in every coarse cell its
//! conservative screen footprint touches, an already accepted sphere is guaranteed to cover
//! the whole cell with a surface strictly nearer than the culled object's nearest point.

use glam::Vec3;

use super::Camera;

/// Coarse cell size in pixels.
const CELL: u32 = 2;

/// A pixel rectangle that does not restrict anything.
pub(crate) const FULL_RECT: [u16; 4] = [0, 0, u16::MAX, u16::MAX];

pub(crate) struct Culler {
    cw: usize,
    ch: usize,
    depth: Vec<f32>,
    eye: Vec3,
    right: Vec3,
    up: Vec3,
    fwd: Vec3,
    /// Focal length in pixels.
    f: f32,
    half_w: f32,
    half_h: f32,
    near: f32,
    order: Vec<(f32, u32)>,
    corners: Vec<f32>,
}

/// A footprint in coarse cells (inclusive) plus the nearest view depth.
struct Footprint {
    x0: usize,
    x1: usize,
    y0: usize,
    y1: usize,
}

impl Culler {
    pub(crate) fn new() -> Self {
        Self {
            cw: 0,
            ch: 0,
            depth: Vec::new(),
            eye: Vec3::ZERO,
            right: Vec3::X,
            up: Vec3::Y,
            fwd: Vec3::Z,
            f: 1.0,
            half_w: 0.0,
            half_h: 0.0,
            near: 0.0,
            order: Vec::new(),
            corners: Vec::new(),
        }
    }

    pub(crate) fn begin(&mut self, camera: &Camera, width: u32, height: u32) {
        self.cw = width.div_ceil(CELL) as usize;
        self.ch = height.div_ceil(CELL) as usize;
        self.depth.clear();
        self.depth.resize(self.cw * self.ch, f32::INFINITY);
        let (right, up, fwd) = camera.basis();
        self.eye = camera.eye();
        self.right = right;
        self.up = up;
        self.fwd = fwd;
        self.half_w = 0.5 * width as f32;
        self.half_h = 0.5 * height as f32;
        self.f = self.half_h / (0.5 * camera.fov_y).tan();
        self.near = camera.clip_planes().0;
    }

    /// View-space (x right, y up, z forward) coordinates.
    fn to_view(&self, p: Vec3) -> Vec3 {
        let d = p - self.eye;
        Vec3::new(d.dot(self.right), d.dot(self.up), d.dot(self.fwd))
    }

    /// Screen interval (pixels from the centre) covering view-space lateral coordinates
    /// `[lo, hi]` at any depth in `[zlo, zhi]` (`zlo > 0`).
    fn interval(&self, lo: f32, hi: f32, zlo: f32, zhi: f32) -> (f32, f32) {
        let a = if hi > 0.0 { hi / zlo } else { hi / zhi };
        let b = if lo < 0.0 { lo / zlo } else { lo / zhi };
        (b * self.f, a * self.f)
    }

    /// Conservative footprint of the view-space box `lo..hi`; None if it is entirely off
    /// screen; Err(()) if it crosses the near plane (cannot be culled).
    fn footprint(&self, lo: Vec3, hi: Vec3) -> Result<Option<Footprint>, ()> {
        if hi.z < self.near {
            return Ok(None); // behind the near plane: invisible
        }
        if lo.z <= self.near {
            return Err(());
        }
        let (x0, x1) = self.interval(lo.x, hi.x, lo.z, hi.z);
        let (y0, y1) = self.interval(lo.y, hi.y, lo.z, hi.z);
        // Pixel coordinates (y down).
        let px0 = self.half_w + x0;
        let px1 = self.half_w + x1;
        let py0 = self.half_h - y1;
        let py1 = self.half_h - y0;
        let w = (self.cw as u32 * CELL) as f32;
        let h = (self.ch as u32 * CELL) as f32;
        if px1 < 0.0 || py1 < 0.0 || px0 >= w || py0 >= h {
            return Ok(None);
        }
        let c = CELL as f32;
        Ok(Some(Footprint {
            x0: (px0.max(0.0) / c) as usize,
            x1: ((px1 / c) as usize).min(self.cw - 1),
            y0: (py0.max(0.0) / c) as usize,
            y1: ((py1 / c) as usize).min(self.ch - 1),
        }))
    }

    /// Pixel rectangle `[x0, y0, x1, y1)` of the cells of `fp` where something whose nearest
    /// view depth is `znear` is not certainly hidden; None if it is hidden everywhere.
    fn visible_rect(&self, fp: &Footprint, znear: f32) -> Option<[u16; 4]> {
        let (mut x0, mut x1, mut y0, mut y1) = (usize::MAX, 0, usize::MAX, 0);
        for cy in fp.y0..=fp.y1 {
            let row = &self.depth[cy * self.cw + fp.x0..=cy * self.cw + fp.x1];
            let Some(first) = row.iter().position(|&d| d >= znear) else {
                continue;
            };
            let last = row.iter().rposition(|&d| d >= znear).unwrap_or(first);
            x0 = x0.min(fp.x0 + first);
            x1 = x1.max(fp.x0 + last);
            y0 = y0.min(cy);
            y1 = cy;
        }
        if x0 == usize::MAX {
            return None;
        }
        let c = CELL as usize;
        let px = |v: usize| v.saturating_mul(c).min(u16::MAX as usize) as u16;
        Some([px(x0), px(y0), px(x1 + 1), px(y1 + 1)])
    }

    /// Record a sphere (view-space centre `c`, radius `r`) as occluder: every cell whose four
    /// corners lie inside the silhouette gets (at most) the largest exact hit depth of the
    /// corner rays. That is a true upper bound over the whole cell: in (X, Y, 1/z) space the
    /// sphere is a convex body, so 1/z of its front surface is concave and its minimum over a
    /// cell is attained at a corner.
    fn rasterize(&mut self, c: Vec3, r: f32, fp: &Footprint) {
        if c.z - r <= self.near || fp.x1 < fp.x0 || fp.y1 < fp.y0 {
            return;
        }
        // Too small to cover a full cell anyway.
        if 2.0 * r * self.f / c.z < 2.0 * CELL as f32 {
            return;
        }
        let (cx, cy, cz) = (c.x as f64, c.y as f64, c.z as f64);
        let r = r as f64;
        let cc = cx * cx + cy * cy + cz * cz - r * r;
        let f = self.f as f64;
        let (hw, hh) = (self.half_w as f64, self.half_h as f64);
        let nx = fp.x1 - fp.x0 + 2; // corners per row
        let ny = fp.y1 - fp.y0 + 2;
        self.corners.clear();
        self.corners.reserve(nx * ny);
        for gy in 0..ny {
            let yy = (hh - ((fp.y0 + gy) as u32 * CELL) as f64) / f;
            for gx in 0..nx {
                let xx = (((fp.x0 + gx) as u32 * CELL) as f64 - hw) / f;
                // Ray P = z (xx, yy, 1): first hit with |P − C| = r.
                let a = xx * xx + yy * yy + 1.0;
                let b = xx * cx + yy * cy + cz;
                let disc = b * b - a * cc;
                self.corners.push(if disc >= 0.0 {
                    ((b - disc.sqrt()) / a) as f32
                } else {
                    f32::INFINITY
                });
            }
        }
        let eps = 1e-5 * c.z + 1e-3 * r as f32;
        for gy in 0..ny - 1 {
            let row = &self.corners[gy * nx..(gy + 2) * nx];
            let cell_row = (fp.y0 + gy) * self.cw;
            for gx in 0..nx - 1 {
                let d = row[gx]
                    .max(row[gx + 1])
                    .max(row[nx + gx])
                    .max(row[nx + gx + 1]);
                if d.is_finite() {
                    let cell = &mut self.depth[cell_row + fp.x0 + gx];
                    *cell = cell.min(d + eps);
                }
            }
        }
    }

    /// Indices of the spheres (given as centre, radius) that may be visible, front to back,
    /// each with the pixel rectangle outside which it is certainly hidden.
    pub(crate) fn cull_spheres(
        &mut self,
        n: usize,
        sphere: impl Fn(usize) -> (Vec3, f32),
        out: &mut Vec<(u32, [u16; 4])>,
    ) {
        out.clear();
        self.order.clear();
        for i in 0..n {
            let (c, _) = sphere(i);
            self.order.push(((c - self.eye).dot(self.fwd), i as u32));
        }
        self.order.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let order = std::mem::take(&mut self.order);
        for &(_, i) in &order {
            let (c, r) = sphere(i as usize);
            let v = self.to_view(c);
            let rv = Vec3::splat(r);
            match self.footprint(v - rv, v + rv) {
                Ok(None) => continue,
                Err(()) => out.push((i, FULL_RECT)),
                Ok(Some(fp)) => {
                    if let Some(rect) = self.visible_rect(&fp, v.z - r) {
                        out.push((i, rect));
                        self.rasterize(v, r, &fp);
                    }
                }
            }
        }
        self.order = order;
    }

    /// Pixel rectangle outside which a capsule `a`–`b` of radius `r` is certainly hidden, None
    /// if it is hidden everywhere (call after `cull_spheres`).
    pub(crate) fn capsule_rect(&self, a: Vec3, b: Vec3, r: f32) -> Option<[u16; 4]> {
        let va = self.to_view(a);
        let vb = self.to_view(b);
        let rv = Vec3::splat(r);
        match self.footprint(va.min(vb) - rv, va.max(vb) + rv) {
            Ok(None) => None,
            Err(()) => Some(FULL_RECT),
            Ok(Some(fp)) => self.visible_rect(&fp, va.z.min(vb.z) - r),
        }
    }
}
