//! A recording process killed with SIGKILL loses at most the last ~100 ms of samples, leaves a
//! readable database, and its session is found `interrupted` by the next process to open the
//! store, while the sessions of processes still alive stay as they are. The tests re-run this
//! test binary as the child processes (ignored tests, selected with `--exact --ignored` and
//! an environment variable), kill them mid-session, and compare what a child had pushed (a
//! side file it appends to with one unbuffered write per sample) with what the database kept.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use mantis_store::{NewSession, Store, StreamRecorder, StreamSample, TrackSample};

const CHILD_ENV: &str = "MANTIS_STORE_TEST_RECORDER_DIR";
const OWNER_ENV: &str = "MANTIS_STORE_TEST_OWNER_DIR";
const OWNER_NAME_ENV: &str = "MANTIS_STORE_TEST_OWNER_NAME";
const PUSHED_FILE: &str = "pushed.txt";
/// Streams recorded beside the track by the killed child.
const SIDE_STREAMS: usize = 11;

/// The promise: samples older than this are on disk when the process dies.
const PROMISED_LOSS_S: f64 = 0.100;
/// Scheduling slack on a loaded 2-core machine (the writer thread may not run on time).
/// Measured losses were 12-47 ms on 2 cores at load average 5.
const SCHEDULING_MARGIN_S: f64 = 0.050;

fn now_unix_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

#[test]
#[ignore = "child process of sigkill_during_recording_loses_at_most_100_ms"]
fn recorder_child_process() {
    let Some(dir) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let dir = PathBuf::from(dir);
    let store = Store::open(&dir).unwrap();
    let sid = store
        .begin_session(&NewSession {
            label: Some("s1".into()),
            kind: "teleop".into(),
            robot: "pr2".into(),
            scene: "kitchen".into(),
            params: serde_json::json!({}),
        })
        .unwrap();
    // A PR2's worth of recordings through the session's one writer: a track and 11 streams.
    let mut writer = store.session_recorder(Some(sid)).unwrap();
    let mut rec = writer.track("until_killed").unwrap();
    let mut streams: Vec<StreamRecorder> = (0..SIDE_STREAMS)
        .map(|i| writer.stream(&format!("side/{i}"), None).unwrap())
        .collect();
    // std::fs::File has no user-space buffer: each write_all below is one write(2), in the
    // kernel's page cache as soon as it returns, so it survives SIGKILL.
    let mut pushed = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join(PUSHED_FILE))
        .unwrap();
    let started = Instant::now();
    // Bounded, so a parent that dies before killing us does not leave us running forever.
    while started.elapsed() < Duration::from_secs(30) {
        let t = now_unix_s();
        rec.push(TrackSample {
            t_s: Some(t),
            position_m: [t.sin(), t.cos(), 0.5],
            orientation_xyzw: None,
        })
        .unwrap();
        for s in &mut streams {
            s.push(StreamSample {
                t_s: t,
                values: vec![t],
            })
            .unwrap();
        }
        pushed.write_all(format!("{t}\n").as_bytes()).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// A process that runs one session until told to stop (a `<name>.stop` file appears) or
/// killed; it writes its session's id to `<name>.ready` once the session has begun.
#[test]
#[ignore = "child process of the interrupted-session tests"]
fn session_owner_child_process() {
    let (Some(dir), Some(name)) = (
        std::env::var_os(OWNER_ENV),
        std::env::var(OWNER_NAME_ENV).ok(),
    ) else {
        return;
    };
    let dir = PathBuf::from(dir);
    let store = Store::open(&dir).unwrap();
    let sid = store
        .begin_session(&NewSession {
            label: Some(name.clone()),
            kind: "teleop".into(),
            robot: "pr2".into(),
            scene: "kitchen".into(),
            params: serde_json::json!({}),
        })
        .unwrap();
    let mut writer = store.session_recorder(Some(sid)).unwrap();
    let mut q = writer.stream("q", Some("rad")).unwrap();
    let ready = dir.join(format!("{name}.ready"));
    std::fs::write(ready.with_extension("ready-new"), sid.to_string()).unwrap();
    std::fs::rename(ready.with_extension("ready-new"), &ready).unwrap();
    let started = Instant::now();
    let mut t = 0.0;
    while !dir.join(format!("{name}.stop")).exists() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "never told to stop"
        );
        q.push(mantis_store::StreamSample {
            t_s: t,
            values: vec![t],
        })
        .unwrap();
        t += 0.01;
        std::thread::sleep(Duration::from_millis(5));
    }
    drop(q);
    writer.finish().unwrap();
    store
        .finish_session(
            sid,
            &mantis_store::SessionEnd::completed(serde_json::json!({})),
        )
        .unwrap();
}

