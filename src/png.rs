//! PNG pixels without an image crate: Chromium's screenshots are 8-bit,
//! non-interlaced PNGs, and zlib through flate2 (already in the tree for
//! syntect) is all it takes to read and write them. Anything else decodes to
//! `None`, so callers show no preview or leave a picture unmarked rather
//! than fail. The inspector's preview and explore's marked screenshots both
//! read pixels here.

use std::io::{Read, Write};

/// Decoded pixels, row-major, 3 (RGB) or 4 (RGBA) bytes each.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pixels {
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub data: Vec<u8>,
}

impl Pixels {
    pub fn rgb(&self, x: usize, y: usize) -> [u8; 3] {
        let i = (y * self.width + x) * self.channels;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }

    pub fn paint(&mut self, x: usize, y: usize, rgb: [u8; 3]) {
        let i = (y * self.width + x) * self.channels;
        self.data[i..i + 3].copy_from_slice(&rgb);
        if self.channels == 4 {
            self.data[i + 3] = 255;
        }
    }
}

fn be32(b: &[u8]) -> usize {
    u32::from_be_bytes([b[0], b[1], b[2], b[3]]) as usize
}

/// Full-size pixels of an 8-bit non-interlaced PNG (grey becomes RGB).
pub fn decode(png: &[u8]) -> Option<Pixels> {
    const SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";
    let mut rest = png.strip_prefix(SIGNATURE)?;
    let (mut width, mut height, mut colour) = (0usize, 0usize, None);
    let mut idat = Vec::new();
    while rest.len() >= 12 {
        let len = be32(rest);
        let kind = &rest[4..8];
        let data = rest.get(8..8 + len)?;
        match kind {
            b"IHDR" if len >= 13 => {
                width = be32(data);
                height = be32(&data[4..]);
                if data[8] != 8 || data[12] != 0 || width == 0 || height == 0 {
                    return None;
                }
                // A screenshot is a few megapixels; refuse absurd sizes.
                if width.checked_mul(height)? > 64_000_000 {
                    return None;
                }
                colour = Some(data[9]);
            }
            b"IDAT" => idat.extend_from_slice(data),
            b"IEND" => break,
            _ => {}
        }
        rest = rest.get(12 + len..)?;
    }
    let colour = colour?;
    let source: usize = match colour {
        0 => 1,
        2 => 3,
        4 => 2,
        6 => 4,
        _ => return None,
    };
    let stride = width * source;
    let mut raw = Vec::with_capacity((stride + 1) * height);
    flate2::read::ZlibDecoder::new(idat.as_slice())
        .read_to_end(&mut raw)
        .ok()?;
    if raw.len() < (stride + 1) * height {
        return None;
    }
    let mut rows = vec![0u8; stride * height];
    for y in 0..height {
        let filter = raw[y * (stride + 1)];
        let line = &raw[y * (stride + 1) + 1..(y + 1) * (stride + 1)];
        let (done, current) = rows.split_at_mut(y * stride);
        let prior = if y > 0 {
            &done[(y - 1) * stride..]
        } else {
            &[][..]
        };
        let current = &mut current[..stride];
        for x in 0..stride {
            let a = if x >= source { current[x - source] } else { 0 };
            let b = prior.get(x).copied().unwrap_or(0);
            let c = if x >= source {
                prior.get(x - source).copied().unwrap_or(0)
            } else {
                0
            };
            current[x] = match filter {
                0 => line[x],
                1 => line[x].wrapping_add(a),
                2 => line[x].wrapping_add(b),
                3 => line[x].wrapping_add(((u16::from(a) + u16::from(b)) / 2) as u8),
                4 => line[x].wrapping_add(paeth(a, b, c)),
                _ => return None,
            };
        }
    }
    let channels = if source.is_multiple_of(2) { 4 } else { 3 };
    let data = match source {
        1 => rows.iter().flat_map(|&g| [g, g, g]).collect(),
        2 => rows
            .chunks_exact(2)
            .flat_map(|p| [p[0], p[0], p[0], p[1]])
            .collect(),
        _ => rows,
    };
    Some(Pixels {
        width,
        height,
        channels,
        data,
    })
}

fn paeth(a: u8, b: u8, c: u8) -> u8 {
    let p = i16::from(a) + i16::from(b) - i16::from(c);
    let (pa, pb, pc) = (
        (p - i16::from(a)).abs(),
        (p - i16::from(b)).abs(),
        (p - i16::from(c)).abs(),
    );
    if pa <= pb && pa <= pc {
        a
    } else if pb <= pc {
        b
    } else {
        c
    }
}

/// An RGB or RGBA PNG of `pixels` (rows unfiltered, fast zlib).
pub fn encode(pixels: &Pixels) -> Vec<u8> {
    let stride = pixels.width * pixels.channels;
    let mut raw = Vec::with_capacity((stride + 1) * pixels.height);
    for row in pixels.data.chunks_exact(stride) {
        raw.push(0);
        raw.extend_from_slice(row);
    }
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    // Writing into a Vec cannot fail.
    let _ = z.write_all(&raw);
    let idat = z.finish().unwrap_or_default();
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |kind: &[u8], data: &[u8]| {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        out.extend_from_slice(kind);
        out.extend_from_slice(data);
        let mut crc = flate2::Crc::new();
        crc.update(kind);
        crc.update(data);
        out.extend_from_slice(&crc.sum().to_be_bytes());
    };
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&(pixels.width as u32).to_be_bytes());
    ihdr.extend_from_slice(&(pixels.height as u32).to_be_bytes());
    let colour = if pixels.channels == 4 { 6 } else { 2 };
    ihdr.extend_from_slice(&[8, colour, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    chunk(b"IDAT", &idat);
    chunk(b"IEND", &[]);
    out
}

/// A PNG of solid `rgb` (tests and benchmarks).
pub fn solid_png(width: u32, height: u32, rgb: [u8; 3]) -> Vec<u8> {
    let (width, height) = (width as usize, height as usize);
    encode(&Pixels {
        width,
        height,
        channels: 3,
        data: std::iter::repeat_n(rgb, width * height).flatten().collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_solid_png_decodes_to_its_colour_at_full_size() {
        let p = decode(&solid_png(7, 5, [10, 200, 30])).unwrap();
        assert_eq!((p.width, p.height, p.channels), (7, 5, 3));
        assert!((0..5).all(|y| (0..7).all(|x| p.rgb(x, y) == [10, 200, 30])));
    }

    #[test]
    fn not_a_png_or_a_cut_one_gives_nothing() {
        assert_eq!(decode(b"GIF89a"), None);
        assert_eq!(decode(&solid_png(4, 4, [1, 2, 3])[..40]), None);
    }
}
