//! Checkpoints: a role's state (population, RNG, short-term memory...) in one file, written
//! atomically (temp file, fsync, rename) so a kill at any moment leaves either the old or the
//! new checkpoint, never half of one. A header (magic and format, the experiment, the kind of
//! state, length, checksum) makes a truncated, foreign or other build's file an error that
//! names the file instead of garbage state; the pair log has a header of its own.

use mdb_experiment::Config;
use mdb_wire::{Role, StoredPair};
use serde::{de::DeserializeOwned, Serialize};
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The layout of checkpoints and of the pair log, and of the states and pairs in them. Bump
/// it whenever a saved state, the stored pair or a header changes: a file of another format
/// is refused at once, naming both formats, instead of failing to decode. Format 1 (before
/// this header) had no experiment in its checkpoints and no header on its pair log; format 3
/// saves the short-term memory's forgetting rule as one enum (`redundant` added); format 4
/// adds the long-term memory of a life of several starts to the evolvers' states; format 5
/// gives that memory the starts begun and abandoned (`[restarts] check`, `poor`); format 6
/// drops the options no experiment used (the short-term memory's forgetting rules, exploration
/// and fallback on surprise) from the saved states; format 7 keeps the strategy evolver's last
/// explorations, not only the newest (the concurrent cycle has two pending).
pub const FORMAT: u8 = 7;
/// A checkpoint starts with this, then the format as an ASCII digit (`MDBCKPT3`).
const CHECKPOINT_MAGIC: &[u8; 7] = b"MDBCKPT";
/// The pair log starts with this, the format digit and the experiment (u64 LE).
pub const LOG_MAGIC: &[u8; 7] = b"MDBPAIR";
const LOG_HEADER: usize = 8 + 8;

/// The most a checkpoint's state may claim to hold (bytes): a damaged or hostile file is
/// refused instead of allocated (the largest state, a bootstrap world evolver, is ~1 MB).
const STATE_LIMIT: usize = 1 << 28;
/// The most one record of the pair log may claim to hold.
const RECORD_LIMIT: usize = 1 << 16;

/// The experiment a run's files belong to: a fingerprint of its configuration, without what
/// `up --resume` may change (the iterations) and what does not change the life (timeouts and
/// supervision). A checkpoint or pair log of another experiment is refused.
pub fn experiment(cfg: &Config) -> u64 {
    let paper = Config::paper(cfg.task);
    // Where the roles run is not the experiment: a life split across hosts is the same life.
    let life = Config {
        iterations: 0,
        timeouts: paper.timeouts,
        supervision: paper.supervision,
        hosts: Default::default(),
        placement: Default::default(),
        tls: None,
        ..cfg.clone()
    };
    // A Config always encodes (plain numbers, strings and vectors).
    bincode::serde::encode_to_vec(&life, bincode::config::standard()).map_or(0, |b| fnv1a(&b))
}

/// A run directory's files as one experiment reads and writes them.
#[derive(Debug, Clone, Copy)]
pub struct RunFiles<'a> {
    pub dir: &'a Path,
    /// [`experiment`] of the run's configuration.
    pub experiment: u64,
}

impl<'a> RunFiles<'a> {
    pub fn new(dir: &'a Path, cfg: &Config) -> Self {
        Self { dir, experiment: experiment(cfg) }
    }
    /// The files of a role about to write them: makes the checkpoints' directory.
    pub fn create(dir: &'a Path, cfg: &Config) -> Result<Self, CheckpointError> {
        let files = Self::new(dir, cfg);
        let ckpts = dir.join("checkpoints");
        std::fs::create_dir_all(&ckpts).map_err(|e| CheckpointError::io(&ckpts, "create", e))?;
        Ok(files)
    }
    /// Where `role` keeps its checkpoint.
    pub fn checkpoint(&self, role: Role) -> PathBuf {
        path(self.dir, role)
    }
    pub fn pairs_log(&self) -> PathBuf {
        pairs_log(self.dir)
    }
    /// `role`'s checkpoint of `kind`, if there is one.
    pub fn load<T: DeserializeOwned>(&self, role: Role, kind: &str) -> Result<Option<T>, CheckpointError> {
        load(&self.checkpoint(role), kind, self.experiment)
    }
    pub fn save<T: Serialize>(&self, role: Role, kind: &str, value: &T) -> Result<(), CheckpointError> {
        save(&self.checkpoint(role), kind, self.experiment, value)
    }
    pub fn read_pairs(&self) -> Result<Vec<StoredPair>, CheckpointError> {
        read_pairs(&self.pairs_log(), self.experiment)
    }
    pub fn append_pair(&self, pair: &StoredPair) -> Result<(), CheckpointError> {
        append_pair(&self.pairs_log(), self.experiment, pair)
    }
    /// See [`truncate_pairs`].
    pub fn truncate_pairs(&self, through: u64) -> Result<u64, CheckpointError> {
        truncate_pairs(&self.pairs_log(), self.experiment, through)
    }
}

