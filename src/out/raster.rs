//! A small RGB raster for the PNG figure: filled rectangles, antialiased polylines (coverage from the
//! distance of each pixel centre to the segments) and bitmap-font text.

use super::font;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rgb(pub u8, pub u8, pub u8);

pub struct Canvas {
    pub width: usize,
    pub height: usize,
    /// Row-major RGB bytes.
    pub pixels: Vec<u8>,
    /// Per-pixel coverage of the polyline being drawn; kept at zero between polylines.
    coverage: Vec<f32>,
}

impl Canvas {
    pub fn new(width: usize, height: usize, background: Rgb) -> Canvas {
        let mut pixels = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            pixels.extend_from_slice(&[background.0, background.1, background.2]);
        }
        Canvas {
            width,
            height,
            pixels,
            coverage: vec![0.0; width * height],
        }
    }

    fn blend(&mut self, x: usize, y: usize, c: Rgb, alpha: f32) {
        let i = (y * self.width + x) * 3;
        let a = alpha.clamp(0.0, 1.0);
        for (k, v) in [c.0, c.1, c.2].into_iter().enumerate() {
            let old = self.pixels[i + k] as f32;
            self.pixels[i + k] = (old + (v as f32 - old) * a).round() as u8;
        }
    }

    /// Fills the pixels with x0 ≤ x < x1, y0 ≤ y < y1 (clipped to the canvas).
    pub fn fill_rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb) {
        let (x0, x1) = (
            x0.clamp(0, self.width as i64),
            x1.clamp(0, self.width as i64),
        );
        let (y0, y1) = (
            y0.clamp(0, self.height as i64),
            y1.clamp(0, self.height as i64),
        );
        for y in y0..y1 {
            for x in x0..x1 {
                self.blend(x as usize, y as usize, c, 1.0);
            }
        }
    }

    /// An antialiased polyline of the given width (pixels). Points with a non-finite coordinate
    /// break the line. Pixel (i, j) covers [i, i+1) × [j, j+1); its centre is (i+0.5, j+0.5).
    /// `clip` = (x0, y0, x1, y1) limits drawing to a rectangle.
    pub fn polyline(
        &mut self,
        points: &[(f64, f64)],
        width: f64,
        c: Rgb,
        clip: (i64, i64, i64, i64),
    ) {
        let half = width / 2.0;
        let (cx0, cy0) = (clip.0.max(0), clip.1.max(0));
        let (cx1, cy1) = (
            clip.2.min(self.width as i64),
            clip.3.min(self.height as i64),
        );
        let mut touched_min = (i64::MAX, i64::MAX);
        let mut touched_max = (i64::MIN, i64::MIN);
        for seg in points.windows(2) {
            let ((ax, ay), (bx, by)) = (seg[0], seg[1]);
            if !(ax.is_finite() && ay.is_finite() && bx.is_finite() && by.is_finite()) {
                continue;
            }
            let x0 = ((ax.min(bx) - half - 1.0).floor() as i64).max(cx0);
            let x1 = ((ax.max(bx) + half + 1.0).ceil() as i64).min(cx1);
            let y0 = ((ay.min(by) - half - 1.0).floor() as i64).max(cy0);
            let y1 = ((ay.max(by) + half + 1.0).ceil() as i64).min(cy1);
            if x0 >= x1 || y0 >= y1 {
                continue;
            }
            touched_min = (touched_min.0.min(x0), touched_min.1.min(y0));
            touched_max = (touched_max.0.max(x1), touched_max.1.max(y1));
            let (dx, dy) = (bx - ax, by - ay);
            let len2 = dx * dx + dy * dy;
            for y in y0..y1 {
                for x in x0..x1 {
                    let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                    let s = if len2 > 0.0 {
                        (((px - ax) * dx + (py - ay) * dy) / len2).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let (qx, qy) = (ax + s * dx - px, ay + s * dy - py);
                    let d = (qx * qx + qy * qy).sqrt();
                    let cov = (half + 0.5 - d).clamp(0.0, 1.0) as f32;
                    let k = y as usize * self.width + x as usize;
                    // the maximum, not the sum: joints between segments are not drawn darker
                    if cov > self.coverage[k] {
                        self.coverage[k] = cov;
                    }
                }
            }
        }
        if touched_min.0 == i64::MAX {
            return;
        }
        for y in touched_min.1..touched_max.1 {
            for x in touched_min.0..touched_max.0 {
                let k = y as usize * self.width + x as usize;
                let cov = self.coverage[k];
                if cov > 0.0 {
                    self.blend(x as usize, y as usize, c, cov);
                    self.coverage[k] = 0.0;
                }
            }
        }
    }

    /// Text with its top-left corner at (x, y), each font pixel drawn as a `scale`×`scale` block.
    pub fn text(&mut self, x: i64, y: i64, text: &str, scale: usize, c: Rgb) {
        for (n, ch) in text.chars().enumerate() {
            let gx = x + (n * font::ADVANCE * scale) as i64;
            let rows = font::glyph(ch);
            for (r, bits) in rows.iter().enumerate() {
                for col in 0..font::WIDTH {
                    if bits & (1 << (font::WIDTH - 1 - col)) != 0 {
                        let px = gx + (col * scale) as i64;
                        let py = y + (r * scale) as i64;
                        self.fill_rect(px, py, px + scale as i64, py + scale as i64, c);
                    }
                }
            }
        }
    }

    /// Text rotated 90° counter-clockwise (reading bottom to top), its bounding box's top-left at
    /// (x, y); used for y-axis labels.
    pub fn text_vertical(&mut self, x: i64, y: i64, text: &str, scale: usize, c: Rgb) {
        let len = font::text_width(text) * scale;
        for (n, ch) in text.chars().enumerate() {
            let rows = font::glyph(ch);
            for (r, bits) in rows.iter().enumerate() {
                for col in 0..font::WIDTH {
                    if bits & (1 << (font::WIDTH - 1 - col)) != 0 {
                        // unrotated (u, v) = (along the text, down); rotated: x = v, y = len - u
                        let u = n * font::ADVANCE * scale + col * scale;
                        let v = r * scale;
                        let px = x + v as i64;
                        let py = y + len as i64 - (u + scale) as i64;
                        self.fill_rect(px, py, px + scale as i64, py + scale as i64, c);
                    }
                }
            }
        }
    }

    /// Encodes the canvas as an 8-bit RGB PNG.
    pub fn to_png(&self) -> std::io::Result<Vec<u8>> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header().map_err(std::io::Error::other)?;
            w.write_image_data(&self.pixels)
                .map_err(std::io::Error::other)?;
        }
        Ok(out)
    }
}
