//! The screenshot drawn as a real image where the terminal can show one: the
//! kitty graphics protocol (kitty, WezTerm, Ghostty, Konsole) or iTerm2's
//! inline images (iTerm2, WezTerm), and the half-block preview of the view
//! everywhere else. The image is written after ratatui's frame, into a pane
//! the view leaves blank, and only when what should be shown changes, so an
//! ordinary frame costs nothing extra.

use std::io::Write;

use base64::Engine as _;
use ratatui::layout::Rect;

use crate::fnv::fnv1a;

/// How the screenshot pane is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    Kitty,
    Iterm2,
    HalfBlocks,
}

impl Protocol {
    /// From the environment: `DREAMSCOPE_GRAPHICS` (kitty, iterm2,
    /// halfblocks) decides; otherwise the terminal's own variables. Inside
    /// tmux or screen the escape sequences do not reach the outer terminal
    /// reliably, so half-blocks.
    pub fn detect(var: impl Fn(&str) -> Option<String>) -> Protocol {
        if let Some(choice) = var("DREAMSCOPE_GRAPHICS") {
            match choice.to_ascii_lowercase().as_str() {
                "kitty" => return Protocol::Kitty,
                "iterm2" | "iterm" => return Protocol::Iterm2,
                "halfblocks" | "half-blocks" | "none" => return Protocol::HalfBlocks,
                other => {
                    tracing::warn!("DREAMSCOPE_GRAPHICS={other} is not kitty, iterm2 or halfblocks")
                }
            }
        }
        let term = var("TERM").unwrap_or_default();
        if var("TMUX").is_some() || term.starts_with("screen") || term.starts_with("tmux") {
            return Protocol::HalfBlocks;
        }
        let program = var("TERM_PROGRAM").unwrap_or_default();
        if var("KITTY_WINDOW_ID").is_some()
            || term.contains("kitty")
            || term.contains("ghostty")
            || program == "ghostty"
            || program == "WezTerm"
            || var("KONSOLE_VERSION").is_some()
        {
            Protocol::Kitty
        } else if program == "iTerm.app" {
            Protocol::Iterm2
        } else {
            Protocol::HalfBlocks
        }
    }

    /// Whether the view should leave the screenshot pane blank for an image.
    pub fn draws_images(self) -> bool {
        self != Protocol::HalfBlocks
    }
}

/// The cells an image of `width` x `height` pixels fills inside `area`,
/// keeping its proportions (a cell is taken to be twice as high as wide),
/// anchored at the area's top left.
pub fn fit(width: u32, height: u32, area: Rect) -> Rect {
    if width == 0 || height == 0 || area.width == 0 || area.height == 0 {
        return Rect::new(area.x, area.y, 0, 0);
    }
    let (w, h) = (f64::from(width), f64::from(height));
    let (cols, rows) = (f64::from(area.width), f64::from(area.height));
    // Rows needed at full width, in cells of aspect 1:2.
    let rows_at_full_width = cols * h / w / 2.0;
    let (c, r) = if rows_at_full_width <= rows {
        (cols, rows_at_full_width.round().max(1.0))
    } else {
        ((rows * 2.0 * w / h).round().max(1.0), rows)
    };
    Rect::new(area.x, area.y, c as u16, r as u16)
}

/// Pixel size of a PNG from its header (None: not a PNG).
pub fn png_size(png: &[u8]) -> Option<(u32, u32)> {
    if png.len() < 24 || &png[..8] != b"\x89PNG\r\n\x1a\n" || &png[12..16] != b"IHDR" {
        return None;
    }
    let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
    Some((be(&png[16..20]), be(&png[20..24])))
}

/// The one image dreamscope shows, by its kitty image id.
const IMAGE_ID: u32 = 7411;
/// Kitty wants the payload in chunks of at most 4096 base64 bytes.
const KITTY_CHUNK: usize = 4096;

/// Moves the cursor to a cell (1-based in the escape sequence).
fn cursor_to(area: Rect) -> String {
    format!("\x1b[{};{}H", area.y + 1, area.x + 1)
}