/// What is wrong with a checkpoint or the pair log, and which file it is.
#[derive(Debug)]
pub enum CheckpointError {
    /// The operating system refused: what was being done (`create`, `write`, …) and its error.
    Io { path: PathBuf, action: String, source: std::io::Error },
    /// A state that bincode cannot encode.
    Encode { path: PathBuf, source: bincode::error::EncodeError },
    /// Not a checkpoint of this kind, or damaged: truncated, corrupt, foreign.
    Damaged { path: PathBuf, problem: String },
    /// Written in another format, by another build of mdb.
    Format { path: PathBuf, found: u8 },
    /// Written for another experiment: its fingerprint, and this run's.
    OtherExperiment { path: PathBuf, found: u64, expected: u64 },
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
            | Self::Format { path, .. }
            | Self::OtherExperiment { path, .. }
            | Self::OtherBuild { path, .. }
            | Self::CorruptRecord { path, .. } => path,
        }
    }
    /// The file itself is wrong (damaged, foreign, of another build or experiment): no
    /// restart can read it. An I/O error may pass (a full disk is freed).
    pub fn is_permanent(&self) -> bool {
        !matches!(self, Self::Io { .. } | Self::Encode { .. })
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
        let file = if self.path().extension().is_some_and(|e| e == "log") { "pair log" } else { "checkpoint" };
        write!(f, "{file} {}: ", self.path().display())?;
        match self {
            Self::Io { action, source, .. } => write!(f, "cannot {action}: {source}"),
            Self::Encode { source, .. } => write!(f, "cannot encode: {source}"),
            Self::Damaged { problem, .. } => f.write_str(problem),
            Self::Format { found, .. } => write!(
                f,
                "written in format {found} by another build of mdb; this build ({}) reads format {FORMAT}: \
                 resume the run with the build that wrote it",
                env!("CARGO_PKG_VERSION")
            ),
            Self::OtherExperiment { found, expected, .. } => write!(
                f,
                "belongs to another experiment (configuration fingerprint {found:016x}; this run's is \
                 {expected:016x}): a run directory's files are read with the config.toml it was started with"
            ),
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
            Self::Damaged { .. } | Self::Format { .. } | Self::OtherExperiment { .. } => None,
        }
    }
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf29ce484222325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x100000001b3))
}

/// The format a file's first 8 bytes declare, if they start with `magic`: an ASCII digit.
fn format_of(head: &[u8], magic: &[u8; 7]) -> Option<u8> {
    (head.len() >= 8 && &head[..7] == magic).then(|| head[7].wrapping_sub(b'0'))
}

