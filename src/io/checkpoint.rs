//! Checkpoints and other binary state files: a checksummed header, a bincode payload, and
//! validation of the decoded value before anyone uses it.
//!
//! Layout (all integers little-endian):
//!
//! | bytes  | what                                                   |
//! | ------ | ------------------------------------------------------ |
//! | 0..8   | magic `FIVEFOLD`                                       |
//! | 8..12  | format version ([`FORMAT_VERSION`])                    |
//! | 12..16 | kind of payload ([`Payload::KIND`], e.g. `RUN_`)        |
//! | 16..24 | payload length in bytes                                |
//! | 24..28 | CRC-32 of the payload                                  |
//! | 28..32 | CRC-32 of bytes 0..28                                  |
//! | 32..   | payload: bincode, fixed-width integers                 |
//!
//! A CRC-32 catches every single-bit error and every burst of up to 32 bits, so a flipped bit
//! never decodes; the header has its own CRC so a damaged length reads as a damaged header, not
//! as a truncated file. What the checksum cannot know (a state written wrong, or a file put
//! together by hand) the payload's [`Payload::validate`] checks after decoding.

use bincode::Options;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// Version of the file layout and of the payloads' encoding.
pub const FORMAT_VERSION: u32 = 3;
/// Bytes before the payload.
pub const HEADER_LEN: usize = 32;
const MAGIC: &[u8; 8] = b"FIVEFOLD";
/// The magic of format 2 (no header, no checksum).
const MAGIC_V2: &[u8; 8] = b"FIVEFLD2";

/// A value that can be stored in a checkpoint file.
pub trait Payload: Serialize + DeserializeOwned {
    /// Four bytes naming what the file holds, so that one kind is never read as another.
    const KIND: [u8; 4];
    /// Every invariant a decoded value must satisfy before it is used (counts, indices,
    /// finiteness, geometry); `Err` carries the reason.
    fn validate(&self) -> Result<(), String> {
        Ok(())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{file}: cannot read checkpoint: {reason}")]
    Io {
        file: String,
        reason: String,
        kind: std::io::ErrorKind,
    },
    #[error("{file}: not a fivefold checkpoint (no FIVEFOLD header)")]
    Magic { file: String },
    #[error(
        "{file}: written in checkpoint format {found}; this version reads format {FORMAT_VERSION} (start the run again without --resume)"
    )]
    Version { file: String, found: u32 },
    #[error("{file}: holds {found}, not {expected}")]
    Kind {
        file: String,
        found: String,
        expected: String,
    },
    #[error("{file}: damaged checkpoint: {reason}")]
    Damaged { file: String, reason: String },
    #[error("{file}: damaged checkpoint: {reason}")]
    Decode { file: String, reason: String },
    #[error("{file}: refused checkpoint: the decoded state is invalid: {reason}")]
    Invalid { file: String, reason: String },
}

impl CheckpointError {
    /// Whether the file simply is not there (as opposed to being unreadable or damaged).
    pub fn is_missing(&self) -> bool {
        matches!(self, CheckpointError::Io { kind, .. } if *kind == std::io::ErrorKind::NotFound)
    }
}

fn options() -> impl Options {
    bincode::DefaultOptions::new()
        .with_fixint_encoding()
        .reject_trailing_bytes()
}

fn kind_name(kind: &[u8]) -> String {
    match kind {
        b"RUN_" => "a run state".into(),
        b"SNAP" => "a snapshot".into(),
        b"WRLD" => "a world".into(),
        other => format!("an unknown kind {:?}", String::from_utf8_lossy(other)),
    }
}

/// The header and the payload, ready to be written.
pub fn seal(kind: [u8; 4], payload: &[u8]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&kind);
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(payload).to_le_bytes());
    let header_crc = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&header_crc.to_le_bytes());
    bytes.extend_from_slice(payload);
    bytes
}