/// Transmits and places `png` over the cells of `area` (kitty: `a=T`, PNG
/// data `f=100`, no reply `q=2`, the cursor left where it was `C=1`).
pub fn kitty_place(png: &[u8], area: Rect) -> String {
    let data = base64::engine::general_purpose::STANDARD.encode(png);
    let mut out = cursor_to(area);
    let chunks: Vec<&[u8]> = data.as_bytes().chunks(KITTY_CHUNK).collect();
    for (i, chunk) in chunks.iter().enumerate() {
        let more = u8::from(i + 1 < chunks.len());
        let chunk = std::str::from_utf8(chunk).unwrap_or_default();
        if i == 0 {
            out.push_str(&format!(
                "\x1b_Ga=T,f=100,q=2,C=1,i={IMAGE_ID},c={},r={},m={more};{chunk}\x1b\\",
                area.width, area.height
            ));
        } else {
            out.push_str(&format!("\x1b_Gm={more};{chunk}\x1b\\"));
        }
    }
    out
}

/// Removes the image and frees its data (kitty: `a=d`, `d=I`).
pub fn kitty_delete() -> String {
    format!("\x1b_Ga=d,d=I,i={IMAGE_ID},q=2\x1b\\")
}

/// iTerm2's inline image at `area`, scaled to its cells.
pub fn iterm2_place(png: &[u8], area: Rect) -> String {
    let data = base64::engine::general_purpose::STANDARD.encode(png);
    format!(
        "{}\x1b]1337;File=inline=1;size={};width={};height={};preserveAspectRatio=0:{data}\x07",
        cursor_to(area),
        png.len(),
        area.width,
        area.height
    )
}

/// What is on the screen now, so an unchanged frame writes nothing.
#[derive(Debug, Default)]
pub struct ImageLayer {
    shown: Option<(Rect, usize, u64)>,
}

impl ImageLayer {
    /// After a frame: shows `png` inside `area` (the screenshot pane's
    /// inside, blank in the frame), or removes the image when there is none
    /// to show. `redrawn` says ratatui repainted every cell (a resize), which
    /// wipes an iTerm2 image.
    pub fn sync(
        &mut self,
        protocol: Protocol,
        out: &mut impl Write,
        area: Option<Rect>,
        png: Option<&[u8]>,
        redrawn: bool,
    ) -> std::io::Result<()> {
        let wanted = match (area, png) {
            (Some(area), Some(png)) => png_size(png).map(|(w, h)| (fit(w, h, area), png)),
            _ => None,
        };
        let key = wanted.map(|(r, png)| (r, png.len(), fingerprint(png)));
        if key == self.shown && !(redrawn && protocol == Protocol::Iterm2) {
            return Ok(());
        }
        let mut text = String::new();
        if protocol == Protocol::Kitty && self.shown.is_some() {
            text.push_str(&kitty_delete());
        }
        if let Some((rect, png)) = wanted
            && rect.width > 0
        {
            text.push_str(&match protocol {
                Protocol::Kitty => kitty_place(png, rect),
                Protocol::Iterm2 => iterm2_place(png, rect),
                Protocol::HalfBlocks => String::new(),
            });
        }
        self.shown = key;
        if !text.is_empty() {
            out.write_all(text.as_bytes())?;
            out.flush()?;
        }
        Ok(())
    }

    /// Before the terminal is given back: no image may stay on it.
    pub fn clear(&mut self, protocol: Protocol, out: &mut impl Write) -> std::io::Result<()> {
        if protocol == Protocol::Kitty && self.shown.take().is_some() {
            out.write_all(kitty_delete().as_bytes())?;
            out.flush()?;
        }
        Ok(())
    }
}

