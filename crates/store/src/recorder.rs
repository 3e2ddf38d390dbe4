//! Crash-safe recording, one writer per session. A [`SessionRecorder`] owns one thread and
//! one SQLite connection; every track and stream of the session is recorded through a
//! [`Recorder`] handle that only validates a sample and sends it down the session's channel.
//! The writer commits what it has, for all the session's recordings in one transaction,
//! whenever the oldest uncommitted sample is [`FLUSH_INTERVAL`] old. So a sample is on disk
//! at most ~50 ms (plus one commit) after `push`, whatever the producers' rates, and the
//! control loop never waits for SQLite: even the rows of new tracks and streams are created
//! by the writer.
//!
//! Each recording fails alone: a sample the database refuses (its track deleted under it)
//! stops that recording, whose next `push` returns the error, and the session's others go on.

use std::path::Path;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, SyncSender};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use rusqlite::Connection;

use crate::connection::{Store, connect, write_tx};
use crate::error::{Result, StoreError, invalid};
use crate::owner::Owner;
use crate::streams::{
    COMPLETE_STREAM_SQL, INSERT_STREAM_SAMPLE_SQL, StreamSample, check_stream_name, insert_stream,
    insert_stream_sample,
};
use crate::tracks::{
    COMPLETE_TRACK_SQL, INSERT_TRACK_SAMPLE_SQL, TrackSample, TrackShape, check_track_name,
    insert_track, insert_track_sample,
};

/// The longest a pushed sample waits before its transaction commits.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(50);

/// A commit also happens when this many samples are waiting (bounds one transaction).
const MAX_BATCH: usize = 5_000;

mod private {
    use crate::error::Result;

    /// What a recording holds.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum Kind {
        Track,
        Stream,
    }

    /// One sample on its way to the writer.
    pub enum Pending {
        Track(crate::tracks::TrackSample),
        Stream(crate::streams::StreamSample),
    }

    /// How one kind of sample is checked and sent (sealed: only tracks and streams).
    pub trait SampleImpl: Send + Sized + 'static {
        type Shape: Default + Send;
        const KIND: Kind;
        fn checked(self, shape: &mut Self::Shape, seq: u64) -> Result<Self>;
        fn pending(self) -> Pending;
    }
}

use private::{Kind, Pending};

/// A sample a [`Recorder`] can record: [`TrackSample`] or [`StreamSample`].
pub trait Sample: private::SampleImpl {}
impl Sample for TrackSample {}
impl Sample for StreamSample {}

impl private::SampleImpl for TrackSample {
    type Shape = TrackShape;
    const KIND: Kind = Kind::Track;
    fn checked(self, shape: &mut TrackShape, seq: u64) -> Result<Self> {
        TrackSample::checked(self, shape, &format!("sample {seq}"))
    }
    fn pending(self) -> Pending {
        Pending::Track(self)
    }
}

impl private::SampleImpl for StreamSample {
    /// The stream's dimension, fixed by its first sample.
    type Shape = Option<usize>;
    const KIND: Kind = Kind::Stream;
    fn checked(self, dim: &mut Option<usize>, seq: u64) -> Result<Self> {
        StreamSample::checked(self, dim, seq)
    }
    fn pending(self) -> Pending {
        Pending::Stream(self)
    }
}

impl Kind {
    fn what(self) -> &'static str {
        match self {
            Kind::Track => "track",
            Kind::Stream => "stream",
        }
    }
}

/// What the writer tells a recording's producer without being asked: why it takes no more
/// samples.
#[derive(Default)]
struct SlotShared {
    stopped: OnceLock<String>,
}

const FINISHED: &str = "already finished";
const WRITER_GONE: &str = "the session's writer has stopped";

enum Msg {
    Open {
        slot: usize,
        kind: Kind,
        name: String,
        unit: Option<String>,
        shared: Arc<SlotShared>,
    },
    Sample {
        slot: usize,
        sample: Pending,
    },
    Id {
        slot: usize,
        reply: SyncSender<Result<i64>>,
    },
    Close {
        slot: usize,
        reply: SyncSender<Result<u64>>,
    },
    Finish {
        reply: SyncSender<Result<()>>,
    },
}

/// The writer of one session's recordings: one thread, one connection. It runs while this
/// handle or any of its recorders lives.
pub struct SessionRecorder {
    session_id: Option<i64>,
    tx: Sender<Msg>,
    slots: usize,
}

