//! Checkpoints: a role's state (population, RNG, short-term memory...) in one file, written
//! atomically (temp file, fsync, rename) so a kill at any moment leaves either the old or the
//! new checkpoint, never half of one. A header (magic, kind, length, checksum) makes a
//! truncated or foreign file an error that names the file instead of garbage state.

use mdb_wire::{Role, StoredPair};
use serde::{de::DeserializeOwned, Serialize};
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"MDBCKPT1";

/// The most a checkpoint's state may claim to hold (bytes): a damaged or hostile file is
/// refused instead of allocated (the largest state, a bootstrap world evolver, is ~1 MB).
const STATE_LIMIT: usize = 1 << 28;
/// The most one record of the pair log may claim to hold.
const RECORD_LIMIT: usize = 1 << 16;

/// What is wrong with a checkpoint or the pair log, and which file it is.
#[derive(Debug)]
pub enum CheckpointError {
    /// The operating system refused: what was being done (`create`, `write`, …) and its error.
    Io { path: PathBuf, action: String, source: std::io::Error },
    /// A state that bincode cannot encode.
    Encode { path: PathBuf, source: bincode::error::EncodeError },
    /// Not a checkpoint of this kind, or damaged: truncated, corrupt, foreign.
    Damaged { path: PathBuf, problem: String },
    /// A sound file whose state does not decode: written by another build of mdb.
    OtherBuild { path: PathBuf, source: bincode::error::DecodeError },
    /// A record of the pair log that does not decode.
    CorruptRecord { path: PathBuf, record: usize, source: bincode::error::DecodeError },
}

impl CheckpointError {
    pub fn path(&self) -> &Path {
        match self {
            Self::Io { path, .. }
            | Self::Encode { path, .. }
            | Self::Damaged { path, .. }
            | Self::OtherBuild { path, .. }
            | Self::CorruptRecord { path, .. } => path,
        }
    }
    fn io(path: &Path, action: impl fmt::Display, source: std::io::Error) -> Self {
        Self::Io { path: path.to_path_buf(), action: action.to_string(), source }
    }
    fn damaged(path: &Path, problem: impl Into<String>) -> Self {
        Self::Damaged { path: path.to_path_buf(), problem: problem.into() }
    }
}

impl fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "checkpoint {}: ", self.path().display())?;
        match self {
            Self::Io { action, source, .. } => write!(f, "cannot {action}: {source}"),
            Self::Encode { source, .. } => write!(f, "cannot encode: {source}"),
            Self::Damaged { problem, .. } => f.write_str(problem),
            Self::OtherBuild { source, .. } => write!(
                f,
                "cannot decode ({source}): a checksum-valid checkpoint that does not decode was written by another \
                 build of mdb, whose state has other fields; resume it with that build"
            ),
            Self::CorruptRecord { record, source, .. } => write!(f, "corrupt record {record}: {source}"),
        }
    }
}

impl std::error::Error for CheckpointError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Io { source, .. } => Some(source),
            Self::Encode { source, .. } => Some(source),
            Self::OtherBuild { source, .. } | Self::CorruptRecord { source, .. } => Some(source),
            Self::Damaged { .. } => None,
        }
    }
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x100000001b3))
}

