//! The canonical binary encoding every signed byte goes through.
//!
//! One value has exactly one byte string: integers are fixed-width little-endian, booleans
//! are 0 or 1, options a 0/1 tag, strings and sequences a `u32` length prefix, and every
//! field whose order does not matter (sets, maps) must be strictly increasing. The reader is
//! strict: it rejects anything the writer would not have produced, and every error names the
//! byte offset and what was expected there, so a damaged file can be diagnosed.

// Parses input a peer, a web page or a file controls: no index or slice may panic.
#![deny(clippy::indexing_slicing, clippy::string_slice)]

use std::fmt;

/// Why bytes could not be decoded; `offset` is from the start of the outermost buffer.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("at byte {offset}: expected {expected}, {problem}")]
pub struct DecodeError {
    pub offset: usize,
    pub expected: &'static str,
    pub problem: Problem,
}

/// What was wrong at the offset.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Problem {
    /// The input ended `missing` bytes too early.
    Truncated { missing: usize },
    /// A value outside its allowed set (bad tag, bad boolean, unknown kind...).
    Invalid(String),
    /// A length larger than its limit or than the bytes that remain.
    TooLong { len: u64, limit: u64 },
    /// A set or map that is not strictly increasing: not the canonical order.
    NotCanonical(String),
    /// Bytes after the end of the value.
    Trailing { extra: usize },
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::Truncated { missing } => {
                write!(f, "but the input ends {missing} byte(s) short")
            }
            Problem::Invalid(what) => write!(f, "found {what}"),
            Problem::TooLong { len, limit } => {
                write!(f, "but the length {len} exceeds the limit {limit}")
            }
            Problem::NotCanonical(what) => write!(f, "but the encoding is not canonical: {what}"),
            Problem::Trailing { extra } => write!(f, "the end, but {extra} byte(s) follow"),
        }
    }
}

/// Appends canonical bytes.
#[derive(Debug, Default, Clone)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn with_capacity(n: usize) -> Self {
        Self {
            buf: Vec::with_capacity(n),
        }
    }
    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }
    pub fn len(&self) -> usize {
        self.buf.len()
    }
    pub fn is_empty(&self) -> bool {
        self.buf.is_empty()
    }
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    pub fn u16(&mut self, v: u16) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn i32(&mut self, v: i32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    pub fn bool(&mut self, v: bool) {
        self.buf.push(u8::from(v));
    }
    pub fn raw(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }
    /// A `u32` length prefix. Lengths beyond `u32::MAX` cannot occur: every caller bounds
    /// its strings and sequences far below it (see the `MAX_*` limits).
    pub fn len_prefix(&mut self, n: usize) {
        self.u32(u32::try_from(n).unwrap_or(u32::MAX));
    }
    pub fn bytes(&mut self, bytes: &[u8]) {
        self.len_prefix(bytes.len());
        self.raw(bytes);
    }
    pub fn str(&mut self, s: &str) {
        self.bytes(s.as_bytes());
    }
    pub fn seq<T>(&mut self, items: &[T], mut each: impl FnMut(&mut Writer, &T)) {
        self.len_prefix(items.len());
        for item in items {
            each(self, item);
        }
    }
}

