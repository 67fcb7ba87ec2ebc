//! Text from the embedded public-domain 8×8 bitmap font (`font8x8`), drawn proportionally:
//! each glyph advances by the columns it actually uses plus one, so labels read like a
//! typeset font rather than a terminal. No system font is needed.

use font8x8::{UnicodeFonts, BASIC_FONTS, GREEK_FONTS, LATIN_FONTS, MISC_FONTS};

/// Glyph cell height in font pixels.
pub const HEIGHT: u32 = 8;
/// Advance of a space in font pixels.
const SPACE: u32 = 4;

/// Rows of a glyph (bit 0 = leftmost pixel) or the replacement `?` for an unknown character.
pub fn glyph(ch: char) -> [u8; 8] {
    // Superscripts, which font8x8 lacks: a small digit in the upper rows.
    match ch {
        '²' => return [0x03, 0x04, 0x02, 0x01, 0x07, 0, 0, 0],
        '³' => return [0x07, 0x04, 0x06, 0x04, 0x07, 0, 0, 0],
        _ => {}
    }
    BASIC_FONTS
        .get(ch)
        .or_else(|| LATIN_FONTS.get(ch))
        .or_else(|| GREEK_FONTS.get(ch))
        .or_else(|| MISC_FONTS.get(ch))
        .unwrap_or_else(|| BASIC_FONTS.get('?').unwrap_or([0; 8]))
}

/// (first used column, width in columns) of a glyph; `None` for a blank glyph.
pub fn ink_columns(g: &[u8; 8]) -> Option<(u32, u32)> {
    let used = g.iter().fold(0u8, |a, &r| a | r);
    if used == 0 {
        return None;
    }
    let first = used.trailing_zeros();
    let last = 7 - used.leading_zeros();
    Some((first, last - first + 1))
}

/// Advance of `ch` in font pixels (including the one-column gap).
fn advance(ch: char) -> u32 {
    match ink_columns(&glyph(ch)) {
        Some((_, w)) => w + 1,
        None => SPACE,
    }
}

/// Width of `text` in image pixels at integer `scale`.
pub fn text_width(text: &str, scale: u32) -> u32 {
    let w: u32 = text.chars().map(advance).sum();
    w.saturating_sub(1) * scale
}

/// Call `set(dx, dy)` for every inked font pixel of `text`, in font pixels relative to the
/// top-left corner of the text (dx along the text, dy down the glyph).
pub fn for_each_pixel(text: &str, mut set: impl FnMut(u32, u32)) {
    let mut pen = 0;
    for ch in text.chars() {
        let g = glyph(ch);
        match ink_columns(&g) {
            Some((first, width)) => {
                for (row, bits) in g.iter().enumerate() {
                    for col in first..first + width {
                        if bits & (1 << col) != 0 {
                            set(pen + col - first, row as u32);
                        }
                    }
                }
                pen += width + 1;
            }
            None => pen += SPACE,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn printable_ascii_has_glyphs_and_positive_advance() {
        for ch in '!'..='~' {
            assert!(ink_columns(&glyph(ch)).is_some(), "no glyph for {ch:?}");
        }
        assert!(text_width("1e-3", 1) > text_width("1", 1));
        assert_eq!(text_width("ab", 2), 2 * text_width("ab", 1));
        assert_eq!(text_width("", 1), 0);
        // Symbols used in labels exist (are not the replacement `?`): ρ, ², ³, µ, °, γ.
        for ch in ['ρ', '²', '³', 'µ', '°', 'γ'] {
            assert_ne!(glyph(ch), glyph('?'), "{ch}");
            assert!(ink_columns(&glyph(ch)).is_some(), "{ch}");
        }
    }
}
