//! TFRecord files, as TensorFlow writes them: each record is a little-endian u64 length, the
//! masked CRC-32C of those 8 bytes, the payload, and the masked CRC-32C of the payload. Read
//! one record at a time (a Waymo segment is about 1 GB), every checksum checked.

use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};

use crate::data::error::{Error, Result};

/// TensorFlow's CRC mask: rotate right by 15 bits, add a constant (`tsl/lib/hash/crc32c.h`).
pub fn masked_crc(bytes: &[u8]) -> u32 {
    let c = crc32c::crc32c(bytes);
    c.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// A record longer than this is refused on a stream whose size is unknown (a pipe).
const MAX_STREAM_RECORD: u64 = 1 << 30;

/// Reads the records of one TFRecord file in order.
pub struct Reader {
    path: PathBuf,
    file: BufReader<std::fs::File>,
    /// Byte offset of the next record.
    offset: u64,
    /// The file's length, when it is a regular file.
    len: Option<u64>,
}

impl Reader {
    pub fn open(path: &Path) -> Result<Reader> {
        let r = Reader::reopen(path)?;
        let meta = r.file.get_ref().metadata().map_err(|e| Error::io(path, e))?;
        crate::data::atomic::note_input(path, &meta);
        Ok(r)
    }

    /// [`Reader::open`] of a file already noted as an input (a segment read again for a
    /// frame's sensor data).
    pub fn reopen(path: &Path) -> Result<Reader> {
        let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let meta = f.metadata().map_err(|e| Error::io(path, e))?;
        if meta.is_dir() {
            return Err(Error::file(path, "is a directory, expected a TFRecord file"));
        }
        let len = meta.file_type().is_file().then_some(meta.len());
        Ok(Reader { path: path.to_owned(), file: BufReader::with_capacity(1 << 20, f), offset: 0, len })
    }

    fn bad(&self, at: u64, msg: impl std::fmt::Display) -> Error {
        Error::file(&self.path, format!("record at byte offset {at}: {msg}"))
    }

    /// Fills `buf` completely; `Ok(false)` on a clean end of file before the first byte.
    fn fill(&mut self, buf: &mut [u8], at: u64, what: &str) -> Result<bool> {
        let mut got = 0;
        while got < buf.len() {
            match self.file.read(&mut buf[got..]) {
                Ok(0) if got == 0 && what == "header" => return Ok(false),
                Ok(0) => return Err(self.bad(at, format!("cut off in its {what} (the file ends)"))),
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(Error::io(&self.path, e)),
            }
        }
        Ok(true)
    }

    /// Moves to the record at byte `offset` (one that [`Reader::next_record`] gave before).
    pub fn seek(&mut self, offset: u64) -> Result<()> {
        use std::io::Seek;
        self.file.seek(std::io::SeekFrom::Start(offset)).map_err(|e| Error::io(&self.path, e))?;
        self.offset = offset;
        Ok(())
    }

    /// The next record's payload and its byte offset, or None at the end of the file.
    pub fn next_record(&mut self) -> Result<Option<(u64, Vec<u8>)>> {
        let at = self.offset;
        let mut head = [0u8; 12];
        if !self.fill(&mut head, at, "header")? {
            return Ok(None);
        }
        let len = u64::from_le_bytes(head[..8].try_into().expect("8 bytes"));
        let crc = u32::from_le_bytes(head[8..].try_into().expect("4 bytes"));
        if masked_crc(&head[..8]) != crc {
            return Err(self.bad(at, "its length's CRC does not match (not a TFRecord file, or corrupt)"));
        }
        let left = self.len.map(|l| l.saturating_sub(at + 12));
        let limit = left.map_or(MAX_STREAM_RECORD, |l| l.saturating_sub(4));
        if len > limit {
            let why = match left {
                Some(l) => format!("cut off: it claims {len} bytes and a 4-byte CRC, the file has {l} bytes left"),
                None => format!(
                    "it claims {len} bytes, more than the {MAX_STREAM_RECORD} a record read from a stream may have"
                ),
            };
            return Err(self.bad(at, why));
        }
        let mut data = vec![0u8; len as usize];
        self.fill(&mut data, at, "payload")?;
        let mut tail = [0u8; 4];
        self.fill(&mut tail, at, "payload CRC")?;
        if masked_crc(&data) != u32::from_le_bytes(tail) {
            return Err(self.bad(at, "its payload's CRC does not match (corrupt record)"));
        }
        self.offset = at + 16 + len;
        Ok(Some((at, data)))
    }
}

/// Writes one record.
pub fn write_record(w: &mut dyn Write, data: &[u8]) -> std::io::Result<()> {
    let len = (data.len() as u64).to_le_bytes();
    w.write_all(&len)?;
    w.write_all(&masked_crc(&len).to_le_bytes())?;
    w.write_all(data)?;
    w.write_all(&masked_crc(data).to_le_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file_with(bytes: &[u8]) -> tempfile::NamedTempFile {
        let mut f = tempfile::NamedTempFile::new().unwrap();
        f.write_all(bytes).unwrap();
        f
    }

    fn records(bytes: &[u8]) -> Result<Vec<(u64, Vec<u8>)>> {
        let f = file_with(bytes);
        let mut r = Reader::open(f.path())?;
        let mut out = Vec::new();
        while let Some(rec) = r.next_record()? {
            out.push(rec);
        }
        Ok(out)
    }

    #[test]
    fn the_mask_is_tensorflows() {
        // CRC-32C("123456789") = 0xE3069283, a published check value; masked by hand.
        assert_eq!(crc32c::crc32c(b"123456789"), 0xe306_9283);
        assert_eq!(masked_crc(b"123456789"), 0xe306_9283u32.rotate_right(15).wrapping_add(0xa282_ead8));
    }

    #[test]
    fn records_round_trip_with_their_offsets() {
        let mut bytes = Vec::new();
        write_record(&mut bytes, b"abc").unwrap();
        write_record(&mut bytes, b"").unwrap();
        write_record(&mut bytes, &[7u8; 1000]).unwrap();
        let r = records(&bytes).unwrap();
        assert_eq!(r.len(), 3);
        assert_eq!(r[0], (0, b"abc".to_vec()));
        assert_eq!(r[1], (19, vec![]));
        assert_eq!(r[2].0, 35);
        assert_eq!(r[2].1.len(), 1000);
    }

    #[test]
    fn a_flipped_byte_a_cut_and_a_huge_length_are_named_by_offset() {
        let mut bytes = Vec::new();
        write_record(&mut bytes, b"first").unwrap();
        write_record(&mut bytes, b"second").unwrap();
        let mut flipped = bytes.clone();
        flipped[21 + 12 + 2] ^= 1; // inside the second payload
        let e = records(&flipped).unwrap_err().to_string();
        assert!(e.contains("record at byte offset 21") && e.contains("payload's CRC"), "{e}");
        let e = records(&bytes[..bytes.len() - 3]).unwrap_err().to_string();
        assert!(e.contains("offset 21") && e.contains("cut off"), "{e}");
        // A length of 2^60 with a valid CRC: refused before any allocation.
        let len = (1u64 << 60).to_le_bytes();
        let mut huge = len.to_vec();
        huge.extend_from_slice(&masked_crc(&len).to_le_bytes());
        let e = records(&huge).unwrap_err().to_string();
        assert!(e.contains("offset 0") && e.contains("claims 1152921504606846976 bytes and a 4-byte CRC"), "{e}");
        let e = records(b"{\"not\": \"a tfrecord\"}").unwrap_err().to_string();
        assert!(e.contains("length's CRC"), "{e}");
    }
}