/// The whole file for `value`.
pub fn encode<T: Payload>(value: &T) -> Result<Vec<u8>, bincode::Error> {
    Ok(seal(T::KIND, &options().serialize(value)?))
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Checks the header and the checksum; returns the payload.
pub fn verify<'a>(file: &str, bytes: &'a [u8], kind: [u8; 4]) -> Result<&'a [u8], CheckpointError> {
    let damaged = |reason: String| CheckpointError::Damaged {
        file: file.to_string(),
        reason,
    };
    if bytes.len() >= MAGIC_V2.len() && &bytes[..MAGIC_V2.len()] == MAGIC_V2 {
        return Err(CheckpointError::Version {
            file: file.to_string(),
            found: 2,
        });
    }
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(CheckpointError::Magic {
            file: file.to_string(),
        });
    }
    if bytes.len() < HEADER_LEN {
        return Err(damaged(format!(
            "unexpected end of file in the header ({} of {HEADER_LEN} bytes)",
            bytes.len()
        )));
    }
    let stored = u32_at(bytes, 28);
    let computed = crc32fast::hash(&bytes[..28]);
    if stored != computed {
        return Err(damaged(format!(
            "header checksum mismatch (stored {stored:08x}, computed {computed:08x})"
        )));
    }
    let version = u32_at(bytes, 8);
    if version != FORMAT_VERSION {
        return Err(CheckpointError::Version {
            file: file.to_string(),
            found: version,
        });
    }
    if bytes[12..16] != kind {
        return Err(CheckpointError::Kind {
            file: file.to_string(),
            found: kind_name(&bytes[12..16]),
            expected: kind_name(&kind),
        });
    }
    let mut len = [0u8; 8];
    len.copy_from_slice(&bytes[16..24]);
    let len = u64::from_le_bytes(len);
    let have = (bytes.len() - HEADER_LEN) as u64;
    if have < len {
        return Err(damaged(format!(
            "unexpected end of file ({have} of {len} payload bytes)"
        )));
    }
    if have > len {
        return Err(damaged(format!(
            "{} bytes after the end of the payload",
            have - len
        )));
    }
    let payload = &bytes[HEADER_LEN..];
    let stored = u32_at(bytes, 24);
    let computed = crc32fast::hash(payload);
    if stored != computed {
        return Err(damaged(format!(
            "payload checksum mismatch (stored {stored:08x}, computed {computed:08x})"
        )));
    }
    Ok(payload)
}

/// Decodes and validates a whole file held in memory; `file` names it in errors.
pub fn decode<T: Payload>(file: &str, bytes: &[u8]) -> Result<T, CheckpointError> {
    let payload = verify(file, bytes, T::KIND)?;
    let value: T = options()
        .with_limit(payload.len() as u64)
        .deserialize(payload)
        .map_err(|e| CheckpointError::Decode {
            file: file.to_string(),
            reason: match *e {
                bincode::ErrorKind::Io(ref io)
                    if io.kind() == std::io::ErrorKind::UnexpectedEof =>
                {
                    "unexpected end of file".into()
                }
                ref other => other.to_string(),
            },
        })?;
    value
        .validate()
        .map_err(|reason| CheckpointError::Invalid {
            file: file.to_string(),
            reason,
        })?;
    Ok(value)
}

/// Reads, checks and validates a file.
pub fn load<T: Payload>(path: &Path) -> Result<T, CheckpointError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| CheckpointError::Io {
        file: file.clone(),
        reason: plain_io(&e),
        kind: e.kind(),
    })?;
    decode(&file, &bytes)
}

/// An I/O error in words, without the OS's code.
fn plain_io(e: &std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => "no such file".into(),
        std::io::ErrorKind::PermissionDenied => "permission denied".into(),
        _ => e.to_string(),
    }
}

/// Writes `value` atomically (temporary file, fsync, rename).
pub fn save<T: Payload>(path: &Path, value: &T) -> std::io::Result<()> {
    let bytes = encode(value).map_err(std::io::Error::other)?;
    super::atomic_write(path, &bytes)?;
    sync_dir(path);
    Ok(())
}

/// The file that keeps the checkpoint before `path` (`checkpoint.bin` → `checkpoint.prev.bin`).
pub fn previous_path(path: &Path) -> PathBuf {
    path.with_extension("prev.bin")
}

/// Writes `value` atomically, first keeping the file it replaces as [`previous_path`] when
/// that file checks out (a damaged one never replaces a good previous one). `path` exists at
/// every moment: the previous file is a hard link (or a copy) renamed into place.
pub fn save_keeping_previous<T: Payload>(path: &Path, value: &T) -> std::io::Result<()> {
    let bytes = encode(value).map_err(std::io::Error::other)?;
    if let Ok(old) = std::fs::read(path)
        && verify("", &old, T::KIND).is_ok()
    {
        let prev = previous_path(path);
        let staged = prev.with_extension("bin.tmp");
        let _ = std::fs::remove_file(&staged);
        if std::fs::hard_link(path, &staged).is_err() {
            super::atomic_write(&staged, &old)?;
        }
        std::fs::rename(&staged, &prev)?;
    }
    super::atomic_write(path, &bytes)?;
    sync_dir(path);
    Ok(())
}

