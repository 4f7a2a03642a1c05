//! Every pixel's line of sight, as its points in the ejection plane and in
//! the background plane: exact on a coarse grid, bilinear in between (lines
//! of sight vary smoothly across the sensor), with the lighting evaluated
//! at the same nodes.

use model::camera::{Camera, RawPixel};
use nalgebra::{Point2, Point3};

use crate::render::camera::ray_to_plane;
use crate::render::lighting::Lights;

/// Grid step of [`RayGrid`], pixels.
const GRID_STEP: usize = 8;

/// Lines of sight of every pixel.
#[derive(Debug, Clone)]
pub struct RayGrid {
    width: usize,
    height: usize,
    gw: usize,
    /// Ejection-plane point per grid node.
    plane: Vec<Point3<f64>>,
    /// Lighting per grid node: horizontal irradiance of the background and
    /// the spotlights' irradiance in the ejection plane (for the haze).
    light: Vec<[f64; 2]>,
    /// Background-plane point per grid node.
    ground: Vec<Point3<f64>>,
    depth_m: f64,
}

impl RayGrid {
    /// Lines of sight of `cam`, meeting the ejection plane z = 0 and the
    /// background plane z = −`depth_m`.
    pub fn new(cam: &Camera, depth_m: f64) -> Self {
        let (w, h) = (cam.lens.width_px as usize, cam.lens.height_px as usize);
        let gw = w / GRID_STEP + 2;
        let gh = h / GRID_STEP + 2;
        let mut plane = Vec::with_capacity(gw * gh);
        let mut ground = Vec::with_capacity(gw * gh);
        for gy in 0..gh {
            for gx in 0..gw {
                let raw = RawPixel(Point2::new(
                    (gx * GRID_STEP) as f64,
                    (gy * GRID_STEP) as f64,
                ));
                // A camera tilted so far that a line of sight misses a plane
                // is rejected by the scenario's ranges; fall back to a far
                // point rather than fail.
                let far = Point3::new(1e3, 1e3, 0.0);
                plane.push(ray_to_plane(cam, raw, 0.0).unwrap_or(far));
                ground.push(ray_to_plane(cam, raw, -depth_m).unwrap_or(far));
            }
        }
        RayGrid {
            width: w,
            height: h,
            gw,
            plane,
            ground,
            light: Vec::new(),
            depth_m,
        }
    }

    /// Evaluates the lighting at the grid nodes; it varies over tens of
    /// centimetres, so the renderer interpolates it between nodes.
    pub fn with_lights(mut self, lights: &Lights) -> Self {
        self.light = self
            .ground
            .iter()
            .zip(&self.plane)
            .map(|(g, p)| [lights.horizontal_irradiance(g), lights.spot_irradiance(p)])
            .collect();
        self
    }

    /// Evaluates `f` at every grid node: `f(ground point, plane point)`.
    pub fn node_values(&self, f: impl Fn(&Point3<f64>, &Point3<f64>) -> f64 + Sync) -> Vec<f64> {
        use rayon::prelude::*;
        self.ground
            .par_iter()
            .zip(&self.plane)
            .map(|(g, p)| f(g, p))
            .collect()
    }

    /// Bilinear interpolation of node `values` along row `y`, into `out`
    /// (one value per pixel): the fast path for whole-image fields.
    pub fn upsample_row(&self, values: &[f64], y: usize, out: &mut [f64]) {
        let gy = y / GRID_STEP;
        let fy = (y % GRID_STEP) as f64 / GRID_STEP as f64;
        let top = &values[gy * self.gw..(gy + 1) * self.gw];
        let bottom = &values[(gy + 1) * self.gw..(gy + 2) * self.gw];
        let column: Vec<f64> = top
            .iter()
            .zip(bottom)
            .map(|(a, b)| a + (b - a) * fy)
            .collect();
        for (x, o) in out.iter_mut().enumerate() {
            let gx = x / GRID_STEP;
            let fx = (x % GRID_STEP) as f64 / GRID_STEP as f64;
            *o = column[gx] + (column[gx + 1] - column[gx]) * fx;
        }
    }

    /// One coordinate of the plane points (`plane = true`) or of the ground
    /// points at every node (`axis` 0 for x, 1 for y).
    pub fn node_coordinate(&self, plane: bool, axis: usize) -> Vec<f64> {
        let pts = if plane { &self.plane } else { &self.ground };
        pts.iter().map(|p| p[axis]).collect()
    }

    /// The background and ejection-plane irradiances at every node.
    pub fn node_lighting(&self) -> (Vec<f64>, Vec<f64>) {
        (
            self.light.iter().map(|l| l[0]).collect(),
            self.light.iter().map(|l| l[1]).collect(),
        )
    }

    /// The depth of the background plane below the ejection plane, m.
    pub fn depth_m(&self) -> f64 {
        self.depth_m
    }

    /// Bilinear interpolation at pixel (x, y) of values at the grid nodes.
    pub fn interpolate(&self, values: &[f64], x: usize, y: usize) -> f64 {
        let (gx, gy) = (x / GRID_STEP, y / GRID_STEP);
        let fx = (x % GRID_STEP) as f64 / GRID_STEP as f64;
        let fy = (y % GRID_STEP) as f64 / GRID_STEP as f64;
        let i = gy * self.gw + gx;
        let a = values[i] * (1.0 - fx) + values[i + 1] * fx;
        let b = values[i + self.gw] * (1.0 - fx) + values[i + self.gw + 1] * fx;
        a * (1.0 - fy) + b * fy
    }

    fn interp(&self, grid: &[Point3<f64>], x: usize, y: usize) -> Point3<f64> {
        let (gx, gy) = (x / GRID_STEP, y / GRID_STEP);
        let fx = (x % GRID_STEP) as f64 / GRID_STEP as f64;
        let fy = (y % GRID_STEP) as f64 / GRID_STEP as f64;
        let i = gy * self.gw + gx;
        let a = grid[i].coords * (1.0 - fx) + grid[i + 1].coords * fx;
        let b = grid[i + self.gw].coords * (1.0 - fx) + grid[i + self.gw + 1].coords * fx;
        Point3::from(a * (1.0 - fy) + b * fy)
    }

    /// Where pixel (x, y)'s line of sight meets the ejection plane.
    pub fn plane_point(&self, x: usize, y: usize) -> Point3<f64> {
        self.interp(&self.plane, x, y)
    }

    /// Where pixel (x, y)'s line of sight meets the background plane.
    pub fn ground_point(&self, x: usize, y: usize) -> Point3<f64> {
        self.interp(&self.ground, x, y)
    }

    /// The point at height `z` on pixel (x, y)'s line of sight (straight
    /// between its plane and ground points).
    pub fn point_at_height(&self, x: usize, y: usize, z: f64) -> Point3<f64> {
        let a = self.plane_point(x, y);
        let b = self.ground_point(x, y);
        a + (b - a) * (z / -self.depth_m)
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small_cam() -> Camera {
        crate::render::camera::small_test_camera()
    }

    #[test]
    fn ray_grid_points_project_back_to_their_pixels() {
        let cam = small_cam();
        let rays = RayGrid::new(&cam, 0.8);
        for (x, y) in [(0, 0), (13, 101), (199, 199), (77, 3)] {
            for p in [
                rays.plane_point(x, y),
                rays.ground_point(x, y),
                rays.point_at_height(x, y, -0.3),
            ] {
                let q = cam.project(&p).unwrap().0;
                assert!(
                    (q.x - x as f64).abs() < 0.02 && (q.y - y as f64).abs() < 0.02,
                    "{x},{y}: {q}"
                );
            }
        }
    }
}