/// Reads canonical bytes, tracking the offset for error messages.
#[derive(Debug, Clone)]
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    /// Offset of `buf[0]` in the outermost input, so nested readers report true offsets.
    base: usize,
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self {
            buf,
            pos: 0,
            base: 0,
        }
    }
    /// A reader over a sub-slice that reports offsets relative to the outer input.
    pub fn nested(buf: &'a [u8], base: usize) -> Self {
        Self { buf, pos: 0, base }
    }
    /// Absolute offset of the next byte.
    pub fn offset(&self) -> usize {
        self.base + self.pos
    }
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }
    pub fn error(&self, expected: &'static str, problem: Problem) -> DecodeError {
        DecodeError {
            offset: self.offset(),
            expected,
            problem,
        }
    }
    /// An error at an earlier absolute offset (e.g. the start of a value found invalid).
    pub fn error_at(&self, offset: usize, expected: &'static str, problem: Problem) -> DecodeError {
        DecodeError {
            offset,
            expected,
            problem,
        }
    }
    pub fn take(&mut self, n: usize, expected: &'static str) -> Result<&'a [u8], DecodeError> {
        if self.remaining() < n {
            return Err(self.error(
                expected,
                Problem::Truncated {
                    missing: n - self.remaining(),
                },
            ));
        }
        let out = self
            .buf
            .get(self.pos..self.pos + n)
            .ok_or_else(|| self.error(expected, Problem::Truncated { missing: n }))?;
        self.pos += n;
        Ok(out)
    }
    pub fn array<const N: usize>(
        &mut self,
        expected: &'static str,
    ) -> Result<[u8; N], DecodeError> {
        let bytes = self.take(N, expected)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        Ok(out)
    }
    pub fn u8(&mut self, expected: &'static str) -> Result<u8, DecodeError> {
        Ok(self.array::<1>(expected)?[0])
    }
    pub fn u16(&mut self, expected: &'static str) -> Result<u16, DecodeError> {
        Ok(u16::from_le_bytes(self.array(expected)?))
    }
    pub fn u32(&mut self, expected: &'static str) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.array(expected)?))
    }
    pub fn u64(&mut self, expected: &'static str) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.array(expected)?))
    }
    pub fn i32(&mut self, expected: &'static str) -> Result<i32, DecodeError> {
        Ok(i32::from_le_bytes(self.array(expected)?))
    }
    pub fn bool(&mut self, expected: &'static str) -> Result<bool, DecodeError> {
        let at = self.offset();
        match self.u8(expected)? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(self.error_at(
                at,
                expected,
                Problem::Invalid(format!("byte {b:#04x} (a boolean is 0 or 1)")),
            )),
        }
    }
    /// A length prefix bounded by `limit` and by the bytes that remain, with each element
    /// taking at least `min_elem` bytes (so a forged count cannot make us allocate).
    pub fn len_prefix(
        &mut self,
        limit: usize,
        min_elem: usize,
        expected: &'static str,
    ) -> Result<usize, DecodeError> {
        let at = self.offset();
        let n = self.u32(expected)? as usize;
        let fit = self.remaining() / min_elem.max(1);
        if n > limit || n > fit {
            return Err(self.error_at(
                at,
                expected,
                Problem::TooLong {
                    len: n as u64,
                    limit: limit.min(fit) as u64,
                },
            ));
        }
        Ok(n)
    }
    pub fn bytes(&mut self, limit: usize, expected: &'static str) -> Result<&'a [u8], DecodeError> {
        let n = self.len_prefix(limit, 1, expected)?;
        self.take(n, expected)
    }
    pub fn string(&mut self, limit: usize, expected: &'static str) -> Result<String, DecodeError> {
        let at = self.offset();
        let bytes = self.bytes(limit, expected)?;
        match std::str::from_utf8(bytes) {
            Ok(s) => Ok(s.to_owned()),
            Err(e) => Err(self.error_at(
                at,
                expected,
                Problem::Invalid(format!("invalid UTF-8 ({e})")),
            )),
        }
    }
    pub fn seq<T>(
        &mut self,
        limit: usize,
        min_elem: usize,
        expected: &'static str,
        mut each: impl FnMut(&mut Reader<'a>) -> Result<T, DecodeError>,
    ) -> Result<Vec<T>, DecodeError> {
        let n = self.len_prefix(limit, min_elem, expected)?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(each(self)?);
        }
        Ok(out)
    }
    /// A sequence whose elements must be strictly increasing by `key` (a canonical set).
    pub fn sorted_seq<T, K: Ord>(
        &mut self,
        limit: usize,
        min_elem: usize,
        expected: &'static str,
        mut each: impl FnMut(&mut Reader<'a>) -> Result<T, DecodeError>,
        key: impl Fn(&T) -> K,
    ) -> Result<Vec<T>, DecodeError> {
        let n = self.len_prefix(limit, min_elem, expected)?;
        let mut out: Vec<T> = Vec::with_capacity(n);
        for _ in 0..n {
            let at = self.offset();
            let item = each(self)?;
            if let Some(last) = out.last()
                && key(last) >= key(&item)
            {
                return Err(self.error_at(
                    at,
                    expected,
                    Problem::NotCanonical(
                        "elements must be strictly increasing (sorted, no duplicates)".into(),
                    ),
                ));
            }
            out.push(item);
        }
        Ok(out)
    }
    /// Fails unless every byte was consumed.
    pub fn finish(&self, expected: &'static str) -> Result<(), DecodeError> {
        if self.remaining() > 0 {
            return Err(self.error(
                expected,
                Problem::Trailing {
                    extra: self.remaining(),
                },
            ));
        }
        Ok(())
    }
}

/// True when `items` is strictly increasing by `key`: what the encoder requires of sets.
pub fn strictly_increasing<T, K: Ord>(items: &[T], key: impl Fn(&T) -> K) -> bool {
    items
        .iter()
        .zip(items.iter().skip(1))
        .all(|(a, b)| key(a) < key(b))
}

#[cfg(test)]
#[allow(clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_the_offset_and_the_expectation() {
        let mut r = Reader::new(&[1, 2, 3]);
        r.u16("a version").unwrap();
        let err = r.u32("a body length").unwrap_err();
        assert_eq!(err.offset, 2);
        assert_eq!(err.problem, Problem::Truncated { missing: 3 });
        assert!(
            err.to_string()
                .contains("at byte 2: expected a body length")
        );
    }

    #[test]
    fn booleans_are_only_zero_or_one() {
        assert!(Reader::new(&[2]).bool("a flag").is_err());
        assert!(Reader::new(&[1]).bool("a flag").unwrap());
    }

    #[test]
    fn forged_counts_cannot_allocate() {
        let mut w = Writer::new();
        w.u32(u32::MAX);
        let bytes = w.into_bytes();
        let err = Reader::new(&bytes)
            .seq(1 << 20, 8, "items", |r| r.u64("item"))
            .unwrap_err();
        assert!(matches!(err.problem, Problem::TooLong { .. }));
    }

    #[test]
    fn unsorted_sets_are_not_canonical() {
        let mut w = Writer::new();
        w.seq(&[3u8, 1], |w, v| w.u8(*v));
        let bytes = w.into_bytes();
        let err = Reader::new(&bytes)
            .sorted_seq(10, 1, "set", |r| r.u8("v"), |v| *v)
            .unwrap_err();
        assert!(matches!(err.problem, Problem::NotCanonical(_)));
        assert_eq!(err.offset, 5);
    }

    #[test]
    fn trailing_bytes_are_rejected() {
        let r = Reader::new(&[0]);
        assert_eq!(
            r.finish("end").unwrap_err().problem,
            Problem::Trailing { extra: 1 }
        );
    }

    #[test]
    fn invalid_utf8_is_rejected() {
        let mut w = Writer::new();
        w.bytes(&[0xff, 0xfe]);
        let bytes = w.into_bytes();
        assert!(Reader::new(&bytes).string(10, "a name").is_err());
    }
}
