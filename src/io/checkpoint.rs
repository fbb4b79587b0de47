//! Checkpoints: the whole run state in one binary file, written atomically, with the previous
//! one kept beside it.

use std::path::Path;

const MAGIC: &[u8; 8] = b"FIVEFLD2";

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{file}: cannot read checkpoint: {source}")]
    Io {
        file: String,
        source: std::io::Error,
    },
    #[error("{file}: not a fivefold checkpoint (or written by another version)")]
    Magic { file: String },
    #[error("{file}: damaged checkpoint: {reason}")]
    Decode { file: String, reason: String },
}

pub fn save<T: serde::Serialize>(path: &Path, state: &T) -> std::io::Result<()> {
    let mut bytes = MAGIC.to_vec();
    bincode::serialize_into(&mut bytes, state).map_err(std::io::Error::other)?;
    if path.exists() {
        let prev = path.with_extension("prev.bin");
        std::fs::copy(path, prev)?;
    }
    super::atomic_write(path, &bytes)
}

pub fn load<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, CheckpointError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io {
        file: file.clone(),
        source,
    })?;
    decode(&bytes, &file)
}

/// A checkpoint's bytes (read from a file, or embedded in the program); `file` names them in
/// errors.
pub fn decode<T: serde::de::DeserializeOwned>(
    bytes: &[u8],
    file: &str,
) -> Result<T, CheckpointError> {
    let file = file.to_string();
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(CheckpointError::Magic { file });
    }
    bincode::deserialize(&bytes[MAGIC.len()..]).map_err(|e| CheckpointError::Decode {
        file,
        reason: e.to_string(),
    })
}
