//! The binary payload of one `.vtu` data array: inline base64, appended raw or
//! appended base64, uncompressed or compressed (zlib, LZ4, LZMA).
//!
//! Uncompressed, a payload is a byte count followed by the bytes. Compressed, it is
//! a header `[blocks, block size, last block size, compressed size of each block]`
//! followed by the compressed blocks, each decompressed on its own. Header numbers
//! are UInt32 or UInt64 (`header_type`) in the file's byte order. The codecs are
//! the `flate2`, `lz4_flex` and `lzma-rs` crates; sizes are checked against the
//! header before anything is allocated, so a forged header cannot exhaust memory.

use super::common::{base64_decode, Cursor, Endian, PErr, PResult};
use super::Location;
use std::io::{Read, Write};

/// The `compressor` attribute of `<VTKFile>`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Compressor {
    /// No `compressor` attribute.
    None,
    /// `vtkZLibDataCompressor` (zlib streams).
    Zlib,
    /// `vtkLZ4DataCompressor` (raw LZ4 blocks).
    Lz4,
    /// `vtkLZMADataCompressor` (xz streams).
    Lzma,
}

impl Compressor {
    /// The compressor a `compressor` attribute names.
    pub fn parse(name: &str, at: Location) -> PResult<Compressor> {
        Ok(match name {
            "" => Compressor::None,
            "vtkZLibDataCompressor" => Compressor::Zlib,
            "vtkLZ4DataCompressor" => Compressor::Lz4,
            "vtkLZMADataCompressor" => Compressor::Lzma,
            other => {
                return Err(PErr {
                    at,
                    msg: format!(
                        "found compressor {other:?}, expected vtkZLibDataCompressor, \
                         vtkLZ4DataCompressor or vtkLZMADataCompressor"
                    ),
                })
            }
        })
    }
}

/// How the payloads of a file are laid out.
#[derive(Clone, Copy)]
pub(crate) struct Layout {
    pub endian: Endian,
    /// UInt64 header numbers (else UInt32).
    pub header64: bool,
    pub compressor: Compressor,
}

/// The `<AppendedData>` section: its bytes after the `_` marker.
#[derive(Clone, Copy)]
pub(crate) struct Appended<'a> {
    pub bytes: &'a [u8],
    pub base64: bool,
}

/// The parsed header of a payload.
struct Header {
    /// Uncompressed size of each block (one block when uncompressed).
    raw_sizes: Vec<u64>,
    /// Stored size of each block (equal to `raw_sizes` when uncompressed).
    stored_sizes: Vec<u64>,
}

impl Header {
    fn stored_total(&self) -> u64 {
        self.stored_sizes.iter().sum()
    }
}

/// Bytes one header number takes.
fn word(lay: Layout) -> usize {
    if lay.header64 {
        8
    } else {
        4
    }
}

/// Reads the header at the start of `bytes`; returns it and its length in bytes.
fn header(bytes: &[u8], lay: Layout, err: &dyn Fn(String) -> PErr) -> PResult<(Header, usize)> {
    let mut c = Cursor::new(bytes, 0, lay.endian);
    let mut num = |what: &str| -> PResult<u64> {
        let v = if lay.header64 {
            c.u64(what)
        } else {
            c.u32(what).map(u64::from)
        };
        v.map_err(|e| err(e.msg))
    };
    if lay.compressor == Compressor::None {
        let n = num("the byte count of a binary block")?;
        let h = Header {
            raw_sizes: vec![n],
            stored_sizes: vec![n],
        };
        return Ok((h, word(lay)));
    }
    let blocks = num("the number of compressed blocks")?;
    let block = num("the block size")?;
    let last = num("the size of the last block")?;
    // Each block's size takes a header word: more blocks than bytes is a lie.
    if blocks > (bytes.len() / word(lay)) as u64 {
        return Err(err(format!(
            "the header announces {blocks} compressed blocks, more than the data can hold"
        )));
    }
    let mut stored_sizes = Vec::with_capacity(blocks as usize);
    for _ in 0..blocks {
        stored_sizes.push(num("the compressed size of a block")?);
    }
    let raw_sizes = (0..blocks)
        .map(|i| {
            if i + 1 == blocks && last != 0 {
                last
            } else {
                block
            }
        })
        .collect();
    let h = Header {
        raw_sizes,
        stored_sizes,
    };
    Ok((h, (3 + blocks as usize) * word(lay)))
}

/// The decompressed bytes of an inline `format="binary"` array (base64 text).
pub(crate) fn inline(text: &[u8], lay: Layout, at: Location, what: &str) -> PResult<Vec<u8>> {
    let err = |m: String| PErr {
        at,
        msg: format!("{what}: {m}"),
    };
    let bytes = base64_decode(text).map_err(err)?;
    let (h, len) = header(&bytes, lay, &err)?;
    body(&bytes[len.min(bytes.len())..], &h, lay, &err)
}