impl SessionRecorder {
    fn start(db_path: &Path, session_id: Option<i64>, owner: Option<Arc<Owner>>) -> Result<Self> {
        let conn = connect(db_path)?;
        let (tx, rx) = mpsc::channel();
        let label = session_id.map_or_else(|| "-".to_owned(), |id| id.to_string());
        std::thread::Builder::new()
            .name(format!("mantis-rec-{label}"))
            .spawn(move || {
                // The owner's lock outlives the store that took it while this session records.
                let _owner = owner;
                Writer {
                    conn,
                    session_id,
                    slots: Vec::new(),
                    pending: 0,
                    oldest: None,
                }
                .run(&rx);
            })
            .map_err(|e| StoreError::RecorderStopped {
                what: "session",
                name: label,
                message: format!("cannot start the writer thread: {e}"),
            })?;
        Ok(SessionRecorder {
            session_id,
            tx,
            slots: 0,
        })
    }

    /// The session recorded, if any.
    pub fn session_id(&self) -> Option<i64> {
        self.session_id
    }

    /// Starts recording a track (`name` e.g. `ee/r_arm`); never waits for the database.
    pub fn track(&mut self, name: &str) -> Result<TrackRecorder> {
        check_track_name(name)?;
        self.open(name, None)
    }

    /// Starts recording a named scalar or vector stream (`unit` e.g. `N`, `rad`); never
    /// waits for the database.
    pub fn stream(&mut self, name: &str, unit: Option<&str>) -> Result<StreamRecorder> {
        check_stream_name(name)?;
        if self.session_id.is_none() {
            return Err(invalid(
                format!("stream {name}"),
                "a stream belongs to a session",
            ));
        }
        self.open(name, unit)
    }

    fn open<S: Sample>(&mut self, name: &str, unit: Option<&str>) -> Result<Recorder<S>> {
        let shared = Arc::new(SlotShared::default());
        let slot = self.slots;
        self.tx
            .send(Msg::Open {
                slot,
                kind: S::KIND,
                name: name.to_owned(),
                unit: unit.map(str::to_owned),
                shared: shared.clone(),
            })
            .map_err(|_| stopped(S::KIND, name, WRITER_GONE))?;
        self.slots += 1;
        Ok(Recorder {
            slot,
            name: name.to_owned(),
            tx: Some(self.tx.clone()),
            shared,
            shape: S::Shape::default(),
            pushed: 0,
        })
    }

    /// Commits what every recording of the session has left and marks them complete; the
    /// first error of any of them is returned. Their recorders take no more samples.
    pub fn finish(self) -> Result<()> {
        let (reply, answer) = mpsc::sync_channel(1);
        let gone = || StoreError::RecorderStopped {
            what: "session",
            name: self
                .session_id
                .map_or_else(|| "-".to_owned(), |id| id.to_string()),
            message: WRITER_GONE.into(),
        };
        self.tx.send(Msg::Finish { reply }).map_err(|_| gone())?;
        answer.recv().map_err(|_| gone())?
    }
}

fn stopped(kind: Kind, name: &str, message: &str) -> StoreError {
    StoreError::RecorderStopped {
        what: kind.what(),
        name: name.to_owned(),
        message: message.to_owned(),
    }
}

/// Records one track or stream of a session. Drop or [`finish`](Recorder::finish) commits
/// what is left and marks the recording complete; a process that dies leaves the committed
/// prefix and `complete = 0`.
pub struct Recorder<S: Sample> {
    slot: usize,
    name: String,
    tx: Option<Sender<Msg>>,
    shared: Arc<SlotShared>,
    shape: S::Shape,
    pushed: u64,
}

pub type TrackRecorder = Recorder<TrackSample>;
pub type StreamRecorder = Recorder<StreamSample>;

impl<S: Sample> Recorder<S> {
    /// The store id of the track or stream, once the writer has created its row (this waits
    /// for the writer).
    pub fn id(&self) -> Result<i64> {
        let tx = self.tx.as_ref().ok_or_else(|| self.stopped(FINISHED))?;
        let (reply, answer) = mpsc::sync_channel(1);
        tx.send(Msg::Id {
            slot: self.slot,
            reply,
        })
        .map_err(|_| self.stopped(WRITER_GONE))?;
        answer.recv().map_err(|_| self.stopped(WRITER_GONE))?
    }

    /// The name of the track or stream.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Samples accepted so far.
    pub fn pushed(&self) -> u64 {
        self.pushed
    }