/// Writes `value` as a checkpoint of `kind` to `path`, atomically.
pub fn save<T: Serialize>(path: &Path, kind: &str, value: &T) -> Result<(), CheckpointError> {
    let payload = bincode::serde::encode_to_vec(value, bincode::config::standard())
        .map_err(|source| CheckpointError::Encode { path: path.to_path_buf(), source })?;
    let mut bytes = Vec::with_capacity(payload.len() + 64);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&(kind.len() as u32).to_le_bytes());
    bytes.extend_from_slice(kind.as_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&fnv1a(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    let tmp = path.with_extension("tmp");
    let mut f =
        std::fs::File::create(&tmp).map_err(|e| CheckpointError::io(path, format!("create {}", tmp.display()), e))?;
    f.write_all(&bytes)
        .and_then(|_| f.sync_all())
        .map_err(|e| CheckpointError::io(path, format!("write {}", tmp.display()), e))?;
    std::fs::rename(&tmp, path)
        .map_err(|e| CheckpointError::io(path, format!("rename {} into place", tmp.display()), e))
}

/// Reads a checkpoint of `kind`; `Ok(None)` when there is none.
pub fn load<T: DeserializeOwned>(path: &Path, kind: &str) -> Result<Option<T>, CheckpointError> {
    let fail = |problem: String| CheckpointError::damaged(path, problem);
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(CheckpointError::io(path, "read", e)),
    };
    let mut rest = bytes.as_slice();
    let mut take = |n: usize, what: &str| -> Result<&[u8], CheckpointError> {
        if rest.len() < n {
            return Err(fail(format!("truncated in the {what} ({} bytes in all)", bytes.len())));
        }
        let (head, tail) = rest.split_at(n);
        rest = tail;
        Ok(head)
    };
    if take(8, "magic")? != MAGIC {
        return Err(fail("is not an mdb checkpoint (wrong magic)".into()));
    }
    let klen = u32::from_le_bytes(take(4, "header")?.try_into().map_err(|_| fail("bad header".into()))?) as usize;
    let found = take(klen.min(256), "header")?.to_vec();
    if found != kind.as_bytes() {
        return Err(fail(format!("holds a `{}` checkpoint, expected `{kind}`", String::from_utf8_lossy(&found))));
    }
    let len = u64::from_le_bytes(take(8, "header")?.try_into().map_err(|_| fail("bad header".into()))?) as usize;
    let sum = u64::from_le_bytes(take(8, "header")?.try_into().map_err(|_| fail("bad header".into()))?);
    let payload = take(len, "payload")?;
    if fnv1a(payload) != sum {
        return Err(fail("checksum mismatch: the file is corrupt".into()));
    }
    let (value, _) =
        bincode::serde::decode_from_slice(payload, bincode::config::standard().with_limit::<STATE_LIMIT>())
            .map_err(|source| CheckpointError::OtherBuild { path: path.to_path_buf(), source })?;
    Ok(Some(value))
}

/// Where each role keeps its checkpoint in a run directory.
pub fn path(run_dir: &Path, role: Role) -> PathBuf {
    run_dir.join("checkpoints").join(format!("{}.ckpt", role.name()))
}

/// The run's log of action-perception pairs, appended by the environment before it publishes
/// a pair ("every pair is on disk before anyone acts on it"), read by a restarted evolver to
/// catch up with what it missed. One record per pair: length (u32 LE), then the pair as bincode.
pub fn pairs_log(run_dir: &Path) -> PathBuf {
    run_dir.join("pairs.log")
}

/// Appends one pair to the log and syncs it to disk.
pub fn append_pair(log: &Path, pair: &StoredPair) -> Result<(), CheckpointError> {
    let bytes = bincode::serde::encode_to_vec(pair, bincode::config::standard())
        .map_err(|source| CheckpointError::Encode { path: log.to_path_buf(), source })?;
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .map_err(|e| CheckpointError::io(log, "open", e))?;
    let mut rec = (bytes.len() as u32).to_le_bytes().to_vec();
    rec.extend_from_slice(&bytes);
    f.write_all(&rec).and_then(|_| f.sync_data()).map_err(|e| CheckpointError::io(log, "append", e))
}

/// The log's records in order: each one's end (bytes from the start) and its pair, decoded
/// within [`RECORD_LIMIT`]; a torn last record (a kill mid-append) ends the walk.
fn records(bytes: &[u8]) -> impl Iterator<Item = (usize, Result<StoredPair, bincode::error::DecodeError>)> + '_ {
    let mut at = 0;
    std::iter::from_fn(move || {
        let rest = &bytes[at..];
        let n = u32::from_le_bytes(rest.get(..4)?.try_into().ok()?) as usize;
        let record = rest.get(4..4 + n)?;
        at += 4 + n;
        let pair = bincode::serde::decode_from_slice(record, bincode::config::standard().with_limit::<RECORD_LIMIT>());
        Some((at, pair.map(|(p, _)| p)))
    })
}

/// The log's bytes; none when there is no log yet.
fn read_log(log: &Path) -> Result<Vec<u8>, CheckpointError> {
    match std::fs::read(log) {
        Ok(b) => Ok(b),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(CheckpointError::io(log, "read", e)),
    }
}

