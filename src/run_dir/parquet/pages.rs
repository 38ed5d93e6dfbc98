//! The page headers of a Parquet column chunk, read before the parquet crate decodes it: the
//! crate allocates each page's claimed uncompressed size (up to 2 GiB) before it decompresses
//! it, so a header that lies, over a zstd bomb, would take that much memory per column. Each
//! header is read here (Thrift's compact protocol, fields 2 and 3 of `PageHeader`, the rest
//! skipped) and its claim judged against what a curves column can hold for its rows.

use std::io::{Read, Seek, SeekFrom};

/// The most bytes a curves column takes a row, uncompressed: a double and its definition
/// level, a condition's name or an integer, with room to spare.
pub const ROW_BYTES: u64 = 64;
/// Room for a chunk's dictionary and page headers beyond its rows.
pub const SLACK: u64 = 1 << 20;

/// Checks every page header of the chunk at `start..end` of `file`, which holds `rows` rows:
/// each inside the chunk, and their uncompressed sizes together within `rows` × `ROW_BYTES`
/// (and `SLACK`). A sentence says what is wrong.
pub fn check_chunk<F: Read + Seek>(file: &mut F, start: u64, end: u64, rows: u64) -> Result<(), String> {
    let most = rows.saturating_mul(ROW_BYTES).saturating_add(SLACK);
    let (mut at, mut uncompressed, mut buf) = (start, 0u64, vec![0u8; 4096]);
    while at < end {
        let want = buf.len().min((end - at) as usize);
        file.seek(SeekFrom::Start(at)).map_err(|e| e.to_string())?;
        let mut got = 0;
        while got < want {
            match file.read(&mut buf[got..want]).map_err(|e| e.to_string())? {
                0 => break,
                n => got += n,
            }
        }
        let header = page_header(&buf[..got]).ok_or_else(|| format!("no page header at byte {at}"))?;
        let next = at.saturating_add(header.length as u64).saturating_add(header.compressed);
        if next > end {
            return Err(format!("the page at byte {at} runs past its column chunk (to byte {next} of {end})"));
        }
        uncompressed = uncompressed.saturating_add(header.uncompressed);
        if uncompressed > most {
            return Err(format!(
                "its pages claim {uncompressed} bytes uncompressed by byte {at}, more than {most} for {rows} rows: refused before decompressing"
            ));
        }
        at = next;
    }
    Ok(())
}

/// What a page header says of its page, and its own length in bytes.
#[derive(Debug, PartialEq)]
struct Header {
    length: usize,
    uncompressed: u64,
    compressed: u64,
}

/// The `PageHeader` at the start of `bytes`; `None` where it is not one (or runs past them).
fn page_header(bytes: &[u8]) -> Option<Header> {
    let mut t = Thrift { bytes, at: 0 };
    let (mut uncompressed, mut compressed, mut id) = (None, None, 0i16);
    loop {
        let byte = t.byte()?;
        if byte == 0 {
            break;
        }
        let kind = byte & 0x0f;
        id = match byte >> 4 {
            0 => zigzag(t.varint()?) as i16,
            delta => id.checked_add(delta as i16)?,
        };
        match (id, kind) {
            // uncompressed_page_size and compressed_page_size: i32, never negative.
            (2, 5) => uncompressed = u64::try_from(zigzag(t.varint()?)).ok(),
            (3, 5) => compressed = u64::try_from(zigzag(t.varint()?)).ok(),
            _ => t.skip(kind, 0)?,
        }
    }
    Some(Header { length: t.at, uncompressed: uncompressed?, compressed: compressed? })
}

fn zigzag(v: u64) -> i64 {
    (v >> 1) as i64 ^ -((v & 1) as i64)
}

