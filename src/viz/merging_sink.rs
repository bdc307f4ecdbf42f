//! The `.rrd` file sink: rerun's `FileSink` behind a merge of each entity's chunks.
//!
//! The recorder sends a chunk per entity every `RecorderParams::batch_ticks` (125 ms) so that a
//! live viewer keeps up. On disk each chunk costs about 1.3 kB of schema, which would make a
//! minute of walking 45 MB. This sink keeps each entity's chunks in memory and writes them merged
//! into one every [`MERGE_SPAN_S`] of the run, so the file comes out compact as it is written and
//! closing it costs the last span's write, not a rewrite of the file (rerun's `rrd optimize`
//! took about 1 s per 2.5 MB at the end of every run). At most [`MERGE_SPAN_S`] of the run is held
//! back: a process that is killed loses that much of its recording, a run that ends in any other
//! way loses nothing (the flush on closing writes it).

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::Duration;

use rerun::log::{Chunk, LogMsg};
use rerun::sink::{FileSink, LogSink, SinkFlushError};

/// The span of the run whose chunks are merged into one per entity, s of `sim_time`.
pub const MERGE_SPAN_S: f64 = 20.0;

/// What waits to be written.
#[derive(Default)]
struct Pending {
    /// Each entity's chunks since the last write, in arrival order, with their store.
    chunks: HashMap<String, (rerun::StoreId, Vec<Chunk>)>,
    /// The entities in the order they first came (so the file's order does not depend on the
    /// hash).
    order: Vec<String>,
    /// The newest `sim_time` seen and the one of the last write, ns.
    newest_ns: i64,
    written_ns: i64,
}

/// An `.rrd` file whose recording chunks are merged per entity before they are written.
pub struct MergingFileSink {
    file: FileSink,
    pending: Mutex<Pending>,
}

impl MergingFileSink {
    /// Wraps `file`.
    #[must_use]
    pub fn new(file: FileSink) -> Self {
        Self {
            file,
            pending: Mutex::new(Pending::default()),
        }
    }

    /// Writes every entity's chunks, merged (a chunk that cannot join the one before it, e.g.
    /// with other timelines, is written on its own).
    fn write_pending(&self, pending: &mut Pending) {
        for entity in std::mem::take(&mut pending.order) {
            let Some((store, chunks)) = pending.chunks.remove(&entity) else {
                continue;
            };
            for chunk in merged(chunks) {
                match chunk.to_arrow_msg() {
                    Ok(arrow) => self.file.send(LogMsg::ArrowMsg(store.clone(), arrow)),
                    Err(e) => rerun::external::re_log::warn_once!(
                        "capwalk: a merged chunk of {entity} could not be encoded: {e}"
                    ),
                }
            }
        }
        pending.written_ns = pending.newest_ns;
    }
}

/// `chunks` merged: balanced pairwise, each run of joinable neighbours into one chunk.
fn merged(mut chunks: Vec<Chunk>) -> Vec<Chunk> {
    loop {
        let mut out = Vec::with_capacity(chunks.len().div_ceil(2));
        let mut joined_any = false;
        let mut it = chunks.into_iter();
        while let Some(a) = it.next() {
            match it.next() {
                Some(b) if a.concatenable(&b) => match Chunk::concat_and_sort(&a, &b) {
                    Ok(c) => {
                        out.push(c);
                        joined_any = true;
                    }
                    Err(_) => out.extend([a, b]),
                },
                Some(b) => out.extend([a, b]),
                None => out.push(a),
            }
        }
        if !joined_any || out.len() == 1 {
            return out;
        }
        chunks = out;
    }
}

/// A chunk's newest `sim_time`, ns (`None` without it).
fn newest_sim_time_ns(chunk: &Chunk) -> Option<i64> {
    chunk
        .timelines()
        .get(&rerun::TimelineName::from("sim_time"))
        .map(|t| t.time_range().max().as_i64())
}

