//! Shared parsing machinery: a byte-slice tokenizer that tracks line numbers, a
//! bounds-checked binary cursor, count guards, base64 and the load progress bar.
//!
//! Invariant: nothing here indexes past the input or allocates more than the
//! input could hold; every failure is a [`PErr`] carrying a [`Location`].

use super::Location;

/// A parse failure before the file name is attached.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PErr {
    pub at: Location,
    pub msg: String,
}

pub(crate) type PResult<T> = Result<T, PErr>;

/// Builds a [`PErr`].
pub(crate) fn perr<T>(at: Location, msg: impl Into<String>) -> PResult<T> {
    Err(PErr {
        at,
        msg: msg.into(),
    })
}

/// Shows a token in a message: lossy UTF-8, shortened, flagged when not UTF-8.
pub(crate) fn show(tok: &[u8]) -> String {
    let short = &tok[..tok.len().min(40)];
    let mut s = match std::str::from_utf8(short) {
        Ok(t) => format!("\"{t}\""),
        Err(_) => format!(
            "\"{}\" (not valid UTF-8)",
            String::from_utf8_lossy(short).escape_debug()
        ),
    };
    if tok.len() > 40 {
        s.push('…');
    }
    s
}

/// Checks that `count` items of at least `min_bytes` each fit in `remaining`
/// bytes, so a lying header cannot make us allocate.
pub(crate) fn guard_count(
    count: u64,
    min_bytes: u64,
    remaining: usize,
    at: Location,
    what: &str,
) -> PResult<usize> {
    let need = count.checked_mul(min_bytes.max(1));
    match need {
        Some(n) if n <= remaining as u64 && count <= usize::MAX as u64 => Ok(count as usize),
        _ => perr(
            at,
            format!(
                "header claims {count} {what}, but only {remaining} bytes remain \
                 (each needs at least {min_bytes}); the file is truncated or the count is wrong"
            ),
        ),
    }
}

/// Whitespace-separated tokens of a text file with 1-based line numbers.
pub(crate) struct Lexer<'a> {
    data: &'a [u8],
    pos: usize,
    line: usize,
    tok_line: usize,
    tok_start: usize,
    comment: Option<u8>,
    byte_mode: bool,
}

#[inline]
fn is_ws(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\r' | b'\n' | 0x0b | 0x0c)
}

impl<'a> Lexer<'a> {
    /// A lexer over `data`; `comment` starts a comment running to the end of line.
    pub fn new(data: &'a [u8], comment: Option<u8>) -> Self {
        Lexer {
            data,
            pos: 0,
            line: 1,
            tok_line: 1,
            tok_start: 0,
            comment,
            byte_mode: false,
        }
    }

    /// Reports byte offsets instead of lines (text sections of binary files).
    pub fn set_byte_mode(&mut self, on: bool) {
        self.byte_mode = on;
    }

    /// Moves to byte `pos` (after a binary block read with a [`Cursor`]).
    pub fn set_pos(&mut self, pos: usize) {
        let pos = pos.min(self.data.len());
        if self.byte_mode {
            // Locations are byte offsets: no need to count lines in binary data.
            self.pos = pos;
        } else if pos > self.pos {
            self.skip_raw(pos - self.pos);
        } else {
            self.pos = pos;
        }
    }

    /// Current byte offset.
    pub fn pos(&self) -> usize {
        self.pos
    }