/// Writes `value` as a checkpoint of `kind` for `experiment` to `path`, atomically.
pub fn save<T: Serialize>(path: &Path, kind: &str, experiment: u64, value: &T) -> Result<(), CheckpointError> {
    let payload = bincode::serde::encode_to_vec(value, bincode::config::standard())
        .map_err(|source| CheckpointError::Encode { path: path.to_path_buf(), source })?;
    let mut bytes = Vec::with_capacity(payload.len() + 64);
    bytes.extend_from_slice(CHECKPOINT_MAGIC);
    bytes.push(b'0' + FORMAT);
    bytes.extend_from_slice(&experiment.to_le_bytes());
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

/// Reads a checkpoint of `kind` for `experiment`; `Ok(None)` when there is none.
pub fn load<T: DeserializeOwned>(path: &Path, kind: &str, experiment: u64) -> Result<Option<T>, CheckpointError> {
    let fail = |problem: String| CheckpointError::damaged(path, problem);
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(CheckpointError::io(path, "read", e)),
    };
    match format_of(&bytes, CHECKPOINT_MAGIC) {
        None => return Err(fail("is not an mdb checkpoint (wrong magic)".into())),
        Some(FORMAT) => {}
        Some(found) => return Err(CheckpointError::Format { path: path.to_path_buf(), found }),
    }
    let mut rest = &bytes[8..];
    let mut take = |n: usize, what: &str| -> Result<&[u8], CheckpointError> {
        if rest.len() < n {
            return Err(fail(format!("truncated in the {what} ({} bytes in all)", bytes.len())));
        }
        let (head, tail) = rest.split_at(n);
        rest = tail;
        Ok(head)
    };
    let u64_at = |b: &[u8]| b.try_into().map(u64::from_le_bytes).map_err(|_| fail("bad header".into()));
    let found = u64_at(take(8, "header")?)?;
    if found != experiment {
        return Err(CheckpointError::OtherExperiment { path: path.to_path_buf(), found, expected: experiment });
    }
    let klen = u32::from_le_bytes(take(4, "header")?.try_into().map_err(|_| fail("bad header".into()))?) as usize;
    let found = take(klen.min(256), "header")?.to_vec();
    if found != kind.as_bytes() {
        return Err(fail(format!("holds a `{}` checkpoint, expected `{kind}`", String::from_utf8_lossy(&found))));
    }
    let len = u64_at(take(8, "header")?)? as usize;
    let sum = u64_at(take(8, "header")?)?;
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
/// catch up with what it missed. A header (`MDBPAIR`, the format digit, the experiment as u64
/// LE), then one record per pair: length (u32 LE), then the pair as bincode.
pub fn pairs_log(run_dir: &Path) -> PathBuf {
    run_dir.join("pairs.log")
}

fn log_header(experiment: u64) -> Vec<u8> {
    let mut h = LOG_MAGIC.to_vec();
    h.push(b'0' + FORMAT);
    h.extend_from_slice(&experiment.to_le_bytes());
    h
}

/// Appends one pair to the log of `experiment` (starting the log with its header) and syncs
/// it to disk.
pub fn append_pair(log: &Path, experiment: u64, pair: &StoredPair) -> Result<(), CheckpointError> {
    let bytes = bincode::serde::encode_to_vec(pair, bincode::config::standard())
        .map_err(|source| CheckpointError::Encode { path: log.to_path_buf(), source })?;
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .map_err(|e| CheckpointError::io(log, "open", e))?;
    let len = f.metadata().map_err(|e| CheckpointError::io(log, "stat", e))?.len();
    let mut rec = if len == 0 { log_header(experiment) } else { Vec::new() };
    rec.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
    rec.extend_from_slice(&bytes);
    f.write_all(&rec).and_then(|_| f.sync_data()).map_err(|e| CheckpointError::io(log, "append", e))
}

/// The log's records in order: each one's end (bytes from the start of the records) and its
/// pair, decoded within [`RECORD_LIMIT`]; a torn last record (a kill mid-append) ends the walk.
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

/// The records of the log of `experiment` (after its header); none when there is no log
/// yet, or only a torn header (the first append was cut: no pair of it was on disk).
fn read_log(log: &Path, experiment: u64) -> Result<Vec<u8>, CheckpointError> {
    let bytes = match std::fs::read(log) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(CheckpointError::io(log, "read", e)),
    };
    if bytes.len() < LOG_HEADER && log_header(experiment).starts_with(&bytes) {
        return Ok(Vec::new());
    }
    match format_of(&bytes, LOG_MAGIC) {
        None => {
            return Err(CheckpointError::damaged(
                log,
                "is not an mdb pair log of this build (no `MDBPAIR` header: a log of format 1 has none)",
            ))
        }
        Some(FORMAT) => {}
        Some(found) => return Err(CheckpointError::Format { path: log.to_path_buf(), found }),
    }
    let found = bytes.get(8..LOG_HEADER).and_then(|b| b.try_into().ok()).map(u64::from_le_bytes);
    match found {
        Some(found) if found == experiment => {
            let mut records = bytes;
            records.drain(..LOG_HEADER);
            Ok(records)
        }
        Some(found) => Err(CheckpointError::OtherExperiment { path: log.to_path_buf(), found, expected: experiment }),
        None => Err(CheckpointError::damaged(log, "truncated in the header")),
    }
}