struct KillOnDrop(Child);
impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The complete lines of the side file, parsed.
fn pushed_times(dir: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join(PUSHED_FILE)).unwrap_or_default();
    let complete = &text[..text.rfind('\n').map_or(0, |i| i + 1)];
    complete.lines().map(|l| l.parse().unwrap()).collect()
}

#[test]
fn sigkill_during_recording_loses_at_most_100_ms() {
    let dir = tempfile::tempdir().unwrap();
    let child = Command::new(std::env::current_exe().unwrap())
        .args([
            "recorder_child_process",
            "--exact",
            "--ignored",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, dir.path())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut child = KillOnDrop(child);
    let waiting = Instant::now();
    while pushed_times(dir.path()).is_empty() {
        assert!(
            waiting.elapsed() < Duration::from_secs(20),
            "the child never started recording"
        );
        if let Some(status) = child.0.try_wait().unwrap() {
            panic!("the child exited before recording: {status}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_secs(1));
    // Child::kill is SIGKILL on Unix: no destructor, no flush, no atexit.
    child.0.kill().unwrap();
    let killed_at = now_unix_s();
    let status = child.0.wait().unwrap();
    assert!(!status.success(), "{status}");

    let pushed = pushed_times(dir.path());
    let store = Store::open(dir.path()).unwrap();
    store.integrity_check().unwrap();
    let sessions = store.list_sessions().unwrap();
    assert_eq!(sessions.len(), 1);
    assert_eq!(sessions[0].status, "interrupted", "{:?}", sessions[0]);
    let tracks = store.list_tracks(None).unwrap();
    assert_eq!(tracks.len(), 1);
    assert!(
        !tracks[0].complete,
        "a killed recording is not marked complete"
    );
    let stored: Vec<f64> = store
        .get_track(tracks[0].id)
        .unwrap()
        .samples
        .iter()
        .map(|s| s.t_s.unwrap())
        .collect();
    assert!(stored.len() > 100, "only {} samples stored", stored.len());
    // One writer commits all the session's recordings together: each stream holds the
    // track's samples, give or take the one a commit fell between.
    let streams = store.list_streams(sessions[0].id).unwrap();
    assert_eq!(streams.len(), SIDE_STREAMS);
    for s in &streams {
        assert!(!s.complete, "{s:?}");
        assert!(
            s.samples.abs_diff(stored.len() as i64) <= 1,
            "{s:?} vs {}",
            stored.len()
        );
    }
    // What survived is exactly the oldest part of what was pushed, in order, without gaps.
    assert!(stored.len() <= pushed.len() + 1);
    assert_eq!(
        &stored[..stored.len().min(pushed.len())],
        &pushed[..stored.len().min(pushed.len())]
    );

    let last_stored = *stored.last().unwrap();
    let last_pushed = pushed
        .last()
        .copied()
        .unwrap_or(last_stored)
        .max(last_stored);
    let lost_s = last_pushed - last_stored;
    let since_kill_s = killed_at - last_stored;
    eprintln!(
        "sigkill: pushed {} samples, stored {}; lost the last {:.1} ms of pushed samples \
         ({:.1} ms between the last stored sample and the kill)",
        pushed.len(),
        stored.len(),
        lost_s * 1e3,
        since_kill_s * 1e3
    );
    assert!(
        lost_s <= PROMISED_LOSS_S + SCHEDULING_MARGIN_S,
        "lost {:.1} ms of samples",
        lost_s * 1e3
    );
}

fn spawn_owner(dir: &Path, name: &str) -> KillOnDrop {
    let child = Command::new(std::env::current_exe().unwrap())
        .args([
            "session_owner_child_process",
            "--exact",
            "--ignored",
            "--test-threads=1",
        ])
        .env(OWNER_ENV, dir)
        .env(OWNER_NAME_ENV, name)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    KillOnDrop(child)
}

/// The session id the child wrote once its session had begun.
fn wait_ready(dir: &Path, name: &str, child: &mut KillOnDrop) -> i64 {
    let waiting = Instant::now();
    loop {
        if let Ok(text) = std::fs::read_to_string(dir.join(format!("{name}.ready"))) {
            return text.parse().unwrap();
        }
        assert!(
            waiting.elapsed() < Duration::from_secs(20),
            "{name} never began its session"
        );
        if let Some(status) = child.0.try_wait().unwrap() {
            panic!("{name} exited before its session began: {status}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn status_of(dir: &Path, id: i64) -> String {
    Store::open(dir).unwrap().get_session(id).unwrap().status
}

#[test]
fn a_killed_owners_session_is_interrupted_and_a_live_owners_is_not() {
    let dir = tempfile::tempdir().unwrap();
    let mut a = spawn_owner(dir.path(), "a");
    let mut b = spawn_owner(dir.path(), "b");
    let sa = wait_ready(dir.path(), "a", &mut a);
    let sb = wait_ready(dir.path(), "b", &mut b);
    assert_ne!(sa, sb);
    // Two live processes share the data dir: opening it here touches neither session.
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(status_of(dir.path(), sa), "running");
    assert_eq!(status_of(dir.path(), sb), "running");

    a.0.kill().unwrap();
    assert!(!a.0.wait().unwrap().success());
    assert_eq!(status_of(dir.path(), sa), "interrupted");
    assert_eq!(status_of(dir.path(), sb), "running");

    // The live one ends as it means to, and the interrupted one stays interrupted.
    std::fs::write(dir.path().join("b.stop"), "").unwrap();
    let status = b.0.wait().unwrap();
    assert!(status.success(), "{status}");
    let store = Store::open(dir.path()).unwrap();
    assert_eq!(store.get_session(sa).unwrap().status, "interrupted");
    assert_eq!(store.get_session(sb).unwrap().status, "completed");
    let q = store.list_streams(sb).unwrap();
    assert!(q[0].complete && q[0].samples > 10, "{q:?}");
    let killed_q = store.list_streams(sa).unwrap();
    assert!(
        !killed_q[0].complete && killed_q[0].samples > 10,
        "{killed_q:?}"
    );
    store.integrity_check().unwrap();
    // Both processes are gone: no lock file is left behind.
    let locks: Vec<_> = std::fs::read_dir(dir.path().join(mantis_store::LOCKS_DIR_NAME))
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.file_name())
        .collect();
    assert!(locks.is_empty(), "{locks:?}");
}

/// Several processes opening a new store at once (`mantis run --jobs N`): each open waits
/// for the others instead of failing with "database is locked".
#[test]
fn many_processes_open_a_new_store_at_once() {
    let dir = tempfile::tempdir().unwrap();
    // Every child opens at the same instant, once all have started.
    let at = now_unix_s() + 0.5;
    let children: Vec<Child> = (0..6)
        .map(|_| {
            Command::new(std::env::current_exe().unwrap())
                .args([
                    "--exact",
                    "store_open_child_process",
                    "--nocapture",
                    "--ignored",
                ])
                .env("MANTIS_TEST_STORE_DIR", dir.path())
                .env("MANTIS_TEST_OPEN_AT", at.to_string())
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for child in children {
        let out = child.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let store = Store::open(dir.path()).unwrap();
    assert_eq!(store.list_sessions().unwrap().len(), 6);
}

/// The child of `many_processes_open_a_new_store_at_once`.
#[test]
#[ignore = "run by many_processes_open_a_new_store_at_once"]
fn store_open_child_process() {
    let Some(dir) = std::env::var_os("MANTIS_TEST_STORE_DIR") else {
        return;
    };
    let at: f64 = std::env::var("MANTIS_TEST_OPEN_AT")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(0.0);
    while now_unix_s() < at {
        std::hint::spin_loop();
    }
    let store = Store::open(Path::new(&dir)).expect("the store opens while others open it");
    store
        .begin_session(&NewSession {
            label: None,
            kind: "door".into(),
            robot: "cody".into(),
            scene: "kitchen".into(),
            params: serde_json::json!({}),
        })
        .expect("a session row");
}
