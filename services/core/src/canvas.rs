//! A tiny software rasteriser for pictures of episodes: filled polygons, lines and circles on an
//! RGB canvas, saved as PNG. Enough to draw the 2D environments the way Gymnasium's pygame
//! renderer does and a side projection of the Humanoid's geoms, with no graphics stack.

use std::io::BufWriter;
use std::path::Path;

pub type Rgb = [u8; 3];

#[derive(Clone)]
pub struct Canvas {
    pub width: usize,
    pub height: usize,
    pixels: Vec<u8>,
}

impl Canvas {
    pub fn new(width: usize, height: usize, background: Rgb) -> Self {
        let mut pixels = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            pixels.extend_from_slice(&background);
        }
        Canvas { width, height, pixels }
    }

    #[inline]
    pub fn put(&mut self, x: i64, y: i64, color: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = (y as usize * self.width + x as usize) * 3;
            self.pixels[i..i + 3].copy_from_slice(&color);
        }
    }

    pub fn pixel(&self, x: usize, y: usize) -> Rgb {
        let i = (y * self.width + x) * 3;
        [self.pixels[i], self.pixels[i + 1], self.pixels[i + 2]]
    }

    /// Fills a simple polygon (any winding, even-odd rule) given in pixel coordinates,
    /// y growing downwards; pixel centres inside are painted.
    pub fn fill_polygon(&mut self, points: &[(f64, f64)], color: Rgb) {
        if points.len() < 3 {
            return;
        }
        let y_min = points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min).floor().max(0.0) as i64;
        let y_max = points.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max).ceil().min(self.height as f64) as i64;
        let mut crossings: Vec<f64> = Vec::with_capacity(8);
        for y in y_min..y_max {
            let yc = y as f64 + 0.5;
            crossings.clear();
            for i in 0..points.len() {
                let (a, b) = (points[i], points[(i + 1) % points.len()]);
                if (a.1 <= yc) != (b.1 <= yc) {
                    crossings.push(a.0 + (yc - a.1) / (b.1 - a.1) * (b.0 - a.0));
                }
            }
            crossings.sort_by(|a, b| a.total_cmp(b));
            for pair in crossings.chunks_exact(2) {
                let x0 = (pair[0] - 0.5).ceil().max(0.0) as i64;
                let x1 = (pair[1] - 0.5).floor().min(self.width as f64 - 1.0) as i64;
                for x in x0..=x1 {
                    self.put(x, y, color);
                }
            }
        }
    }

    /// Draws the outline of a closed polygon.
    pub fn stroke_polygon(&mut self, points: &[(f64, f64)], color: Rgb, thickness: f64) {
        for i in 0..points.len() {
            self.line(points[i], points[(i + 1) % points.len()], color, thickness);
        }
    }

    /// A line of the given thickness (a thin quad; 1 pixel at least).
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), color: Rgb, thickness: f64) {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len = (dx * dx + dy * dy).sqrt();
        if len < 1e-9 {
            self.fill_circle(a, thickness / 2.0, color);
            return;
        }
        let half = thickness.max(1.0) / 2.0;
        let (nx, ny) = (-dy / len * half, dx / len * half);
        self.fill_polygon(&[(a.0 + nx, a.1 + ny), (b.0 + nx, b.1 + ny), (b.0 - nx, b.1 - ny), (a.0 - nx, a.1 - ny)], color);
    }

    pub fn fill_circle(&mut self, c: (f64, f64), r: f64, color: Rgb) {
        let r = r.max(0.5);
        for y in (c.1 - r).floor() as i64..=(c.1 + r).ceil() as i64 {
            for x in (c.0 - r).floor() as i64..=(c.0 + r).ceil() as i64 {
                let (px, py) = (x as f64 + 0.5 - c.0, y as f64 + 0.5 - c.1);
                if px * px + py * py <= r * r {
                    self.put(x, y, color);
                }
            }
        }
    }

    /// A capsule: two circles joined by a thick line.
    pub fn capsule(&mut self, a: (f64, f64), b: (f64, f64), r: f64, color: Rgb) {
        self.line(a, b, color, 2.0 * r);
        self.fill_circle(a, r, color);
        self.fill_circle(b, r, color);
    }

    /// Copies `other` into this canvas with its top-left corner at (x, y).
    pub fn blit(&mut self, other: &Canvas, x: usize, y: usize) {
        for row in 0..other.height.min(self.height.saturating_sub(y)) {
            let w = other.width.min(self.width.saturating_sub(x));
            let src = row * other.width * 3;
            let dst = ((y + row) * self.width + x) * 3;
            self.pixels[dst..dst + w * 3].copy_from_slice(&other.pixels[src..src + w * 3]);
        }
    }

    /// Frames side by side (a filmstrip), in rows of at most `per_row`.
    pub fn filmstrip(frames: &[Canvas], per_row: usize, gap: usize) -> Canvas {
        let Some(first) = frames.first() else { return Canvas::new(1, 1, [255; 3]) };
        let per_row = per_row.clamp(1, frames.len());
        let rows = frames.len().div_ceil(per_row);
        let mut out = Canvas::new(
            per_row * first.width + (per_row - 1) * gap,
            rows * first.height + (rows - 1) * gap,
            [255, 255, 255],
        );
        for (i, f) in frames.iter().enumerate() {
            out.blit(f, (i % per_row) * (first.width + gap), (i / per_row) * (first.height + gap));
        }
        out
    }

    pub fn save_png(&self, path: &Path) -> std::io::Result<()> {
        let file = std::fs::File::create(path)?;
        let mut encoder = png::Encoder::new(BufWriter::new(file), self.width as u32, self.height as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(std::io::Error::other)?;
        writer.write_image_data(&self.pixels).map_err(std::io::Error::other)?;
        writer.finish().map_err(std::io::Error::other)
    }
}

#[cfg(test)]
mod tests {
    use super::Canvas;

    #[test]
    fn fills_inside_and_not_outside() {
        let mut c = Canvas::new(20, 20, [0, 0, 0]);
        c.fill_polygon(&[(5.0, 5.0), (15.0, 5.0), (15.0, 15.0), (5.0, 15.0)], [255, 0, 0]);
        assert_eq!(c.pixel(10, 10), [255, 0, 0]);
        assert_eq!(c.pixel(5, 5), [255, 0, 0]);
        assert_eq!(c.pixel(4, 10), [0, 0, 0]);
        assert_eq!(c.pixel(15, 10), [0, 0, 0]);
        c.fill_circle((3.0, 3.0), 2.0, [0, 255, 0]);
        assert_eq!(c.pixel(3, 3), [0, 255, 0]);
        assert_eq!(c.pixel(0, 19), [0, 0, 0]);
    }
}