impl LogSink for MergingFileSink {
    fn send(&self, msg: LogMsg) {
        let LogMsg::ArrowMsg(store, arrow) = msg else {
            // Store info, the layout's activation: as they come.
            return self.file.send(msg);
        };
        if !store.is_recording() {
            return self.file.send(LogMsg::ArrowMsg(store, arrow));
        }
        let chunk = match Chunk::from_arrow_msg(&arrow) {
            Ok(chunk) if !chunk.is_static() => chunk,
            // Static data (the model, the legend), and anything this sink cannot read: as is.
            _ => return self.file.send(LogMsg::ArrowMsg(store, arrow)),
        };
        let Ok(mut pending) = self.pending.lock() else {
            return self.file.send(LogMsg::ArrowMsg(store, arrow));
        };
        if let Some(t) = newest_sim_time_ns(&chunk) {
            pending.newest_ns = pending.newest_ns.max(t);
        }
        let entity = chunk.entity_path().to_string();
        match pending.chunks.get_mut(&entity) {
            Some((_, chunks)) => chunks.push(chunk),
            None => {
                pending.order.push(entity.clone());
                pending.chunks.insert(entity, (store, vec![chunk]));
            }
        }
        let span_ns = (MERGE_SPAN_S * 1e9) as i64;
        if pending.newest_ns - pending.written_ns >= span_ns {
            self.write_pending(&mut pending);
        }
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        if let Ok(mut pending) = self.pending.lock() {
            self.write_pending(&mut pending);
        }
        LogSink::flush_blocking(&self.file, timeout)
    }

    fn defers_finalization_to_shutdown(&self) -> bool {
        true
    }
}

impl Drop for MergingFileSink {
    /// What is still held is written before the file sink closes (and writes its footer).
    fn drop(&mut self) {
        if let Ok(mut pending) = self.pending.lock() {
            self.write_pending(&mut pending);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 30 s of three plotted entities in 25-tick batches, and a static one: read back, every
    /// row is there, each entity in one chunk per span (not one per batch), the footer written.
    #[test]
    fn batches_are_written_merged_per_span_and_nothing_is_lost() {
        let path = std::env::temp_dir().join(format!("capwalk-merge-{}.rrd", std::process::id()));
        let file = FileSink::new(&path).unwrap();
        let rec = rerun::RecordingStreamBuilder::new("capwalk-merge-test")
            .set_sinks(vec![
                Box::new(MergingFileSink::new(file)) as Box<dyn LogSink>
            ])
            .unwrap();
        rec.log_static("legend", &rerun::TextDocument::new("static"))
            .unwrap();
        let dt = 0.005;
        let batches = 30.0 / dt / 25.0;
        for b in 0..batches as i64 {
            for name in ["plots/a", "plots/b", "plots/c"] {
                let ticks: Vec<i64> = (b * 25..(b + 1) * 25).collect();
                let index = [rerun::TimeColumn::new_duration_secs(
                    "sim_time",
                    ticks.iter().map(|&t| t as f64 * dt),
                )];
                let values = rerun::Scalars::new(ticks.iter().map(|&t| t as f64))
                    .columns_of_unit_batches()
                    .unwrap();
                rec.send_columns(name, index, values).unwrap();
            }
        }
        rec.flush_blocking().unwrap();
        drop(rec);
        let mut rows: HashMap<String, usize> = HashMap::new();
        let mut chunks: HashMap<String, usize> = HashMap::new();
        let status = crate::viz::readback::for_each_chunk(&path, |chunk| {
            let entity = crate::viz::readback::entity(chunk);
            *rows.entry(entity.clone()).or_default() += chunk.num_rows();
            *chunks.entry(entity).or_default() += 1;
        })
        .unwrap();
        std::fs::remove_file(&path).ok();
        assert!(status.closed && status.problems.is_empty(), "{status:?}");
        assert_eq!(rows.get("legend"), Some(&1));
        let spans = (30.0 / MERGE_SPAN_S).ceil() as usize;
        for name in ["plots/a", "plots/b", "plots/c"] {
            assert_eq!(rows[name], 6000, "{name}");
            // One chunk per span (a span's edge may split one more).
            assert!(chunks[name] <= spans + 1, "{name}: {} chunks", chunks[name]);
        }
    }
}