/// Every pair in the log of `experiment`, in order; a torn last record (a kill mid-append)
/// is ignored.
pub fn read_pairs(log: &Path, experiment: u64) -> Result<Vec<StoredPair>, CheckpointError> {
    let bytes = read_log(log, experiment)?;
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
pub fn truncate_pairs(log: &Path, experiment: u64, through: u64) -> Result<u64, CheckpointError> {
    let bytes = read_log(log, experiment)?;
    let keep = records(&bytes)
        .take_while(|(_, pair)| pair.as_ref().is_ok_and(|p| p.iteration <= through))
        .last()
        .map_or(0, |(end, _)| end);
    let total = std::fs::metadata(log).map_or(0, |m| m.len());
    // The header stays (a log with no whole record is cut to nothing: the next append
    // writes the header again).
    let keep = if keep == 0 { 0 } else { (LOG_HEADER + keep) as u64 };
    let cut = total.saturating_sub(keep);
    if cut > 0 {
        let f = std::fs::OpenOptions::new().write(true).open(log).map_err(|e| CheckpointError::io(log, "open", e))?;
        f.set_len(keep).and_then(|_| f.sync_data()).map_err(|e| CheckpointError::io(log, "truncate", e))?;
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
        assert!(load::<Vec<f32>>(&p, "pop", 7).unwrap().is_none());
        save(&p, "pop", 7, &vec![1.0f32, 2.0, 3.0]).unwrap();
        assert_eq!(load::<Vec<f32>>(&p, "pop", 7).unwrap(), Some(vec![1.0, 2.0, 3.0]));
        assert!(load::<Vec<f32>>(&p, "stm", 7).unwrap_err().to_string().contains("expected `stm`"));
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 3]).unwrap();
        assert!(load::<Vec<f32>>(&p, "pop", 7).unwrap_err().to_string().contains("truncated"));
        let mut flipped = bytes.clone();
        *flipped.last_mut().unwrap() ^= 0xff;
        std::fs::write(&p, &flipped).unwrap();
        assert!(load::<Vec<f32>>(&p, "pop", 7).unwrap_err().to_string().contains("checksum"));
        std::fs::write(&p, b"hello world, not a checkpoint").unwrap();
        assert!(load::<Vec<f32>>(&p, "pop", 7).unwrap_err().to_string().contains("magic"));
        // A sound file of a state with other fields (another build): said so.
        save(&p, "pop", 7, &(Some(7u8), vec![0u64; 3])).unwrap();
        let e = load::<(Option<u8>, Vec<u64>, String)>(&p, "pop", 7).unwrap_err().to_string();
        assert!(e.contains("cannot decode") && e.contains("another build"), "{e}");
        // Another experiment's checkpoint, and another format's: refused, naming both.
        save(&p, "pop", 7, &vec![1.0f32]).unwrap();
        let e = load::<Vec<f32>>(&p, "pop", 8).unwrap_err();
        assert!(e.is_permanent() && e.to_string().contains("another experiment"), "{e}");
        assert!(e.to_string().contains(&format!("{:016x}", 7)) && e.to_string().contains(&format!("{:016x}", 8)));
        let mut old = std::fs::read(&p).unwrap();
        old[7] = b'1';
        std::fs::write(&p, &old).unwrap();
        let e = load::<Vec<f32>>(&p, "pop", 7).unwrap_err().to_string();
        assert!(e.contains("format 1") && e.contains(&format!("reads format {FORMAT}")), "{e}");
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
            append_pair(&log, 5, &StoredPair::from(&p)).unwrap();
        }
        let mut bytes = std::fs::read(&log).unwrap();
        bytes.extend_from_slice(&[200, 0, 0, 0, 1, 2]);
        std::fs::write(&log, &bytes).unwrap();
        let pairs = read_pairs(&log, 5).unwrap();
        assert_eq!(pairs.iter().map(|p| p.iteration).collect::<Vec<_>>(), vec![1, 2, 3]);
        // Cut back to the checkpoint's iteration 2: the torn record and pair 3 go, and a pair
        // appended afterwards reads back in order.
        assert!(truncate_pairs(&log, 5, 2).unwrap() > 0);
        let p = mdb_wire::ActionPerceptionPair::new(3, &[1.0], &[0.25; 6], &[0.2], 0.2, false);
        append_pair(&log, 5, &StoredPair::from(&p)).unwrap();
        let pairs = read_pairs(&log, 5).unwrap();
        assert_eq!(pairs.iter().map(|p| p.iteration).collect::<Vec<_>>(), vec![1, 2, 3]);
        assert_eq!(pairs[2].genes, vec![0.25; 6]);
        assert_eq!(truncate_pairs(&log, 5, 3).unwrap(), 0, "nothing to cut");
        let e = read_pairs(&log, 6).unwrap_err();
        assert!(e.is_permanent() && e.to_string().contains("another experiment"), "{e}");
        // Cut back to before the first pair: nothing is left, and the log starts again.
        assert!(truncate_pairs(&log, 5, 0).unwrap() > 0);
        assert_eq!(std::fs::metadata(&log).unwrap().len(), 0);
        append_pair(&log, 6, &StoredPair::from(&p)).unwrap();
        assert_eq!(read_pairs(&log, 6).unwrap().len(), 1);
        // A log of format 1 (no header) is named as such.
        std::fs::write(&log, [4u8, 0, 0, 0, 1, 2, 3, 4]).unwrap();
        let e = read_pairs(&log, 6).unwrap_err().to_string();
        assert!(e.contains("format 1") && e.contains("pairs.log"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
