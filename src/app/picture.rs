//! The screenshot as a small grid of colours for the half-block preview.
//! A picture `crate::png` cannot read gets no preview, not an error.

/// RGB pixels, row-major, downsampled to at most [`MAX_WIDTH`] columns.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Picture {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<[u8; 3]>,
}

pub const MAX_WIDTH: usize = 240;

impl Picture {
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        self.rgb
            .get(y.min(self.height.saturating_sub(1)) * self.width + x.min(self.width - 1))
            .copied()
            .unwrap_or([0, 0, 0])
    }
}

/// Decodes a PNG and shrinks it (box filter) to at most `MAX_WIDTH` wide.
pub fn decode(png: &[u8]) -> Option<Picture> {
    let full = crate::png::decode(png)?;
    let (width, height) = (full.width, full.height);
    let scale = width.div_ceil(MAX_WIDTH).max(1);
    let (w, h) = (width.div_ceil(scale), height.div_ceil(scale));
    let mut rgb = Vec::with_capacity(w * h);
    for by in 0..h {
        for bx in 0..w {
            let (mut sum, mut n) = ([0u32; 3], 0u32);
            for y in by * scale..((by + 1) * scale).min(height) {
                for x in bx * scale..((bx + 1) * scale).min(width) {
                    let px = full.rgb(x, y);
                    for i in 0..3 {
                        sum[i] += u32::from(px[i]);
                    }
                    n += 1;
                }
            }
            let n = n.max(1);
            rgb.push([(sum[0] / n) as u8, (sum[1] / n) as u8, (sum[2] / n) as u8]);
        }
    }
    Some(Picture {
        width: w,
        height: h,
        rgb,
    })
}

pub use crate::png::solid_png;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_solid_png_decodes_to_its_colour_downsampled() {
        let png = solid_png(1280, 720, [10, 200, 30]);
        let p = decode(&png).unwrap();
        assert!(p.width <= MAX_WIDTH);
        assert_eq!(p.height, 720usize.div_ceil(1280usize.div_ceil(MAX_WIDTH)));
        assert_eq!(p.pixel(3, 3), [10, 200, 30]);
    }

    #[test]
    fn not_a_png_gives_no_picture() {
        assert_eq!(decode(b"GIF89a"), None);
        assert_eq!(decode(&solid_png(4, 4, [1, 2, 3])[..40]), None);
    }
}
