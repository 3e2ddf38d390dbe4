//! The schema as an ordered, append-only list of migrations. A database records each applied
//! migration in `schema_version`; opening it applies the missing ones in one transaction.
//! Never edit a released migration: add a new one (the v1 upgrade test holds a frozen copy).

/// One schema step: the SQL that takes the database from `version - 1` to `version`.
pub struct Migration {
    pub version: i64,
    pub description: &'static str,
    pub sql: &'static str,
}

/// Created before the migrations run, so even a database from before any migration can say
/// which version it is.
pub const SCHEMA_VERSION_TABLE: &str = "CREATE TABLE IF NOT EXISTS schema_version (
    version INTEGER PRIMARY KEY,
    applied_at_unix_s REAL NOT NULL,
    description TEXT NOT NULL
);";

pub const MIGRATIONS: &[Migration] = &[
    Migration {
        version: 1,
        description: "sessions, tracks, streams, models, priors",
        sql: "
CREATE TABLE sessions (
    id INTEGER PRIMARY KEY,
    label TEXT,
    kind TEXT NOT NULL,
    robot TEXT NOT NULL,
    scene TEXT NOT NULL,
    params_json TEXT NOT NULL DEFAULT '{}',
    status TEXT NOT NULL,
    outcome_json TEXT,
    error_message TEXT,
    started_at_unix_s REAL NOT NULL,
    finished_at_unix_s REAL,
    sim_duration_s REAL
);
CREATE TABLE tracks (
    id INTEGER PRIMARY KEY,
    session_id INTEGER REFERENCES sessions(id) ON DELETE CASCADE,
    name TEXT NOT NULL,
    source TEXT,
    created_at_unix_s REAL NOT NULL,
    complete INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX tracks_by_session ON tracks(session_id);
CREATE TABLE track_samples (
    track_id INTEGER NOT NULL REFERENCES tracks(id) ON DELETE CASCADE,
    seq INTEGER NOT NULL,
    t_s REAL,
    x_m REAL NOT NULL,
    y_m REAL NOT NULL,
    z_m REAL NOT NULL,
    qx REAL,
    qy REAL,
    qz REAL,
    qw REAL,
    PRIMARY KEY (track_id, seq)
) WITHOUT ROWID;
CREATE TABLE streams (
    id INTEGER PRIMARY KEY,
    session_id INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    name TEXT NOT NULL,
    unit TEXT,
    created_at_unix_s REAL NOT NULL,
    complete INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX streams_by_session ON streams(session_id);
CREATE TABLE stream_samples (
    stream_id INTEGER NOT NULL REFERENCES streams(id) ON DELETE CASCADE,
    seq INTEGER NOT NULL,
    t_s REAL NOT NULL,
    values_json TEXT NOT NULL,
    PRIMARY KEY (stream_id, seq)
) WITHOUT ROWID;
CREATE TABLE models (
    id INTEGER PRIMARY KEY,
    kind TEXT NOT NULL,
    name TEXT,
    session_id INTEGER REFERENCES sessions(id) ON DELETE SET NULL,
    settings_json TEXT NOT NULL DEFAULT '{}',
    model_json TEXT NOT NULL,
    created_at_unix_s REAL NOT NULL
);
CREATE TABLE model_tracks (
    model_id INTEGER NOT NULL REFERENCES models(id) ON DELETE CASCADE,
    track_id INTEGER NOT NULL REFERENCES tracks(id) ON DELETE CASCADE,
    PRIMARY KEY (model_id, track_id)
) WITHOUT ROWID;
CREATE TABLE prior_sets (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL,
    session_id INTEGER REFERENCES sessions(id) ON DELETE SET NULL,
    settings_json TEXT NOT NULL DEFAULT '{}',
    created_at_unix_s REAL NOT NULL
);
CREATE TABLE prior_clusters (
    prior_set_id INTEGER NOT NULL REFERENCES prior_sets(id) ON DELETE CASCADE,
    idx INTEGER NOT NULL,
    model_kind TEXT NOT NULL,
    model_json TEXT NOT NULL,
    members_json TEXT NOT NULL DEFAULT '[]',
    observations INTEGER NOT NULL,
    PRIMARY KEY (prior_set_id, idx)
) WITHOUT ROWID;
",
    },
    Migration {
        version: 2,
        description: "demonstrations (teaching by demonstration)",
        sql: "
CREATE TABLE demonstrations (
    id INTEGER PRIMARY KEY,
    task TEXT NOT NULL,
    robot TEXT NOT NULL,
    session_id INTEGER REFERENCES sessions(id) ON DELETE SET NULL,
    data_json TEXT NOT NULL DEFAULT '{}',
    created_at_unix_s REAL NOT NULL
);
CREATE TABLE demonstration_tracks (
    demonstration_id INTEGER NOT NULL REFERENCES demonstrations(id) ON DELETE CASCADE,
    track_id INTEGER NOT NULL REFERENCES tracks(id) ON DELETE CASCADE,
    PRIMARY KEY (demonstration_id, track_id)
) WITHOUT ROWID;
CREATE INDEX models_by_kind ON models(kind);
",
    },
    Migration {
        version: 3,
        description: "sessions.owner: the process running a session; open sessions of older builds become interrupted",
        // Rows of older builds name no owner, so an open one cannot be told from a killed
        // one: it is taken as interrupted (a process still running it sets its final status
        // when it ends).
        sql: "
ALTER TABLE sessions ADD COLUMN owner TEXT;
UPDATE sessions SET status = 'interrupted',
    error_message = COALESCE(error_message, 'its process ended before the session did')
    WHERE status IN ('starting', 'running', 'paused');
",
    },
];

/// The newest schema version this build knows.
pub const SCHEMA_VERSION: i64 = MIGRATIONS[MIGRATIONS.len() - 1].version;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_interrupting_migration_speaks_like_the_store() {
        let v3 = MIGRATIONS.iter().find(|m| m.version == 3).unwrap().sql;
        assert!(v3.contains(crate::owner::INTERRUPTED_MESSAGE));
        assert!(v3.contains(crate::owner::OPEN_STATUSES_SQL));
    }

    #[test]
    fn versions_are_consecutive_from_one() {
        for (i, m) in MIGRATIONS.iter().enumerate() {
            assert_eq!(m.version, i as i64 + 1, "{}", m.description);
        }
    }
}