    /// Bytes left.
    pub fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    /// The input from the current position on.
    pub fn rest(&self) -> &'a [u8] {
        &self.data[self.pos..]
    }

    /// Location of the last token read.
    pub fn at(&self) -> Location {
        if self.byte_mode {
            Location::Byte(self.tok_start)
        } else {
            Location::Line(self.tok_line)
        }
    }

    /// Skips `n` raw bytes (binary blocks), counting newlines in them so that
    /// later text locations stay right.
    pub fn skip_raw(&mut self, n: usize) {
        let end = (self.pos + n).min(self.data.len());
        self.line += self.data[self.pos..end]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        self.pos = end;
    }

    /// Skips whitespace and comments.
    pub fn skip_ws(&mut self) {
        while let Some(&b) = self.data.get(self.pos) {
            if b == b'\n' {
                self.line += 1;
                self.pos += 1;
            } else if is_ws(b) {
                self.pos += 1;
            } else if Some(b) == self.comment {
                while let Some(&c) = self.data.get(self.pos) {
                    if c == b'\n' {
                        break;
                    }
                    self.pos += 1;
                }
            } else {
                break;
            }
        }
    }

    /// The next token, or `None` at the end of input.
    pub fn token(&mut self) -> Option<&'a [u8]> {
        self.skip_ws();
        let start = self.pos;
        self.tok_start = start;
        if start >= self.data.len() {
            // Keep the line of the last token: "unexpected end of file" then
            // points at the last line that has content.
            return None;
        }
        while let Some(&b) = self.data.get(self.pos) {
            if is_ws(b) || Some(b) == self.comment {
                break;
            }
            self.pos += 1;
        }
        self.tok_line = self.line;
        Some(&self.data[start..self.pos])
    }

    /// Looks at the next token without consuming it.
    pub fn peek(&mut self) -> Option<&'a [u8]> {
        let (p, l, t, s) = (self.pos, self.line, self.tok_line, self.tok_start);
        let tok = self.token();
        self.pos = p;
        self.line = l;
        self.tok_line = t;
        self.tok_start = s;
        tok
    }

    /// The next token; end of input is an error naming `what` was expected.
    pub fn expect(&mut self, what: &str) -> PResult<&'a [u8]> {
        match self.token() {
            Some(t) => Ok(t),
            None => perr(
                self.at(),
                format!("unexpected end of file; expected {what} (the file is truncated)"),
            ),
        }
    }

    /// Requires the next token to equal `kw` (ASCII case-insensitive).
    pub fn keyword(&mut self, kw: &str) -> PResult<()> {
        let t = self.expect(&format!("\"{kw}\""))?;
        if t.eq_ignore_ascii_case(kw.as_bytes()) {
            Ok(())
        } else {
            perr(self.at(), format!("found {}, expected \"{kw}\"", show(t)))
        }
    }

    /// An unsigned integer.
    pub fn u64(&mut self, what: &str) -> PResult<u64> {
        let t = self.expect(what)?;
        parse_u64(t).ok_or_else(|| PErr {
            at: self.at(),
            msg: bad_int_msg(t, what),
        })
    }

    /// A signed integer.
    pub fn i64(&mut self, what: &str) -> PResult<i64> {
        let t = self.expect(what)?;
        parse_i64(t).ok_or_else(|| PErr {
            at: self.at(),
            msg: if t.first() == Some(&b'$') {
                bad_int_msg(t, what)
            } else {
                format!("found {}, expected {what} (an integer)", show(t))
            },
        })
    }

    /// A finite floating-point number.
    pub fn f64(&mut self, what: &str) -> PResult<f64> {
        let t = self.expect(what)?;
        parse_f64(t, what).map_err(|msg| PErr { at: self.at(), msg })
    }

    /// The rest of the current line (without the newline) and advances past it.
    pub fn rest_of_line(&mut self) -> &'a [u8] {
        let start = self.pos;
        self.tok_start = start;
        while let Some(&b) = self.data.get(self.pos) {
            if b == b'\n' {
                break;
            }
            self.pos += 1;
        }
        let end = self.pos;
        if self.pos < self.data.len() {
            self.pos += 1;
            self.line += 1;
        }
        self.tok_line = self.line.saturating_sub(1).max(1);
        trim_cr(&self.data[start..end])
    }

    /// Skips the rest of the current line, including its newline.
    pub fn skip_line(&mut self) {
        let _ = self.rest_of_line();
    }
}

fn bad_int_msg(t: &[u8], what: &str) -> String {
    if t.first() == Some(&b'$') {
        format!(
            "found {}, expected {what}: the section ended early (a count in it is larger than the entries that follow)",
            show(t)
        )
    } else if t.first() == Some(&b'-') && parse_i64(t).is_some() {
        format!("found negative {}, expected {what} (≥ 0)", show(t))
    } else {
        format!("found {}, expected {what} (an unsigned integer)", show(t))
    }
}

/// Removes a trailing `\r`.
pub(crate) fn trim_cr(s: &[u8]) -> &[u8] {
    match s.last() {
        Some(b'\r') => &s[..s.len() - 1],
        _ => s,
    }
}

/// Parses an unsigned decimal integer (optional `+`).
pub(crate) fn parse_u64(t: &[u8]) -> Option<u64> {
    let d = t.strip_prefix(b"+").unwrap_or(t);
    if d.is_empty() {
        return None;
    }
    let mut v: u64 = 0;
    for &b in d {
        if !b.is_ascii_digit() {
            return None;
        }
        v = v.checked_mul(10)?.checked_add((b - b'0') as u64)?;
    }
    Some(v)
}

/// Parses a signed decimal integer.
pub(crate) fn parse_i64(t: &[u8]) -> Option<i64> {
    if let Some(d) = t.strip_prefix(b"-") {
        let v = parse_u64(d)?;
        if v <= i64::MAX as u64 + 1 {
            Some((v as i64).wrapping_neg())
        } else {
            None
        }
    } else {
        i64::try_from(parse_u64(t)?).ok()
    }
}

