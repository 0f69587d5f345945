//! Prompts and responses, highlighted by syntect as Markdown (our prompts
//! are Markdown-like text). Highlighting a long prompt takes longer than a
//! frame, so each text is highlighted once and kept by its hash.

use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use syntect::easy::HighlightLines;
use syntect::highlighting::{FontStyle, Theme as SyntaxTheme, ThemeSet};
use syntect::parsing::SyntaxSet;

use crate::fnv::fnv1a;

pub struct Highlighter {
    syntaxes: SyntaxSet,
    theme: Option<SyntaxTheme>,
    cache: RefCell<HashMap<u64, Rc<Vec<Line<'static>>>>>,
}

const CACHE_ENTRIES: usize = 64;

impl Highlighter {
    /// `theme` names a syntect theme; `None` (or an unknown name) keeps text plain.
    pub fn new(theme: Option<&str>) -> Highlighter {
        let theme = theme.and_then(|name| ThemeSet::load_defaults().themes.remove(name));
        Highlighter {
            syntaxes: if theme.is_some() {
                SyntaxSet::load_defaults_newlines()
            } else {
                SyntaxSet::new()
            },
            theme,
            cache: RefCell::default(),
        }
    }

    pub fn plain() -> Highlighter {
        Highlighter::new(None)
    }

    pub fn lines(&self, text: &str) -> Rc<Vec<Line<'static>>> {
        let key = fnv1a(text.bytes());
        if let Some(lines) = self.cache.borrow().get(&key) {
            return lines.clone();
        }
        let lines = Rc::new(self.highlight(text));
        let mut cache = self.cache.borrow_mut();
        if cache.len() >= CACHE_ENTRIES {
            cache.clear();
        }
        cache.insert(key, lines.clone());
        lines
    }

    fn highlight(&self, text: &str) -> Vec<Line<'static>> {
        let plain = || {
            text.lines()
                .map(|l| Line::raw(l.replace('\t', "    ")))
                .collect()
        };
        let Some(theme) = &self.theme else {
            return plain();
        };
        let Some(syntax) = self.syntaxes.find_syntax_by_extension("md") else {
            return plain();
        };
        let mut h = HighlightLines::new(syntax, theme);
        let mut out = Vec::new();
        for line in syntect::util::LinesWithEndings::from(text) {
            let Ok(ranges) = h.highlight_line(line, &self.syntaxes) else {
                return plain();
            };
            let spans: Vec<Span<'static>> = ranges
                .into_iter()
                .map(|(style, piece)| {
                    let piece = piece.trim_end_matches(['\n', '\r']).replace('\t', "    ");
                    let fg = style.foreground;
                    let mut s = Style::new().fg(Color::Rgb(fg.r, fg.g, fg.b));
                    if style.font_style.contains(FontStyle::BOLD) {
                        s = s.add_modifier(Modifier::BOLD);
                    }
                    if style.font_style.contains(FontStyle::ITALIC) {
                        s = s.add_modifier(Modifier::ITALIC);
                    }
                    Span::styled(piece, s)
                })
                .collect();
            out.push(Line::from(spans));
        }
        out
    }
}