/// Thrift's compact protocol over a byte slice.
struct Thrift<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Thrift<'_> {
    fn byte(&mut self) -> Option<u8> {
        let b = *self.bytes.get(self.at)?;
        self.at += 1;
        Some(b)
    }

    fn varint(&mut self) -> Option<u64> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = self.byte()?;
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Some(v);
            }
        }
        None
    }

    fn advance(&mut self, n: usize) -> Option<()> {
        self.at = self.at.checked_add(n).filter(|&a| a <= self.bytes.len())?;
        Some(())
    }

    /// Skips one value of compact type `kind`; structs and containers nest at most 16 deep.
    fn skip(&mut self, kind: u8, depth: u32) -> Option<()> {
        if depth > 16 {
            return None;
        }
        match kind {
            // true, false (as a field's type), or a byte.
            1 | 2 => Some(()),
            3 => self.advance(1),
            4..=6 => self.varint().map(|_| ()),
            7 => self.advance(8),
            8 => {
                let n = usize::try_from(self.varint()?).ok()?;
                self.advance(n)
            }
            9 | 10 => {
                let head = self.byte()?;
                let n = match head >> 4 {
                    15 => usize::try_from(self.varint()?).ok()?,
                    n => n as usize,
                };
                let element = head & 0x0f;
                for _ in 0..n {
                    // A list's booleans take a byte each.
                    if element == 1 || element == 2 {
                        self.advance(1)?;
                    } else {
                        self.skip(element, depth + 1)?;
                    }
                }
                Some(())
            }
            11 => {
                let n = usize::try_from(self.varint()?).ok()?;
                if n > 0 {
                    let kinds = self.byte()?;
                    for _ in 0..n {
                        self.skip(kinds >> 4, depth + 1)?;
                        self.skip(kinds & 0x0f, depth + 1)?;
                    }
                }
                Some(())
            }
            12 => {
                let mut id = 0i16;
                loop {
                    let byte = self.byte()?;
                    if byte == 0 {
                        return Some(());
                    }
                    if byte >> 4 == 0 {
                        id = zigzag(self.varint()?) as i16;
                    } else {
                        id = id.wrapping_add((byte >> 4) as i16);
                    }
                    let _ = id;
                    self.skip(byte & 0x0f, depth + 1)?;
                }
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_page_header_gives_its_sizes_and_its_length() {
        // type DATA_PAGE (field 1, i32 0), uncompressed 1000 (field 2), compressed 300
        // (field 3), then field 5 a struct { 1: i32 7 }, then stop.
        let bytes = [0x15, 0x00, 0x15, 0xd0, 0x0f, 0x15, 0xd8, 0x04, 0x2c, 0x15, 0x0e, 0x00, 0x00, 0xff];
        assert_eq!(page_header(&bytes), Some(Header { length: 13, uncompressed: 1000, compressed: 300 }));
        // Cut short, or a negative size: no header.
        assert_eq!(page_header(&bytes[..6]), None);
        assert_eq!(page_header(&[0x15, 0x00, 0x15, 0x01, 0x15, 0x02, 0x00]), None);
    }

    /// A page header claiming `uncompressed` bytes for `compressed` bytes, then those bytes.
    fn page(uncompressed: u64, compressed: u64) -> Vec<u8> {
        let mut b = vec![0x15, 0x00];
        for v in [uncompressed, compressed] {
            b.push(0x15);
            let mut z = v << 1;
            loop {
                let low = (z & 0x7f) as u8;
                z >>= 7;
                if z == 0 {
                    b.push(low);
                    break;
                }
                b.push(low | 0x80);
            }
        }
        b.push(0x00);
        b.extend(std::iter::repeat_n(7u8, compressed as usize));
        b
    }

    #[test]
    fn a_chunk_whose_pages_claim_more_than_its_rows_can_hold_is_refused_before_decompressing() {
        // Two honest pages of 1,000 rows: 64,000 bytes each at most.
        let mut chunk = page(50_000, 20);
        chunk.extend(page(60_000, 30));
        let end = chunk.len() as u64;
        assert_eq!(check_chunk(&mut std::io::Cursor::new(&chunk), 0, end, 2_000), Ok(()));
        // A page that claims 2 GB for 40 bytes: a bomb, refused by what it claims.
        let bomb = page(2_000_000_000, 40);
        let e = check_chunk(&mut std::io::Cursor::new(&bomb), 0, bomb.len() as u64, 2_000).unwrap_err();
        assert!(e.contains("claim 2000000000 bytes uncompressed") && e.contains("refused before decompressing"), "{e}");
        // A page whose bytes run past the chunk, and bytes that are no header.
        let e = check_chunk(&mut std::io::Cursor::new(&chunk), 0, end - 1, 2_000).unwrap_err();
        assert!(e.contains("runs past its column chunk"), "{e}");
        let e = check_chunk(&mut std::io::Cursor::new(&[0xffu8; 16]), 0, 16, 2_000).unwrap_err();
        assert!(e.contains("no page header at byte 0"), "{e}");
    }
}