/// Parses a finite float; the error message says what was found.
pub(crate) fn parse_f64(t: &[u8], what: &str) -> Result<f64, String> {
    let s = std::str::from_utf8(t).map_err(|_| format!("found {}, expected {what}", show(t)))?;
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(format!(
            "found {v} for {what}, expected a finite number (NaN and infinity are not coordinates)"
        )),
        Err(_) if t.first() == Some(&b'$') => Err(bad_int_msg(t, what)),
        Err(_) => Err(format!("found {}, expected {what} (a number)", show(t))),
    }
}

/// Checks a binary coordinate.
pub(crate) fn finite(v: f64, at: Location, what: &str) -> PResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        perr(
            at,
            format!(
                "found {v} for {what}, expected a finite number (NaN and infinity are not coordinates)"
            ),
        )
    }
}

/// Byte order of binary data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Endian {
    Little,
    Big,
}

/// A bounds-checked reader of binary numbers.
pub(crate) struct Cursor<'a> {
    pub data: &'a [u8],
    pub pos: usize,
    pub endian: Endian,
}

macro_rules! rd {
    ($name:ident, $t:ty, $n:expr) => {
        #[inline]
        pub fn $name(&mut self, what: &str) -> PResult<$t> {
            let b = self.take($n, what)?;
            let mut a = [0u8; $n];
            a.copy_from_slice(b);
            Ok(match self.endian {
                Endian::Little => <$t>::from_le_bytes(a),
                Endian::Big => <$t>::from_be_bytes(a),
            })
        }
    };
}

impl<'a> Cursor<'a> {
    pub fn new(data: &'a [u8], pos: usize, endian: Endian) -> Self {
        Cursor { data, pos, endian }
    }

    pub fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }

    pub fn at(&self) -> Location {
        Location::Byte(self.pos)
    }

    /// The next `n` bytes.
    #[inline]
    pub fn take(&mut self, n: usize, what: &str) -> PResult<&'a [u8]> {
        match self.pos.checked_add(n) {
            Some(end) if end <= self.data.len() => {
                let s = &self.data[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            _ => perr(
                Location::Byte(self.pos),
                format!(
                    "unexpected end of file reading {what}: needed {n} bytes, {} remain (the file is truncated)",
                    self.remaining()
                ),
            ),
        }
    }

    rd!(u8, u8, 1);
    rd!(i8, i8, 1);
    rd!(u16, u16, 2);
    rd!(i16, i16, 2);
    rd!(u32, u32, 4);
    rd!(i32, i32, 4);
    rd!(u64, u64, 8);
    rd!(i64, i64, 8);
    rd!(f32, f32, 4);
    rd!(f64, f64, 8);
}

/// Base64 (standard alphabet) decoding that tolerates whitespace and padding in
/// the middle (VTK writers may encode header and data separately).
pub(crate) fn base64_decode(text: &[u8]) -> Result<Vec<u8>, String> {
    fn val(c: u8) -> Option<u32> {
        match c {
            b'A'..=b'Z' => Some((c - b'A') as u32),
            b'a'..=b'z' => Some((c - b'a') as u32 + 26),
            b'0'..=b'9' => Some((c - b'0') as u32 + 52),
            b'+' => Some(62),
            b'/' => Some(63),
            _ => None,
        }
    }
    let mut out = Vec::with_capacity(text.len() / 4 * 3 + 3);
    let mut acc = 0u32;
    let mut n = 0;
    for (i, &c) in text.iter().enumerate() {
        if is_ws(c) {
            continue;
        }
        if c == b'=' {
            // Flush a partial group.
            match n {
                2 => out.push((acc >> 4) as u8),
                3 => {
                    out.push((acc >> 10) as u8);
                    out.push((acc >> 2) as u8);
                }
                _ => {}
            }
            acc = 0;
            n = 0;
            continue;
        }
        let v = val(c).ok_or_else(|| {
            format!(
                "found {} at character {i} of base64 data, expected A–Z, a–z, 0–9, + or /",
                show(&[c])
            )
        })?;
        acc = (acc << 6) | v;
        n += 1;
        if n == 4 {
            out.push((acc >> 16) as u8);
            out.push((acc >> 8) as u8);
            out.push(acc as u8);
            acc = 0;
            n = 0;
        }
    }
    match n {
        0 => {}
        2 => out.push((acc >> 4) as u8),
        3 => {
            out.push((acc >> 10) as u8);
            out.push((acc >> 2) as u8);
        }
        _ => return Err("base64 data ends in the middle of a group".into()),
    }
    Ok(out)
}

/// Base64 encoding with padding.
pub(crate) fn base64_encode(data: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
    for ch in data.chunks(3) {
        let b = [
            ch[0],
            ch.get(1).copied().unwrap_or(0),
            ch.get(2).copied().unwrap_or(0),
        ];
        let v = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        s.push(A[(v >> 18) as usize & 63] as char);
        s.push(A[(v >> 12) as usize & 63] as char);
        s.push(if ch.len() > 1 {
            A[(v >> 6) as usize & 63] as char
        } else {
            '='
        });
        s.push(if ch.len() > 2 {
            A[v as usize & 63] as char
        } else {
            '='
        });
    }
    s
}