/// Every pair in the log, in order; a torn last record (a kill mid-append) is ignored.
pub fn read_pairs(log: &Path) -> Result<Vec<StoredPair>, CheckpointError> {
    let bytes = read_log(log)?;
    let mut out = Vec::new();
    for (_, pair) in records(&bytes) {
        match pair {
            Ok(p) => out.push(p),
            Err(source) => {
                return Err(CheckpointError::CorruptRecord { path: log.to_path_buf(), record: out.len() + 1, source })
            }
        }
    }
    Ok(out)
}

/// Cuts the pair log back to what the environment's checkpoint covers: a torn last record (a
/// kill or a full disk mid-append) and any pair after iteration `through` (appended before a
/// kill stopped its checkpoint), which the environment is about to run again. Returns the
/// bytes cut.
pub fn truncate_pairs(log: &Path, through: u64) -> Result<u64, CheckpointError> {
    let bytes = read_log(log)?;
    let keep = records(&bytes)
        .take_while(|(_, pair)| pair.as_ref().is_ok_and(|p| p.iteration <= through))
        .last()
        .map_or(0, |(end, _)| end);
    let cut = (bytes.len() - keep) as u64;
    if cut > 0 {
        let f = std::fs::OpenOptions::new().write(true).open(log).map_err(|e| CheckpointError::io(log, "open", e))?;
        f.set_len(keep as u64).and_then(|_| f.sync_data()).map_err(|e| CheckpointError::io(log, "truncate", e))?;
    }
    Ok(cut)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_every_kind_of_damage_is_named() {
        let dir = std::env::temp_dir().join(format!("mdb-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("a.ckpt");
        assert!(load::<Vec<f32>>(&p, "pop").unwrap().is_none());
        save(&p, "pop", &vec![1.0f32, 2.0, 3.0]).unwrap();
        assert_eq!(load::<Vec<f32>>(&p, "pop").unwrap(), Some(vec![1.0, 2.0, 3.0]));
        assert!(load::<Vec<f32>>(&p, "stm").unwrap_err().to_string().contains("expected `stm`"));
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 3]).unwrap();
        assert!(load::<Vec<f32>>(&p, "pop").unwrap_err().to_string().contains("truncated"));
        let mut flipped = bytes.clone();
        *flipped.last_mut().unwrap() ^= 0xff;
        std::fs::write(&p, &flipped).unwrap();
        assert!(load::<Vec<f32>>(&p, "pop").unwrap_err().to_string().contains("checksum"));
        std::fs::write(&p, b"hello world, not a checkpoint").unwrap();
        assert!(load::<Vec<f32>>(&p, "pop").unwrap_err().to_string().contains("magic"));
        // A sound file of a state with other fields (another build): said so.
        save(&p, "pop", &(Some(7u8), vec![0u64; 3])).unwrap();
        let e = load::<(Option<u8>, Vec<u64>, String)>(&p, "pop").unwrap_err().to_string();
        assert!(e.contains("cannot decode") && e.contains("another build"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_pair_log_survives_a_torn_last_record() {
        let dir = std::env::temp_dir().join(format!("mdb-pairs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let log = pairs_log(&dir);
        let _ = std::fs::remove_file(&log);
        for k in 1..=3u64 {
            let p = mdb_wire::ActionPerceptionPair::new(k, &[1.0], &[0.5; 6], &[0.2], 0.2, false);
            append_pair(&log, &StoredPair::from(&p)).unwrap();
        }
        let mut bytes = std::fs::read(&log).unwrap();
        bytes.extend_from_slice(&[200, 0, 0, 0, 1, 2]);
        std::fs::write(&log, &bytes).unwrap();
        let pairs = read_pairs(&log).unwrap();
        assert_eq!(pairs.iter().map(|p| p.iteration).collect::<Vec<_>>(), vec![1, 2, 3]);
        // Cut back to the checkpoint's iteration 2: the torn record and pair 3 go, and a pair
        // appended afterwards reads back in order.
        assert!(truncate_pairs(&log, 2).unwrap() > 0);
        let p = mdb_wire::ActionPerceptionPair::new(3, &[1.0], &[0.25; 6], &[0.2], 0.2, false);
        append_pair(&log, &StoredPair::from(&p)).unwrap();
        let pairs = read_pairs(&log).unwrap();
        assert_eq!(pairs.iter().map(|p| p.iteration).collect::<Vec<_>>(), vec![1, 2, 3]);
        assert_eq!(pairs[2].genes, vec![0.25; 6]);
        assert_eq!(truncate_pairs(&log, 3).unwrap(), 0, "nothing to cut");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
