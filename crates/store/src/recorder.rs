//! Crash-safe recording. The producer (a session's control loop) only validates a sample and
//! sends it down a channel; a writer thread with its own connection commits what it has
//! whenever the oldest uncommitted sample is [`FLUSH_INTERVAL`] old. So a sample is on disk
//! at most ~50 ms (plus one commit) after `push`, whatever the producer's rate, and the
//! control loop never waits for SQLite.

use std::path::Path;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rusqlite::{Connection, params};

use crate::{
    Result, Store, StoreError, StreamSample, TrackSample, TrackShape, check_finite, connect,
    invalid, values_to_json, write_tx,
};

/// The longest a pushed sample waits before its transaction commits.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(50);

/// A commit also happens when this many samples are waiting (bounds one transaction).
const MAX_BATCH: usize = 5_000;

mod private {
    use super::*;

    /// How one kind of sample is checked and stored (sealed: only tracks and streams).
    pub trait SampleImpl: Send + Sized + 'static {
        type Shape: Default + Send;
        const WHAT: &'static str;
        const INSERT_SQL: &'static str;
        const COMPLETE_SQL: &'static str;
        fn checked(self, shape: &mut Self::Shape, seq: u64) -> Result<Self>;
        fn insert(
            &self,
            stmt: &mut rusqlite::CachedStatement<'_>,
            owner: i64,
            seq: i64,
        ) -> rusqlite::Result<()>;
    }
}

/// A sample a [`Recorder`] can record: [`TrackSample`] or [`StreamSample`].
pub trait Sample: private::SampleImpl {}
impl Sample for TrackSample {}
impl Sample for StreamSample {}

impl private::SampleImpl for TrackSample {
    type Shape = TrackShape;
    const WHAT: &'static str = "track";
    const INSERT_SQL: &'static str = Store::INSERT_TRACK_SAMPLE_SQL;
    const COMPLETE_SQL: &'static str = "UPDATE tracks SET complete = 1 WHERE id = ?1";
    fn checked(self, shape: &mut TrackShape, seq: u64) -> Result<Self> {
        TrackSample::checked(self, shape, &format!("sample {seq}"))
    }
    fn insert(
        &self,
        stmt: &mut rusqlite::CachedStatement<'_>,
        owner: i64,
        seq: i64,
    ) -> rusqlite::Result<()> {
        Store::insert_track_sample(stmt, owner, seq, self)
    }
}

impl private::SampleImpl for StreamSample {
    /// The stream's dimension, fixed by its first sample.
    type Shape = Option<usize>;
    const WHAT: &'static str = "stream";
    const INSERT_SQL: &'static str =
        "INSERT INTO stream_samples (stream_id, seq, t_s, values_json) VALUES (?1, ?2, ?3, ?4)";
    const COMPLETE_SQL: &'static str = "UPDATE streams SET complete = 1 WHERE id = ?1";
    fn checked(self, dim: &mut Option<usize>, seq: u64) -> Result<Self> {
        check_finite(self.t_s, &format!("sample {seq} t_s"))?;
        for (i, v) in self.values.iter().enumerate() {
            check_finite(*v, &format!("sample {seq} values[{i}]"))?;
        }
        if self.values.is_empty() {
            return Err(invalid(format!("sample {seq} values"), "empty"));
        }
        let want = *dim.get_or_insert(self.values.len());
        if want != self.values.len() {
            return Err(invalid(
                format!("sample {seq} values"),
                format!("{} values, but the stream has {want}", self.values.len()),
            ));
        }
        Ok(self)
    }
    fn insert(
        &self,
        stmt: &mut rusqlite::CachedStatement<'_>,
        owner: i64,
        seq: i64,
    ) -> rusqlite::Result<()> {
        stmt.execute(params![owner, seq, self.t_s, values_to_json(&self.values)])?;
        Ok(())
    }
}

/// Records one track or stream. Drop or [`finish`](Recorder::finish) commits what is left
/// and marks the track complete; a process that dies leaves the committed prefix and
/// `complete = 0`.
pub struct Recorder<S: Sample> {
    id: i64,
    tx: Option<mpsc::Sender<S>>,
    writer: Option<JoinHandle<Result<u64>>>,
    shape: S::Shape,
    pushed: u64,
}

pub type TrackRecorder = Recorder<TrackSample>;
pub type StreamRecorder = Recorder<StreamSample>;

