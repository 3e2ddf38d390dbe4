//! A recording process killed with SIGKILL loses at most the last ~100 ms of samples and
//! leaves a readable database. The test re-runs this test binary as the recording child
//! (one ignored test, selected with `--exact --ignored` and an environment variable), kills
//! it mid-recording, and compares what the child had pushed (a side file it appends to with
//! one unbuffered write per sample) with what the database kept.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use mantis_store::{NewSession, Store, TrackSample};

const CHILD_ENV: &str = "MANTIS_STORE_TEST_RECORDER_DIR";
const PUSHED_FILE: &str = "pushed.txt";

/// The promise: samples older than this are on disk when the process dies.
const PROMISED_LOSS_S: f64 = 0.100;
/// Scheduling slack on a loaded 2-core machine (the writer thread may not run on time).
/// Measured losses were 33-51 ms, also with two extra CPU hogs running.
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
    let mut rec = store.track_recorder(Some(sid), "until_killed").unwrap();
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
        pushed.write_all(format!("{t}\n").as_bytes()).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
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
