//! Per-tick values buffered as columns and sent to Rerun every few ticks with `send_columns`:
//! one call per entity per batch instead of one `log` per entity per tick, made on a thread of
//! its own. That keeps the logging work on the control loop's thread to a few µs per tick
//! (docs/benchmarks.md) at the cost of the live viewer being one batch (default 25 ticks, 125 ms) behind.

use rerun::{RecordingStream, TimeColumn};

use super::{VizError, log_err};

/// What a column holds.
enum Values {
    Scalar(Vec<f64>),
    Point3(Vec<[f32; 3]>),
    Point2(Vec<[f32; 2]>),
    /// Translation and quaternion (x, y, z, w).
    Transform(Vec<[f32; 3]>, Vec<[f32; 4]>),
}

struct Column {
    path: String,
    times: Vec<f64>,
    ticks: Vec<i64>,
    /// Wall time of each row, s since the Unix epoch (only while [`Columns::set_wall_time`]
    /// gives one).
    walls: Vec<f64>,
    values: Values,
}

/// Index of a column in [`Columns`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ColumnId(usize);

/// The buffered columns of a recording.
#[derive(Default)]
pub struct Columns {
    columns: Vec<Column>,
    /// The wall time stamped on the rows added now, s since the Unix epoch.
    wall_s: Option<f64>,
}

/// The wall-time timeline of robot runs (a timestamp, s since the Unix epoch).
pub const WALL_TIME: &str = "wall_time";

/// The kind of a new column.
#[derive(Debug, Clone, Copy)]
pub enum Kind {
    Scalar,
    Point3,
    Point2,
    Transform,
}

impl Columns {
    /// Adds a column for `path`.
    pub fn add(&mut self, path: &str, kind: Kind) -> ColumnId {
        let values = match kind {
            Kind::Scalar => Values::Scalar(Vec::new()),
            Kind::Point3 => Values::Point3(Vec::new()),
            Kind::Point2 => Values::Point2(Vec::new()),
            Kind::Transform => Values::Transform(Vec::new(), Vec::new()),
        };
        self.columns.push(Column {
            path: path.to_owned(),
            times: Vec::new(),
            ticks: Vec::new(),
            walls: Vec::new(),
            values,
        });
        ColumnId(self.columns.len() - 1)
    }

    /// From now on, rows are stamped with this wall time too (s since the Unix epoch) and sent
    /// on the [`WALL_TIME`] timeline.
    pub fn set_wall_time(&mut self, wall_s: f64) {
        self.wall_s = Some(wall_s);
    }

    fn stamp(&mut self, id: ColumnId, t_s: f64, tick: i64) -> &mut Values {
        let c = &mut self.columns[id.0];
        c.times.push(t_s);
        c.ticks.push(tick);
        if let Some(w) = self.wall_s {
            c.walls.push(w);
        }
        &mut c.values
    }

    /// A scalar at (t, tick). A value of the wrong kind for the column is dropped.
    pub fn scalar(&mut self, id: ColumnId, t_s: f64, tick: i64, v: f64) {
        match self.stamp(id, t_s, tick) {
            Values::Scalar(vs) => vs.push(v),
            _ => self.unstamp(id),
        }
    }

    /// A 3D point.
    pub fn point3(&mut self, id: ColumnId, t_s: f64, tick: i64, p: [f64; 3]) {
        match self.stamp(id, t_s, tick) {
            Values::Point3(vs) => vs.push(p.map(|x| x as f32)),
            _ => self.unstamp(id),
        }
    }

    /// A 2D point.
    pub fn point2(&mut self, id: ColumnId, t_s: f64, tick: i64, p: [f64; 2]) {
        match self.stamp(id, t_s, tick) {
            Values::Point2(vs) => vs.push(p.map(|x| x as f32)),
            _ => self.unstamp(id),
        }
    }

    /// A pose: translation (m) and unit quaternion (x, y, z, w).
    pub fn transform(&mut self, id: ColumnId, t_s: f64, tick: i64, p: [f64; 3], q: [f64; 4]) {
        match self.stamp(id, t_s, tick) {
            Values::Transform(ts, qs) => {
                ts.push(p.map(|x| x as f32));
                qs.push(q.map(|x| x as f32));
            }
            _ => self.unstamp(id),
        }
    }

    fn unstamp(&mut self, id: ColumnId) {
        let c = &mut self.columns[id.0];
        c.times.pop();
        c.ticks.pop();
        if self.wall_s.is_some() {
            c.walls.pop();
        }
    }