impl<S: Sample> Recorder<S> {
    pub(crate) fn start(db_path: &Path, id: i64) -> Result<Self> {
        let conn = connect(db_path)?;
        let (tx, rx) = mpsc::channel();
        let writer = std::thread::Builder::new()
            .name(format!("mantis-store-{}-{id}", S::WHAT))
            .spawn(move || write_loop::<S>(conn, id, rx))
            .map_err(|e| StoreError::RecorderStopped {
                what: S::WHAT,
                id,
                message: format!("cannot start the writer thread: {e}"),
            })?;
        Ok(Recorder {
            id,
            tx: Some(tx),
            writer: Some(writer),
            shape: S::Shape::default(),
            pushed: 0,
        })
    }

    /// The id of the track or stream being recorded.
    pub fn id(&self) -> i64 {
        self.id
    }

    /// Samples accepted so far.
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Validates and queues one sample; never blocks on the database. A sample that does not
    /// fit the recording (non-finite, other shape) is refused and the recording goes on; an
    /// error of the writer is returned here once it has stopped.
    pub fn push(&mut self, sample: S) -> Result<()> {
        let sample = sample.checked(&mut self.shape, self.pushed)?;
        let Some(tx) = &self.tx else {
            return Err(self.stopped("already finished"));
        };
        if tx.send(sample).is_err() {
            self.tx = None;
            return Err(match self.join() {
                Err(e) => e,
                Ok(_) => self.stopped("writer ended early"),
            });
        }
        self.pushed += 1;
        Ok(())
    }

    /// Commits the rest, marks the recording complete and returns how many samples it holds.
    pub fn finish(mut self) -> Result<u64> {
        self.tx = None;
        self.join()
    }

    fn stopped(&self, message: &str) -> StoreError {
        StoreError::RecorderStopped {
            what: S::WHAT,
            id: self.id,
            message: message.into(),
        }
    }

    fn join(&mut self) -> Result<u64> {
        match self.writer.take() {
            None => Err(self.stopped("already finished")),
            Some(h) => h
                .join()
                .unwrap_or_else(|_| Err(self.stopped("writer thread panicked"))),
        }
    }
}

impl<S: Sample> Drop for Recorder<S> {
    fn drop(&mut self) {
        self.tx = None;
        // Nobody is left to hear about a late write error.
        let _ = self.join();
    }
}

fn flush<S: Sample>(
    conn: &Connection,
    id: i64,
    buf: &mut Vec<S>,
    next_seq: &mut i64,
) -> Result<()> {
    if buf.is_empty() {
        return Ok(());
    }
    let tx = write_tx(conn)?;
    {
        let mut stmt = tx.prepare_cached(S::INSERT_SQL)?;
        for (i, s) in buf.iter().enumerate() {
            s.insert(&mut stmt, id, *next_seq + i as i64)?;
        }
    }
    tx.commit()?;
    *next_seq += buf.len() as i64;
    buf.clear();
    Ok(())
}

fn write_loop<S: Sample>(conn: Connection, id: i64, rx: mpsc::Receiver<S>) -> Result<u64> {
    let mut buf: Vec<S> = Vec::new();
    let mut next_seq = 0i64;
    let mut oldest: Option<Instant> = None;
    loop {
        let received = match oldest {
            None => rx.recv().map_err(|_| RecvTimeoutError::Disconnected),
            Some(t0) => {
                let wait = (t0 + FLUSH_INTERVAL).saturating_duration_since(Instant::now());
                if wait.is_zero() {
                    Err(RecvTimeoutError::Timeout)
                } else {
                    rx.recv_timeout(wait)
                }
            }
        };
        match received {
            Ok(s) => {
                if buf.is_empty() {
                    oldest = Some(Instant::now());
                }
                buf.push(s);
                if buf.len() >= MAX_BATCH {
                    flush(&conn, id, &mut buf, &mut next_seq)?;
                    oldest = None;
                }
            }
            Err(RecvTimeoutError::Timeout) => {
                flush(&conn, id, &mut buf, &mut next_seq)?;
                oldest = None;
            }
            Err(RecvTimeoutError::Disconnected) => {
                flush(&conn, id, &mut buf, &mut next_seq)?;
                conn.execute(S::COMPLETE_SQL, [id])?;
                return Ok(next_seq as u64);
            }
        }
    }
}
