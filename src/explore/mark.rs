//! The describer's picture of the page before an interaction: the
//! screenshot with a red box around the element acted on, so the model
//! knows which of many similar controls ("Add to cart" under every product)
//! the interaction used.
//!
//! The box is drawn here, on the PNG, from the element's bounding box in
//! the observation, rather than in the page through a script: the page has
//! moved on by the time the transition is described (the interaction
//! happened), the bounding box is already recorded for every element, and a
//! box drawn in the page could be covered by the page's own layers or
//! shifted by its styles. A picture `crate::png` cannot read is left unmarked.

use crate::domain::{Observation, Rect};
pub use crate::png::{Pixels, decode, encode};

/// The box's colour: pure red, as the training data's describer saw it.
pub const RED: [u8; 3] = [255, 0, 0];

/// Line width of the box in CSS pixels (scaled with the device pixels).
pub const LINE: f64 = 3.0;

/// Space between the element's edge and the box, in CSS pixels, so the box
/// does not cover the element's own border or text.
pub const GAP: f64 = 2.0;

/// The box in image pixels, inclusive edges: left, top, right, bottom.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelBox {
    pub left: usize,
    pub top: usize,
    pub right: usize,
    pub bottom: usize,
    /// Line width in image pixels.
    pub line: usize,
}

impl PixelBox {
    /// Whether (x, y) lies on the box's line.
    pub fn on_line(&self, x: usize, y: usize) -> bool {
        let inside_outer = x >= self.left && x <= self.right && y >= self.top && y <= self.bottom;
        let l = self.line.saturating_sub(1);
        let inside_inner =
            x > self.left + l && x + l < self.right && y > self.top + l && y + l < self.bottom;
        inside_outer && !inside_inner
    }
}

/// Where the box around `bbox` (CSS pixels of a viewport `viewport_width`
/// wide) falls on an image `width` × `height`: scaled by the device pixels
/// per CSS pixel, widened by [`GAP`], clipped to the image. `None` when the
/// element is out of the picture or has no size.
pub fn pixel_box(
    bbox: &Rect,
    viewport_width: f64,
    width: usize,
    height: usize,
) -> Option<PixelBox> {
    if !(bbox.width > 0.0 && bbox.height > 0.0) || width == 0 || height == 0 {
        return None;
    }
    let scale = if viewport_width > 0.0 {
        width as f64 / viewport_width
    } else {
        1.0
    };
    let pad = GAP + LINE;
    let (x0, y0) = ((bbox.x - pad) * scale, (bbox.y - pad) * scale);
    let (x1, y1) = (
        (bbox.x + bbox.width + pad) * scale,
        (bbox.y + bbox.height + pad) * scale,
    );
    let (w, h) = (width as f64, height as f64);
    if x1 <= 0.0 || y1 <= 0.0 || x0 >= w || y0 >= h {
        return None;
    }
    let clip = |v: f64, max: f64| v.clamp(0.0, max - 1.0).round() as usize;
    Some(PixelBox {
        left: clip(x0, w),
        top: clip(y0, h),
        right: clip(x1, w),
        bottom: clip(y1, h),
        line: ((LINE * scale).round() as usize).max(1),
    })
}

/// `pixels` with the box's line painted red.
pub fn draw(pixels: &mut Pixels, b: &PixelBox) {
    for y in b.top..=b.bottom {
        for x in b.left..=b.right {
            if b.on_line(x, y) {
                pixels.paint(x, y, RED);
            }
        }
    }
}

/// The screenshot `png` of `page` with a red box around `bbox`; `None`
/// when it cannot be marked (not a PNG this module reads, or the element is
/// outside the picture), and the caller sends the plain screenshot.
pub fn marked_screenshot(png: &[u8], page: &Observation, bbox: &Rect) -> Option<Vec<u8>> {
    let mut pixels = decode(png)?;
    let b = pixel_box(
        bbox,
        page.scroll.viewport_width,
        pixels.width,
        pixels.height,
    )?;
    draw(&mut pixels, &b);
    Some(encode(&pixels))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::picture::solid_png;
    use crate::domain::Scroll;

    fn page(viewport_width: f64) -> Observation {
        Observation {
            scroll: Scroll {
                viewport_width,
                viewport_height: 100.0,
                ..Scroll::default()
            },
            ..Observation::default()
        }
    }

    #[test]
    fn the_box_is_red_on_the_elements_border_and_nowhere_else() {
        let grey = [200, 200, 200];
        let png = solid_png(200, 100, grey);
        let bbox = Rect {
            x: 50.0,
            y: 30.0,
            width: 40.0,
            height: 20.0,
        };
        let marked = decode(&marked_screenshot(&png, &page(200.0), &bbox).unwrap()).unwrap();
        assert_eq!((marked.width, marked.height), (200, 100));
        // The line runs GAP beyond the element and is LINE thick.
        let (left, top, right, bottom) = (45, 25, 95, 55);
        let mut red = 0;
        for y in 0..100 {
            for x in 0..200 {
                let px = marked.rgb(x, y);
                let band_x = (left..left + 3).contains(&x) || (right - 2..=right).contains(&x);
                let band_y = (top..top + 3).contains(&y) || (bottom - 2..=bottom).contains(&y);
                let within = (left..=right).contains(&x) && (top..=bottom).contains(&y);
                if within && (band_x || band_y) {
                    assert_eq!(px, RED, "({x}, {y}) is on the line");
                    red += 1;
                } else {
                    assert_eq!(px, grey, "({x}, {y}) is off the line");
                }
            }
        }
        assert!(red > 2 * (51 + 31), "{red}");
    }

    #[test]
    fn device_pixels_scale_the_box_and_the_picture_edge_clips_it() {
        // Twice as many image pixels as CSS pixels.
        let b = pixel_box(
            &Rect {
                x: 10.0,
                y: 10.0,
                width: 10.0,
                height: 10.0,
            },
            100.0,
            200,
            200,
        )
        .unwrap();
        assert_eq!(
            (b.left, b.top, b.right, b.bottom, b.line),
            (10, 10, 50, 50, 6)
        );
        let edge = Rect {
            x: 95.0,
            y: -5.0,
            width: 50.0,
            height: 10.0,
        };
        let b = pixel_box(&edge, 100.0, 100, 100).unwrap();
        assert_eq!((b.left, b.top, b.right, b.bottom), (90, 0, 99, 10));
        let away = Rect { x: 300.0, ..edge };
        assert_eq!(pixel_box(&away, 100.0, 100, 100), None);
        assert_eq!(pixel_box(&Rect::default(), 100.0, 100, 100), None);
    }

    #[test]
    fn what_is_not_a_png_is_left_unmarked() {
        let bbox = Rect {
            x: 1.0,
            y: 1.0,
            width: 5.0,
            height: 5.0,
        };
        assert_eq!(marked_screenshot(b"GIF89a", &page(10.0), &bbox), None);
    }

    #[test]
    fn a_decoded_png_encodes_back_to_the_same_pixels() {
        let png = solid_png(7, 5, [1, 2, 3]);
        let p = decode(&png).unwrap();
        assert_eq!(decode(&encode(&p)).unwrap(), p);
    }
}