    /// The filled columns; `self` carries on with `spare` (a batch [`Columns::send`] emptied:
    /// the same columns, their capacity kept), or with a new empty set if there is none (the
    /// first batches, before one has come back).
    pub fn take(&mut self, spare: Option<Columns>) -> Columns {
        let wall_s = self.wall_s;
        let Some(mut spare) = spare.filter(|s| s.columns.len() == self.columns.len()) else {
            return self.take_fresh();
        };
        spare.wall_s = wall_s;
        std::mem::replace(self, spare)
    }

    fn take_fresh(&mut self) -> Columns {
        let empty = self
            .columns
            .iter()
            .map(|c| Column {
                path: c.path.clone(),
                times: Vec::new(),
                ticks: Vec::new(),
                walls: Vec::new(),
                values: match &c.values {
                    Values::Scalar(_) => Values::Scalar(Vec::new()),
                    Values::Point3(_) => Values::Point3(Vec::new()),
                    Values::Point2(_) => Values::Point2(Vec::new()),
                    Values::Transform(..) => Values::Transform(Vec::new(), Vec::new()),
                },
            })
            .collect();
        Columns {
            columns: std::mem::replace(&mut self.columns, empty),
            wall_s: self.wall_s,
        }
    }

    /// Sends every non-empty column and empties them (capacity stays, for [`Columns::take`]).
    pub fn send(&mut self, rec: &RecordingStream) -> Result<(), VizError> {
        for c in &mut self.columns {
            if c.times.is_empty() {
                continue;
            }
            let mut index = vec![
                TimeColumn::new_duration_secs("sim_time", c.times.iter().copied()),
                TimeColumn::new_sequence("tick", c.ticks.iter().copied()),
            ];
            if c.walls.len() == c.times.len() {
                index.push(TimeColumn::new_timestamp_secs_since_epoch(
                    WALL_TIME,
                    c.walls.iter().copied(),
                ));
            }
            let sent = match &mut c.values {
                Values::Scalar(v) => {
                    let cols = rerun::Scalars::new(v.drain(..)).columns_of_unit_batches();
                    rec.send_columns(c.path.as_str(), index, cols.map_err(log_err)?)
                }
                Values::Point3(v) => {
                    let cols = rerun::Points3D::update_fields()
                        .with_positions(v.drain(..))
                        .columns_of_unit_batches();
                    rec.send_columns(c.path.as_str(), index, cols.map_err(log_err)?)
                }
                Values::Point2(v) => {
                    let cols = rerun::Points2D::update_fields()
                        .with_positions(v.drain(..))
                        .columns_of_unit_batches();
                    rec.send_columns(c.path.as_str(), index, cols.map_err(log_err)?)
                }
                Values::Transform(ts, qs) => {
                    let cols = rerun::Transform3D::update_fields()
                        .with_many_translation(ts.drain(..))
                        .with_many_quaternion(qs.drain(..).map(rerun::Quaternion::from_xyzw))
                        .columns_of_unit_batches();
                    rec.send_columns(c.path.as_str(), index, cols.map_err(log_err)?)
                }
            };
            sent.map_err(log_err)?;
            c.times.clear();
            c.ticks.clear();
            c.walls.clear();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_sent_and_handed_back_is_refilled_without_new_buffers() {
        let (rec, _storage) = rerun::RecordingStreamBuilder::new("capwalk-columns-test")
            .memory()
            .unwrap();
        let mut c = Columns::default();
        let id = c.add("plots/x", Kind::Scalar);
        for i in 0..25 {
            c.scalar(id, f64::from(i) * 0.005, i64::from(i), 1.0);
        }
        let mut batch = c.take(None);
        assert_eq!(batch.columns[0].times.len(), 25);
        assert!(c.columns[0].times.is_empty());
        batch.send(&rec).unwrap();
        assert!(batch.columns[0].times.is_empty());
        let capacity = batch.columns[0].times.capacity();
        assert!(capacity >= 25);
        for i in 25..50 {
            c.scalar(id, f64::from(i) * 0.005, i64::from(i), 2.0);
        }
        let second = c.take(Some(batch));
        assert_eq!(second.columns[0].times.len(), 25);
        assert_eq!(second.columns[0].times[0], 25.0 * 0.005);
        // The set now being filled is the one handed back, with its capacity.
        assert!(c.columns[0].times.is_empty());
        assert_eq!(c.columns[0].times.capacity(), capacity);
        assert_eq!(c.columns[0].path, "plots/x");
    }
}
