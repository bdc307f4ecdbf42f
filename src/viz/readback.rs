//! Reading a capwalk recording back, as a viewer would: the chunks of its recording store, in
//! file order, with what each holds on `sim_time`. `capwalk inspect` and the tests read
//! recordings through this, so there is one decoder loop and one place that knows rerun's
//! read-back API (which changes between rerun versions).

use std::path::Path;

use rerun::log::{Chunk, LogMsg};

/// Why a file cannot be read at all.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("{path}: cannot open: {source}")]
    Open {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: not a readable Rerun recording: {message}")]
    Unreadable { path: String, message: String },
}

/// The first bytes of every `.rrd` file.
const RRD_MAGIC: &[u8] = b"RRF2";

/// How far a file could be read.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReadStatus {
    /// Problems on the way: a damaged chunk skipped, a damaged or cut end. What came before
    /// was read.
    pub problems: Vec<String>,
    /// Whether the file ends with the footer a closed recording has.
    pub closed: bool,
}

/// Calls `f` with every chunk of the recording (not the blueprint) in `path`, in file order.
///
/// # Errors
/// The file cannot be opened, or not even its first message decodes.
pub fn for_each_chunk(path: &Path, mut f: impl FnMut(&Chunk)) -> Result<ReadStatus, ReadError> {
    let mut problems = Vec::new();
    let mut status = for_each_message(path, |msg| {
        if let LogMsg::ArrowMsg(store, arrow) = msg
            && store.is_recording()
        {
            match Chunk::from_arrow_msg(&arrow) {
                Ok(chunk) => f(&chunk),
                Err(e) => problems.push(format!("a damaged chunk was skipped: {e}")),
            }
        }
    })?;
    problems.append(&mut status.problems);
    status.problems = problems;
    Ok(status)
}

/// Calls `f` with every message in `path` (both stores: the recording and its layout), in file
/// order: what `capwalk view` serves.
///
/// # Errors
/// The file cannot be opened, or not even its first message decodes.
pub fn for_each_message(path: &Path, mut f: impl FnMut(LogMsg)) -> Result<ReadStatus, ReadError> {
    use rerun::external::re_log_encoding::DecoderApp;
    let name = || path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| ReadError::Open {
        path: name(),
        source,
    })?;
    // An `.rrd` file starts with the magic bytes `RRF2`; anything else is not one (a file cut
    // inside them is a cut recording).
    let mut head = Vec::with_capacity(RRD_MAGIC.len());
    std::io::Read::read_to_end(
        &mut std::io::Read::take(&file, RRD_MAGIC.len() as u64),
        &mut head,
    )
    .map_err(|source| ReadError::Open {
        path: name(),
        source,
    })?;
    if !RRD_MAGIC.starts_with(&head) {
        return Err(ReadError::Unreadable {
            path: name(),
            message: "it does not start as an .rrd file does".into(),
        });
    }
    let file = std::fs::File::open(path).map_err(|source| ReadError::Open {
        path: name(),
        source,
    })?;
    let mut status = ReadStatus::default();
    if head.len() < RRD_MAGIC.len() {
        status
            .problems
            .push(format!("the file ends after {} bytes", head.len()));
        return Ok(status);
    }
    let mut messages = 0usize;
    let mut decoder = DecoderApp::decode_lazy(std::io::BufReader::new(file));
    for msg in decoder.by_ref() {
        match msg {
            Ok(msg) => {
                f(msg);
                messages += 1;
            }
            Err(e) if messages == 0 => {
                return Err(ReadError::Unreadable {
                    path: name(),
                    message: e.to_string(),
                });
            }
            Err(e) => {
                status.problems.push(format!(
                    "the file is damaged or cut short after {messages} messages ({e})"
                ));
                break;
            }
        }
    }
    status.closed = decoder.rrd_manifests().is_ok_and(|m| !m.is_empty());
    Ok(status)
}

/// The chunk's entity path without the leading `/` (as [`super::paths`] writes them).
#[must_use]
pub fn entity(chunk: &Chunk) -> String {
    chunk
        .entity_path()
        .to_string()
        .trim_start_matches('/')
        .to_owned()
}

/// The chunk's rows on `sim_time`, ns (empty for static chunks and chunks without it).
#[must_use]
pub fn sim_times_ns(chunk: &Chunk) -> Vec<i64> {
    if chunk.is_static() {
        return Vec::new();
    }
    chunk
        .iter_indices(&rerun::TimelineName::from("sim_time"))
        .map(|(t, _)| t.as_i64())
        .collect()
}

/// The rows of a `Scalars` chunk: (`sim_time` ns, first scalar).
#[must_use]
pub fn scalar_rows(chunk: &Chunk) -> Vec<(i64, f64)> {
    let id = rerun::Scalars::descriptor_scalars().component;
    sim_times_ns(chunk)
        .into_iter()
        .zip(chunk.iter_slices::<f64>(id))
        .filter_map(|(t, v)| v.first().map(|x| (t, *x)))
        .collect()
}

/// The rows of a `TextLog` chunk: (`sim_time` ns, text).
#[must_use]
pub fn text_rows(chunk: &Chunk) -> Vec<(i64, String)> {
    let id = rerun::TextLog::descriptor_text().component;
    sim_times_ns(chunk)
        .into_iter()
        .zip(chunk.iter_slices::<String>(id))
        .filter_map(|(t, v)| v.first().map(|x| (t, x.to_string())))
        .collect()
}

/// The rows of the `events` log: (`sim_time` ns, text, the typed record beside it; `None` in
/// recordings made before records were logged, or one that does not parse).
#[must_use]
pub fn event_rows(chunk: &Chunk) -> Vec<(i64, String, Option<super::records::EventRecord>)> {
    let text = rerun::TextLog::descriptor_text().component;
    let record = rerun::ComponentIdentifier::from(super::records::RECORD_COMPONENT);
    let records: Vec<Option<super::records::EventRecord>> = chunk
        .iter_slices::<String>(record)
        .map(|v| {
            v.first()
                .and_then(|j| serde_json::from_str(j.as_str()).ok())
        })
        .collect();
    sim_times_ns(chunk)
        .into_iter()
        .zip(chunk.iter_slices::<String>(text))
        .enumerate()
        .filter_map(|(i, (t, v))| {
            v.first()
                .map(|x| (t, x.to_string(), records.get(i).cloned().flatten()))
        })
        .collect()
}