    /// Validates and queues one sample; never blocks on the database. A sample that does not
    /// fit the recording (non-finite, other shape) is refused and the recording goes on; an
    /// error of the writer is returned here once the writer has met it.
    pub fn push(&mut self, sample: S) -> Result<()> {
        let sample = sample.checked(&mut self.shape, self.pushed)?;
        if let Some(why) = self.shared.stopped.get() {
            return Err(self.stopped(why));
        }
        let Some(tx) = &self.tx else {
            return Err(self.stopped(FINISHED));
        };
        if tx
            .send(Msg::Sample {
                slot: self.slot,
                sample: sample.pending(),
            })
            .is_err()
        {
            return Err(self.stopped(WRITER_GONE));
        }
        self.pushed += 1;
        Ok(())
    }

    /// Commits the rest, marks the recording complete and returns how many samples it holds.
    pub fn finish(mut self) -> Result<u64> {
        self.close()
    }

    fn stopped(&self, message: &str) -> StoreError {
        stopped(S::KIND, &self.name, message)
    }

    fn close(&mut self) -> Result<u64> {
        let tx = self.tx.take().ok_or_else(|| self.stopped(FINISHED))?;
        let (reply, answer) = mpsc::sync_channel(1);
        tx.send(Msg::Close {
            slot: self.slot,
            reply,
        })
        .map_err(|_| self.stopped(WRITER_GONE))?;
        answer.recv().map_err(|_| self.stopped(WRITER_GONE))?
    }
}

impl<S: Sample> Drop for Recorder<S> {
    fn drop(&mut self) {
        if self.tx.is_some() {
            // Nobody is left to hear about a late write error.
            let _ = self.close();
        }
    }
}

/// One track or stream, as the writer sees it.
struct Slot {
    kind: Kind,
    name: String,
    /// `None` when its row could not be created.
    id: Option<i64>,
    pending: Vec<Pending>,
    next_seq: i64,
    closed: bool,
    failure: Option<String>,
    shared: Arc<SlotShared>,
}

impl Slot {
    fn fail(&mut self, message: String) {
        self.pending.clear();
        let _ = self.shared.stopped.set(message.clone());
        self.failure.get_or_insert(message);
    }

    fn error(&self) -> StoreError {
        stopped(
            self.kind,
            &self.name,
            self.failure.as_deref().unwrap_or(FINISHED),
        )
    }
}

struct Writer {
    conn: Connection,
    session_id: Option<i64>,
    slots: Vec<Slot>,
    /// Samples waiting, over all slots.
    pending: usize,
    /// When the oldest waiting sample arrived.
    oldest: Option<Instant>,
}

impl Writer {
    fn run(mut self, rx: &Receiver<Msg>) {
        loop {
            let received = match self.oldest {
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
                Ok(msg) => self.handle(msg),
                Err(RecvTimeoutError::Timeout) => self.flush(),
                Err(RecvTimeoutError::Disconnected) => {
                    self.flush();
                    for slot in 0..self.slots.len() {
                        let _ = self.close(slot);
                    }
                    return;
                }
            }
        }
    }

    fn handle(&mut self, msg: Msg) {
        match msg {
            Msg::Open {
                slot,
                kind,
                name,
                unit,
                shared,
            } => {
                debug_assert_eq!(slot, self.slots.len(), "slots open in order");
                let created = match (kind, self.session_id) {
                    (Kind::Track, session) => insert_track(&self.conn, session, &name, "recorded"),
                    (Kind::Stream, Some(session)) => {
                        insert_stream(&self.conn, session, &name, unit.as_deref())
                    }
                    (Kind::Stream, None) => Err(invalid("stream", "a stream belongs to a session")),
                };
                let mut s = Slot {
                    kind,
                    name,
                    id: None,
                    pending: Vec::new(),
                    next_seq: 0,
                    closed: false,
                    failure: None,
                    shared,
                };
                match created {
                    Ok(id) => s.id = Some(id),
                    Err(e) => s.fail(e.to_string()),
                }
                self.slots.push(s);
            }
            Msg::Sample { slot, sample } => {
                let s = &mut self.slots[slot];
                if s.failure.is_some() || s.closed {
                    return;
                }
                s.pending.push(sample);
                if self.pending == 0 {
                    self.oldest = Some(Instant::now());
                }
                self.pending += 1;
                if self.pending >= MAX_BATCH {
                    self.flush();
                }
            }
            Msg::Id { slot, reply } => {
                let s = &self.slots[slot];
                let _ = reply.send(s.id.ok_or_else(|| s.error()));
            }
            Msg::Close { slot, reply } => {
                self.flush();
                let _ = reply.send(self.close(slot));
            }
            Msg::Finish { reply } => {
                self.flush();
                let mut first = Ok(());
                for slot in 0..self.slots.len() {
                    if let Err(e) = self.close(slot)
                        && first.is_ok()
                    {
                        first = Err(e);
                    }
                }
                let _ = reply.send(first);
            }
        }
    }