/// Files at least this large show a progress bar (when stderr is a terminal).
pub const PROGRESS_MIN_BYTES: usize = 20 << 20;

/// A byte-position progress bar for big loads; a no-op otherwise.
pub(crate) struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    pub fn new(total: usize, what: &str) -> Self {
        use std::io::IsTerminal;
        if total < PROGRESS_MIN_BYTES || !std::io::stderr().is_terminal() {
            return Progress { bar: None };
        }
        let bar = indicatif::ProgressBar::new(total as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{msg} [{bar:40}] {bytes}/{total_bytes} ({eta})",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_message(format!("loading {what}"));
        Progress { bar: Some(bar) }
    }

    #[inline]
    pub fn set(&self, pos: usize) {
        if let Some(b) = &self.bar {
            b.set_position(pos as u64);
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Requires the whole input to be UTF-8 (XML, JSON, OBJ); reports the line and
/// byte of the first bad byte.
pub(crate) fn require_utf8(data: &[u8]) -> PResult<&str> {
    std::str::from_utf8(data).or_else(|e| {
        let off = e.valid_up_to();
        let line = 1 + data[..off].iter().filter(|&&b| b == b'\n').count();
        perr(
            Location::Line(line),
            format!(
                "byte {off} is not valid UTF-8 (found 0x{:02x}); expected a text file",
                data.get(off).copied().unwrap_or(0)
            ),
        )
    })
}

/// A region code as the partition report writes it: character k is the side of
/// operation k (`1` = inside), `width` characters.
pub(crate) fn code_bits(code: u64, width: usize) -> String {
    (0..width)
        .map(|k| {
            if k < 64 && code >> k & 1 == 1 {
                '1'
            } else {
                '0'
            }
        })
        .collect()
}

/// Parses [`code_bits`] (character k = bit k); `None` unless 1..=64 of `0`/`1`.
pub(crate) fn parse_code_bits(bits: &str) -> Option<u64> {
    if bits.is_empty() || bits.len() > 64 || !bits.bytes().all(|b| b == b'0' || b == b'1') {
        return None;
    }
    Some(
        bits.bytes()
            .enumerate()
            .fold(0u64, |c, (k, b)| c | u64::from(b == b'1') << k),
    )
}

/// Characters a code string needs: `ops` when known (non-zero), else enough for
/// the largest code (at least 1).
pub(crate) fn code_width(codes: &[u64], ops: usize) -> usize {
    if ops > 0 {
        return ops.min(64);
    }
    codes
        .iter()
        .map(|c| 64 - c.leading_zeros() as usize)
        .max()
        .unwrap_or(1)
        .max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trip_and_split_padding() {
        for n in 0..20 {
            let d: Vec<u8> = (0..n as u8).map(|i| i.wrapping_mul(37)).collect();
            assert_eq!(base64_decode(base64_encode(&d).as_bytes()).unwrap(), d);
        }
        let a = base64_encode(b"ab");
        let b = base64_encode(b"cdef");
        assert_eq!(
            base64_decode(format!("{a}{b}").as_bytes()).unwrap(),
            b"abcdef"
        );
    }

    #[test]
    fn guard_rejects_huge_counts() {
        assert!(guard_count(1_000_000_000_000, 8, 1000, Location::Line(1), "nodes").is_err());
        assert!(guard_count(u64::MAX, 8, 1000, Location::Line(1), "nodes").is_err());
        assert_eq!(guard_count(10, 8, 80, Location::Line(1), "x"), Ok(10));
    }

    #[test]
    fn lexer_tracks_lines() {
        let mut l = Lexer::new(b"a b\n# c\n\n 12 -3\n", Some(b'#'));
        assert_eq!(l.token(), Some(&b"a"[..]));
        assert_eq!(l.token(), Some(&b"b"[..]));
        assert_eq!(l.u64("n"), Ok(12));
        assert_eq!(l.at(), Location::Line(4));
        assert!(l.u64("n").unwrap_err().msg.contains("negative"));
    }

    #[test]
    fn code_bits_put_operation_k_at_character_k() {
        assert_eq!(code_bits(0b01, 2), "10");
        assert_eq!(code_bits(0b110, 3), "011");
        assert_eq!(parse_code_bits("011"), Some(0b110));
        assert_eq!(parse_code_bits(&code_bits(u64::MAX, 64)), Some(u64::MAX));
        assert_eq!(parse_code_bits("0x1"), None);
        assert_eq!(parse_code_bits(""), None);
        assert_eq!(code_width(&[0b101, 1], 0), 3);
        assert_eq!(code_width(&[0], 0), 1);
        assert_eq!(code_width(&[1], 4), 4);
    }
}
