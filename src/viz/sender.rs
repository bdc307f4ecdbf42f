//! The thread that sends a recording's columns.

use rerun::RecordingStream;

use super::VizError;
use super::columns::Columns;

/// The thread that turns filled [`Columns`] into `send_columns` calls, so that this work is
/// not the control loop's. It hands each emptied batch back, so the loop's buffers are reused
/// rather than allocated anew every batch.
pub(super) struct ColumnSender {
    tx: std::sync::mpsc::Sender<Columns>,
    back: std::sync::mpsc::Receiver<Columns>,
    handle: std::thread::JoinHandle<Result<(), VizError>>,
}

impl ColumnSender {
    pub(super) fn spawn(rec: RecordingStream) -> std::io::Result<Self> {
        let (tx, rx) = std::sync::mpsc::channel::<Columns>();
        let (back_tx, back) = std::sync::mpsc::channel::<Columns>();
        let handle = std::thread::Builder::new()
            .name("capwalk-rerun".into())
            .spawn(move || {
                for mut batch in rx {
                    batch.send(&rec)?;
                    // The loop may have stopped taking them back (finishing): nothing to do.
                    let _ = back_tx.send(batch);
                }
                Ok(())
            })?;
        Ok(Self { tx, back, handle })
    }

    /// An emptied batch to fill next, if one has come back.
    pub(super) fn spare(&self) -> Option<Columns> {
        self.back.try_recv().ok()
    }

    /// Hands a batch over (an error if the thread has stopped on a failure).
    pub(super) fn send(&self, batch: Columns) -> Result<(), VizError> {
        self.tx
            .send(batch)
            .map_err(|_| VizError::Log("the logging thread stopped".into()))
    }

    /// Waits until everything handed over is sent.
    pub(super) fn join(self) -> Result<(), VizError> {
        drop(self.tx);
        self.handle
            .join()
            .map_err(|_| VizError::Log("the logging thread panicked".into()))?
    }
}