/// A cheap identity for a screenshot (FNV-1a over a sample of its bytes):
/// a new page's PNG differs long before its end.
fn fingerprint(png: &[u8]) -> u64 {
    fnv1a(png.iter().step_by((png.len() / 4096).max(1)).copied())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::picture::solid_png;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let pairs: Vec<(String, String)> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| pairs.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone())
    }

    #[test]
    fn the_terminal_is_recognised_from_its_variables() {
        assert_eq!(
            Protocol::detect(env(&[("KITTY_WINDOW_ID", "1")])),
            Protocol::Kitty
        );
        assert_eq!(
            Protocol::detect(env(&[("TERM", "xterm-kitty")])),
            Protocol::Kitty
        );
        assert_eq!(
            Protocol::detect(env(&[("TERM_PROGRAM", "WezTerm")])),
            Protocol::Kitty
        );
        assert_eq!(
            Protocol::detect(env(&[("TERM_PROGRAM", "iTerm.app")])),
            Protocol::Iterm2
        );
        assert_eq!(
            Protocol::detect(env(&[("TERM", "xterm-256color")])),
            Protocol::HalfBlocks
        );
        assert_eq!(
            Protocol::detect(env(&[("TERM", "xterm-kitty"), ("TMUX", "/tmp/x")])),
            Protocol::HalfBlocks,
            "tmux does not pass images through"
        );
        assert_eq!(
            Protocol::detect(env(&[
                ("TERM", "xterm-kitty"),
                ("DREAMSCOPE_GRAPHICS", "halfblocks")
            ])),
            Protocol::HalfBlocks
        );
        assert_eq!(
            Protocol::detect(env(&[("DREAMSCOPE_GRAPHICS", "iterm2")])),
            Protocol::Iterm2
        );
    }

    #[test]
    fn an_image_keeps_its_proportions_inside_the_pane() {
        let area = Rect::new(1, 4, 40, 30);
        // 16:9 at full width: 40 cells wide, 40 * 9/16 / 2 = 11.25 rows.
        assert_eq!(fit(1280, 720, area), Rect::new(1, 4, 40, 11));
        // A tall page is limited by the rows instead.
        assert_eq!(fit(100, 1000, area), Rect::new(1, 4, 6, 30));
        assert_eq!(fit(0, 10, area).width, 0);
    }

    #[test]
    fn kitty_payloads_are_chunked_and_the_last_chunk_says_so() {
        // Noise does not compress: the PNG is well over one chunk.
        let png: Vec<u8> = solid_png(4, 4, [1, 2, 3])
            .into_iter()
            .chain((0..9000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8))
            .collect();
        let text = kitty_place(&png, Rect::new(2, 3, 10, 5));
        assert!(text.starts_with("\x1b[4;3H\x1b_Ga=T,f=100,q=2,C=1,i=7411,c=10,r=5,m=1;"));
        let parts: Vec<&str> = text.split("\x1b_G").skip(1).collect();
        assert!(parts.len() >= 3, "{} parts", parts.len());
        assert!(parts[1].starts_with("m=1;"));
        assert!(parts.last().is_some_and(|p| p.starts_with("m=0;")));
        for p in &parts {
            let payload = p.split(';').nth(1).unwrap().trim_end_matches("\x1b\\");
            assert!(payload.len() <= KITTY_CHUNK);
        }
    }

    #[test]
    fn an_unchanged_frame_writes_nothing_and_hiding_deletes_the_image() {
        let png = solid_png(64, 36, [200, 10, 10]);
        let area = Some(Rect::new(1, 4, 40, 20));
        let mut layer = ImageLayer::default();
        let mut out = Vec::new();
        layer
            .sync(Protocol::Kitty, &mut out, area, Some(&png), false)
            .unwrap();
        assert!(String::from_utf8_lossy(&out).contains("a=T"));
        out.clear();
        layer
            .sync(Protocol::Kitty, &mut out, area, Some(&png), false)
            .unwrap();
        assert!(out.is_empty(), "same image, same place");
        layer
            .sync(Protocol::Kitty, &mut out, None, Some(&png), false)
            .unwrap();
        assert_eq!(String::from_utf8_lossy(&out), kitty_delete());
        out.clear();
        layer.clear(Protocol::Kitty, &mut out).unwrap();
        assert!(out.is_empty(), "nothing left to delete");
    }

    #[test]
    fn iterm2_images_are_placed_at_the_pane_and_redrawn_after_a_repaint() {
        let png = solid_png(64, 36, [0, 0, 200]);
        let mut layer = ImageLayer::default();
        let mut out = Vec::new();
        let area = Some(Rect::new(0, 3, 40, 20));
        layer
            .sync(Protocol::Iterm2, &mut out, area, Some(&png), false)
            .unwrap();
        let text = String::from_utf8_lossy(&out).to_string();
        assert!(
            text.starts_with("\x1b[4;1H\x1b]1337;File=inline=1;"),
            "{text}"
        );
        assert!(text.ends_with('\x07'));
        out.clear();
        layer
            .sync(Protocol::Iterm2, &mut out, area, Some(&png), true)
            .unwrap();
        assert!(!out.is_empty(), "a full repaint wiped it");
    }
}