    /// Marks the recording complete (once); its sample count, or why it failed.
    fn close(&mut self, slot: usize) -> Result<u64> {
        let s = &mut self.slots[slot];
        if s.failure.is_some() {
            return Err(s.error());
        }
        if !s.closed {
            s.closed = true;
            let _ = s.shared.stopped.set(FINISHED.into());
            let sql = match s.kind {
                Kind::Track => COMPLETE_TRACK_SQL,
                Kind::Stream => COMPLETE_STREAM_SQL,
            };
            let id = s.id.expect("a slot without a row has failed");
            if let Err(e) = self.conn.execute(sql, [id]) {
                s.fail(e.to_string());
                return Err(s.error());
            }
        }
        Ok(s.next_seq as u64)
    }

    /// Commits every waiting sample in one transaction, each recording in its own savepoint
    /// so that one refused sample fails its recording only.
    fn flush(&mut self) {
        if self.pending == 0 {
            return;
        }
        self.pending = 0;
        self.oldest = None;
        let Writer { conn, slots, .. } = self;
        let committed = (|| -> rusqlite::Result<()> {
            let mut tx = write_tx(conn)?;
            for s in slots.iter_mut() {
                let Some(id) = s.id.filter(|_| !s.pending.is_empty()) else {
                    continue;
                };
                let sp = tx.savepoint()?;
                match insert_pending(&sp, s.kind, id, s.next_seq, &s.pending) {
                    Ok(()) => sp.commit()?,
                    // Dropping the savepoint rolls it back.
                    Err(e) => s.fail(e.to_string()),
                }
            }
            tx.commit()
        })();
        for s in slots.iter_mut().filter(|s| !s.pending.is_empty()) {
            match &committed {
                Ok(()) => {
                    s.next_seq += s.pending.len() as i64;
                    s.pending.clear();
                }
                Err(e) => s.fail(e.to_string()),
            }
        }
    }
}

fn insert_pending(
    conn: &Connection,
    kind: Kind,
    id: i64,
    first_seq: i64,
    pending: &[Pending],
) -> rusqlite::Result<()> {
    let mut stmt = conn.prepare_cached(match kind {
        Kind::Track => INSERT_TRACK_SAMPLE_SQL,
        Kind::Stream => INSERT_STREAM_SAMPLE_SQL,
    })?;
    for (seq, p) in (first_seq..).zip(pending) {
        match p {
            Pending::Track(s) => insert_track_sample(&mut stmt, id, seq, s)?,
            Pending::Stream(s) => insert_stream_sample(&mut stmt, id, seq, s)?,
        }
    }
    Ok(())
}

impl Store {
    /// Starts the writer of a session's recordings (of no session with `None`): one thread
    /// and one connection for all its tracks and streams.
    pub fn session_recorder(&self, session_id: Option<i64>) -> Result<SessionRecorder> {
        self.check_session(session_id)?;
        SessionRecorder::start(&self.path, session_id, self.owner_if_any())
    }

    /// Starts recording one track of `session_id` (or of no session) with a writer of its
    /// own: samples pushed to the returned recorder are committed at least every
    /// [`FLUSH_INTERVAL`]. A session's several recordings share one writer through
    /// [`Store::session_recorder`].
    pub fn track_recorder(&self, session_id: Option<i64>, name: &str) -> Result<TrackRecorder> {
        check_track_name(name)?;
        self.session_recorder(session_id)?.track(name)
    }

    /// Starts recording one named scalar or vector stream of a session (`unit` e.g. `N`,
    /// `rad`) with a writer of its own.
    pub fn stream_recorder(
        &self,
        session_id: i64,
        name: &str,
        unit: Option<&str>,
    ) -> Result<StreamRecorder> {
        check_stream_name(name)?;
        self.session_recorder(Some(session_id))?.stream(name, unit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recorders_are_send() {
        fn send<T: Send>() {}
        send::<Store>();
        send::<SessionRecorder>();
        send::<TrackRecorder>();
        send::<StreamRecorder>();
    }
}
