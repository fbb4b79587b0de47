//! Where the frames of a dump's text begin, for reading them in parallel.

use super::{is_item_header, item_rest};

/// Byte offsets where the stretches of frames begin: the start of the text, then every line
/// after the first that the parser reads as `ITEM: TIMESTEP`, then the end of the text. Only
/// lines holding `TIMESTEP` are looked at, each once, so the atom lines cost one SIMD scan.
pub(super) fn frame_bounds(text: &str) -> Vec<usize> {
    let bytes = text.as_bytes();
    let mut bounds = vec![0];
    let mut examined_to = 0;
    for hit in memchr::memmem::find_iter(bytes, b"TIMESTEP") {
        if hit < examined_to {
            continue;
        }
        let start = memchr::memrchr(b'\n', &bytes[..hit]).map_or(0, |k| k + 1);
        let end = memchr::memchr(b'\n', &bytes[hit..]).map_or(bytes.len(), |k| hit + k);
        examined_to = end;
        if is_timestep_header(&text[start..end]) {
            // the frame begins at its `ITEM: UNITS` / `ITEM: TIME` blocks, if any
            // (in increasing order: a malformed file can pair a block with a TIMESTEP line)
            let start = header_blocks_before(text, start);
            if start > bounds.last().copied().unwrap_or(0) {
                bounds.push(start);
            }
        }
    }
    bounds.push(text.len());
    bounds
}

/// Where the `ITEM: UNITS` and `ITEM: TIME` blocks (a header and its value line, written by
/// `dump_modify units yes` / `time yes`) just before byte `at` begin; `at` if there are none.
fn header_blocks_before(text: &str, mut at: usize) -> usize {
    let bytes = text.as_bytes();
    // start of the line that ends just before `end` (a line start)
    let line_before = |end: usize| -> Option<usize> {
        (end > 0).then(|| memchr::memrchr(b'\n', &bytes[..end - 1]).map_or(0, |k| k + 1))
    };
    while let Some(value) = line_before(at)
        && let Some(header) = line_before(value)
        && is_optional_block(text[header..value].trim())
    {
        at = header;
    }
    at
}

/// Whether `l` (trimmed) is the header of a block that may precede `ITEM: TIMESTEP`.
pub(crate) fn is_optional_block(l: &str) -> bool {
    item_rest(l, "UNITS") == Some("") || item_rest(l, "TIME") == Some("")
}

/// Whether the parser reads `line` as the header `ITEM: TIMESTEP`.
pub(super) fn is_timestep_header(line: &str) -> bool {
    is_item_header(line, "TIMESTEP")
}