/// Makes the renames in `path`'s folder durable (best effort: not every platform can).
fn sync_dir(path: &Path) {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

/// A benchmark's cached world.
impl Payload for crate::dem::World {
    const KIND: [u8; 4] = *b"WRLD";
    fn validate(&self) -> Result<(), String> {
        self.check_invariants().map_err(|e| e.to_string())
    }
}

impl Payload for crate::snapshot::Snapshot {
    const KIND: [u8; 4] = *b"SNAP";
    /// Per-sphere arrays of one length, contacts between listed spheres.
    fn validate(&self) -> Result<(), String> {
        let n = self.pos.len();
        for (what, len) in [
            ("ids", self.ids.len()),
            ("body", self.body.len()),
            ("vel", self.vel.len()),
            ("omega", self.omega.len()),
            ("force", self.force.len()),
            ("radius", self.radius.len()),
            ("mass", self.mass.len()),
        ] {
            if len != n {
                return Err(format!("{what} has {len} entries, expected {n}"));
            }
        }
        if self.n_free > n {
            return Err(format!("n_free {} exceeds the {n} spheres", self.n_free));
        }
        if let Some(c) = self
            .contacts
            .iter()
            .find(|c| c.i as usize >= n || c.j as usize >= n)
        {
            return Err(format!("contact {}–{} names a sphere past {n}", c.i, c.j));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, serde::Serialize, serde::Deserialize)]
    struct Thing {
        a: Vec<u32>,
        b: f64,
    }

    impl Payload for Thing {
        const KIND: [u8; 4] = *b"TEST";
        fn validate(&self) -> Result<(), String> {
            if self.b.is_finite() {
                Ok(())
            } else {
                Err("b is not finite".into())
            }
        }
    }

    #[test]
    fn round_trip_and_every_damage_named() {
        let t = Thing {
            a: vec![1, 2, 3],
            b: 0.5,
        };
        let bytes = encode(&t).unwrap();
        assert_eq!(decode::<Thing>("t", &bytes).unwrap(), t);
        let err = |b: &[u8]| decode::<Thing>("t", b).unwrap_err().to_string();
        assert!(err(&bytes[..bytes.len() - 1]).contains("unexpected end of file"));
        assert!(err(&bytes[..20]).contains("unexpected end of file in the header"));
        let mut extra = bytes.clone();
        extra.push(0);
        assert!(err(&extra).contains("after the end of the payload"));
        let mut flip = bytes.clone();
        flip[HEADER_LEN + 2] ^= 4;
        assert!(err(&flip).contains("payload checksum"));
        let mut flip = bytes.clone();
        flip[17] ^= 1;
        assert!(err(&flip).contains("header checksum"));
        assert!(err(b"FIVEFLD2rest").contains("format 2"));
        assert!(err(b"hello").contains("not a fivefold checkpoint"));
        let other = seal(*b"SNAP", &bytes[HEADER_LEN..]);
        assert!(err(&other).contains("holds a snapshot"));
        let bad = encode(&Thing {
            a: vec![],
            b: f64::NAN,
        })
        .unwrap();
        assert!(err(&bad).contains("invalid: b is not finite"));
    }

    #[test]
    fn previous_file_is_kept_only_when_sound() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("checkpoint.bin");
        let th = |b: f64| Thing { a: vec![7], b };
        save_keeping_previous(&p, &th(1.0)).unwrap();
        assert!(!previous_path(&p).exists());
        save_keeping_previous(&p, &th(2.0)).unwrap();
        assert_eq!(load::<Thing>(&previous_path(&p)).unwrap(), th(1.0));
        // A damaged current file does not replace the good previous one.
        let mut b = std::fs::read(&p).unwrap();
        let last = b.len() - 1;
        b[last] ^= 0x80;
        std::fs::write(&p, &b).unwrap();
        save_keeping_previous(&p, &th(3.0)).unwrap();
        assert_eq!(load::<Thing>(&previous_path(&p)).unwrap(), th(1.0));
        assert_eq!(load::<Thing>(&p).unwrap(), th(3.0));
        let missing = load::<Thing>(&dir.path().join("none.bin")).unwrap_err();
        assert!(missing.is_missing());
        assert_eq!(missing.to_string().matches("no such file").count(), 1);
    }
}