/// The decompressed bytes of a `format="appended"` array at `offset`.
pub(crate) fn appended(
    app: &Appended<'_>,
    offset: u64,
    lay: Layout,
    at: Location,
    what: &str,
) -> PResult<Vec<u8>> {
    let err = |m: String| PErr {
        at,
        msg: format!("{what} (appended data at offset {offset}): {m}"),
    };
    let start = usize::try_from(offset)
        .ok()
        .filter(|&o| o <= app.bytes.len())
        .ok_or_else(|| {
            err(format!(
                "the offset lies past the {} bytes of <AppendedData>",
                app.bytes.len()
            ))
        })?;
    let rest = &app.bytes[start..];
    if !app.base64 {
        let (h, len) = header(rest, lay, &err)?;
        return body(&rest[len.min(rest.len())..], &h, lay, &err);
    }
    // Base64: the header and the data, encoded one after the other or together.
    let chars = |bytes: u64| 4 * bytes.div_ceil(3);
    let decode = |from: u64, n: u64| -> PResult<Vec<u8>> {
        let from = from.min(rest.len() as u64) as usize;
        let to = from
            .saturating_add(n.min(rest.len() as u64) as usize)
            .min(rest.len());
        base64_decode(&rest[from..to]).map_err(err)
    };
    // The first header word gives the header's length.
    let first = decode(0, chars(word(lay) as u64))?;
    let words = match lay.compressor {
        Compressor::None => 1,
        _ => {
            let mut c = Cursor::new(&first, 0, lay.endian);
            let blocks = if lay.header64 {
                c.u64("the number of compressed blocks")
            } else {
                c.u32("the number of compressed blocks").map(u64::from)
            };
            3u64.saturating_add(blocks.map_err(|e| err(e.msg))?)
        }
    };
    let (h, len) = header(
        &decode(0, chars(words.saturating_mul(word(lay) as u64)))?,
        lay,
        &err,
    )?;
    // Encoded on its own, a header whose length is not a multiple of 3 ends in
    // padding; without padding it was encoded together with the data.
    let hchars = chars(len as u64);
    let separate = len % 3 == 0 || rest.get(hchars as usize - 1) == Some(&b'=');
    if separate {
        let data = decode(hchars, chars(h.stored_total()))?;
        body(&data, &h, lay, &err)
    } else {
        let all = decode(0, chars(len as u64 + h.stored_total()))?;
        body(&all[len.min(all.len())..], &h, lay, &err)
    }
}

/// Decompresses the blocks that follow a header.
fn body(stored: &[u8], h: &Header, lay: Layout, err: &dyn Fn(String) -> PErr) -> PResult<Vec<u8>> {
    let total = h.stored_total();
    if total > stored.len() as u64 {
        return Err(err(format!(
            "the header announces {total} bytes of data, the file holds {}",
            stored.len()
        )));
    }
    if lay.compressor == Compressor::None {
        return Ok(stored[..total as usize].to_vec());
    }
    let mut out = Vec::new();
    let mut pos = 0usize;
    for (i, (&raw, &size)) in h.raw_sizes.iter().zip(&h.stored_sizes).enumerate() {
        let block = &stored[pos..pos + size as usize];
        pos += size as usize;
        decompress(block, raw, lay.compressor, &mut out)
            .map_err(|m| err(format!("block {i} of {}: {m}", h.raw_sizes.len())))?;
    }
    Ok(out)
}

/// The most a codec can expand one byte (LZ4's worst case is about 255).
const MAX_RATIO: u64 = 1100;

/// Appends the decompression of `block` (which must give `raw` bytes) to `out`.
fn decompress(block: &[u8], raw: u64, comp: Compressor, out: &mut Vec<u8>) -> Result<(), String> {
    if raw > (block.len() as u64 + 64).saturating_mul(MAX_RATIO) {
        return Err(format!(
            "the header says {} compressed bytes give {raw}; no codec expands that much",
            block.len()
        ));
    }
    let start = out.len();
    let raw = raw as usize;
    out.reserve(raw);
    match comp {
        Compressor::None => out.extend_from_slice(block),
        Compressor::Zlib => {
            flate2::read::ZlibDecoder::new(block)
                .take(raw as u64 + 1)
                .read_to_end(out)
                .map_err(|e| format!("zlib: {e}"))?;
        }
        Compressor::Lz4 => {
            out.resize(start + raw, 0);
            let n = lz4_flex::block::decompress_into(block, &mut out[start..])
                .map_err(|e| format!("LZ4: {e}"))?;
            out.truncate(start + n);
        }
        Compressor::Lzma => {
            let mut w = Capped { out, room: raw + 1 };
            lzma_rs::xz_decompress(&mut std::io::BufReader::new(block), &mut w)
                .map_err(|e| format!("LZMA: {e}"))?;
        }
    }
    let got = out.len() - start;
    if got != raw {
        return Err(format!(
            "decompressed to {got} bytes, the header says {raw}"
        ));
    }
    Ok(())
}

/// A writer that refuses more than `room` bytes.
struct Capped<'a> {
    out: &'a mut Vec<u8>,
    room: usize,
}

impl Write for Capped<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if buf.len() > self.room {
            return Err(std::io::Error::other("more data than the header says"));
        }
        self.room -= buf.len();
        self.out.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}
