//! The key map: one table drives both the dispatch and the help overlay, so the help
//! always lists exactly the keys that work.

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use mantis_engine::EpisodeCommand;

/// What a key asks for, before it is turned into engine actions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Intent {
    /// Jog the tool: axis 0..3 linear x/y/z, 3..6 angular roll/pitch/yaw; sign ±1.
    Jog {
        axis: usize,
        sign: f64,
    },
    ToggleFrame,
    SpeedUp,
    SpeedDown,
    GripperOpen,
    GripperClose,
    /// Drive the base: signs of forward, left, counter-clockwise.
    Drive {
        vx: f64,
        vy: f64,
        wz: f64,
    },
    NextArm,
    NextSession,
    StartReach,
    StartTeleop,
    PauseResume,
    StopSession,
    EmergencyStop,
    EmergencyStopSession,
    AskRelease,
    ClearFaults,
    RefreshModels,
    RefreshState,
    OpenPrompt,
    Help,
    Quit,
    /// An episode control of the selected recording session.
    Episode(EpisodeCommand),
}

/// One row of the key map.
pub struct Binding {
    pub code: KeyCode,
    /// Ctrl must be held (other modifiers are ignored: `S` arrives as Shift+`S`).
    pub ctrl: bool,
    /// How the help overlay names the key.
    pub label: &'static str,
    pub help: &'static str,
    /// `help` in at most [`BRIEF_CHARS`] characters, for the help of a small terminal.
    pub brief: &'static str,
    pub intent: Intent,
}

/// The longest [`Binding::brief`]: two columns of keys fit in 80 columns.
pub const BRIEF_CHARS: usize = 26;

const fn key(
    code: KeyCode,
    label: &'static str,
    help: &'static str,
    brief: &'static str,
    intent: Intent,
) -> Binding {
    Binding {
        code,
        ctrl: false,
        label,
        help,
        brief,
        intent,
    }
}

const fn ch(
    c: char,
    label: &'static str,
    help: &'static str,
    brief: &'static str,
    intent: Intent,
) -> Binding {
    key(KeyCode::Char(c), label, help, brief, intent)
}

const fn jog(
    c: char,
    label: &'static str,
    help: &'static str,
    brief: &'static str,
    axis: usize,
    sign: f64,
) -> Binding {
    ch(c, label, help, brief, Intent::Jog { axis, sign })
}

const fn drive(
    code: KeyCode,
    label: &'static str,
    help: &'static str,
    brief: &'static str,
    vx: f64,
    vy: f64,
    wz: f64,
) -> Binding {
    key(code, label, help, brief, Intent::Drive { vx, vy, wz })
}

/// Every key of the console, in the order the help overlay shows them.
pub const BINDINGS: &[Binding] = &[
    key(
        KeyCode::Char(' '),
        "SPACE",
        "EMERGENCY STOP every session (any screen)",
        "STOP every session",
        Intent::EmergencyStop,
    ),
    ch(
        'e',
        "e",
        "emergency stop the selected session only",
        "e-stop selected session",
        Intent::EmergencyStopSession,
    ),
    ch(
        'x',
        "x",
        "release the emergency stop (asks to confirm)",
        "release the stop",
        Intent::AskRelease,
    ),
    jog('w', "w / s", "jog tool +x / -x", "tool +x / -x", 0, 1.0),
    jog('s', "", "", "", 0, -1.0),
    jog('a', "a / d", "jog tool +y / -y", "tool +y / -y", 1, 1.0),
    jog('d', "", "", "", 1, -1.0),
    jog('r', "r / f", "jog tool +z / -z", "tool +z / -z", 2, 1.0),
    jog('f', "", "", "", 2, -1.0),
    jog(
        'u',
        "u / o",
        "rotate tool about x (roll) + / -",
        "tool roll + / -",
        3,
        1.0,
    ),
    jog('o', "", "", "", 3, -1.0),
    jog(
        'i',
        "i / k",
        "rotate tool about y (pitch) + / -",
        "tool pitch + / -",
        4,
        1.0,
    ),
    jog('k', "", "", "", 4, -1.0),
    jog(
        'j',
        "j / l",
        "rotate tool about z (yaw) + / -",
        "tool yaw + / -",
        5,
        1.0,
    ),
    jog('l', "", "", "", 5, -1.0),
    ch(
        't',
        "t",
        "toggle the jog frame: base / tool",
        "jog frame base / tool",
        Intent::ToggleFrame,
    ),
    ch(
        '+',
        "+ / -",
        "speed scale up / down",
        "speed up / down",
        Intent::SpeedUp,
    ),
    ch('=', "", "", "", Intent::SpeedUp),
    ch('-', "", "", "", Intent::SpeedDown),
    ch(
        'g',
        "g / h",
        "gripper open / close",
        "gripper open / close",
        Intent::GripperOpen,
    ),
    ch('h', "", "", "", Intent::GripperClose),
    drive(
        KeyCode::Up,
        "Up / Down",
        "drive the base forward / back",
        "base forward / back",
        1.0,
        0.0,
        0.0,
    ),
    drive(KeyCode::Down, "", "", "", -1.0, 0.0, 0.0),
    drive(
        KeyCode::Left,
        "Left / Right",
        "turn the base left / right",
        "base turn left / right",
        0.0,
        0.0,
        1.0,
    ),
    drive(KeyCode::Right, "", "", "", 0.0, 0.0, -1.0),
    drive(
        KeyCode::Char('['),
        "[ / ]",
        "strafe the base left / right (holonomic bases)",
        "base strafe left / right",
        0.0,
        1.0,
        0.0,
    ),
    drive(KeyCode::Char(']'), "", "", "", 0.0, -1.0, 0.0),
    key(KeyCode::Tab, "Tab", "next arm", "next arm", Intent::NextArm),
    key(
        KeyCode::BackTab,
        "Shift-Tab",
        "next session",
        "next session",
        Intent::NextSession,
    ),
    ch(
        'n',
        "n",
        "start a reach session (console robot and scene)",
        "start a reach session",
        Intent::StartReach,
    ),
    ch(
        'T',
        "T",
        "start another teleop session",
        "start a teleop session",
        Intent::StartTeleop,
    ),
    ch(
        'p',
        "p",
        "pause / resume the selected session",
        "pause / resume",
        Intent::PauseResume,
    ),
    ch(
        'S',
        "S",
        "stop the selected session",
        "stop selected session",
        Intent::StopSession,
    ),
    ch(
        'c',
        "c",
        "clear the injected faults of the selected session",
        "clear injected faults",
        Intent::ClearFaults,
    ),
    ch(
        'm',
        "m",
        "fetch the learned models of the selected session",
        "fetch learned models",
        Intent::RefreshModels,
    ),
    ch(
        'v',
        "v",
        "fetch the selected session's state now",
        "fetch the state now",
        Intent::RefreshState,
    ),
    ch(
        ':',
        ":",
        "command prompt (see below)",
        "command prompt",
        Intent::OpenPrompt,
    ),
    ch('?', "?", "this help", "this help", Intent::Help),
    ch(
        'q',
        "q",
        "quit (stops the console's sessions)",
        "quit",
        Intent::Quit,
    ),
];

/// Ctrl-C quits too, and Ctrl-Space stops everything even while typing in the prompt.
pub const CTRL_BINDINGS: &[Binding] = &[
    Binding {
        code: KeyCode::Char('c'),
        ctrl: true,
        label: "Ctrl-C",
        help: "quit",
        brief: "quit",
        intent: Intent::Quit,
    },
    Binding {
        code: KeyCode::Char(' '),
        ctrl: true,
        label: "Ctrl-SPACE",
        help: "EMERGENCY STOP, also while typing in the prompt",
        brief: "STOP, also in the prompt",
        intent: Intent::EmergencyStop,
    },
];

/// The keys of a recording session, as robot-learning recorders have them; they take
/// precedence over the base keys while a recording session is selected.
pub const EPISODE_BINDINGS: &[Binding] = &[
    key(
        KeyCode::Enter,
        "Enter",
        "recording: start an episode (the task arranged anew)",
        "start an episode",
        Intent::Episode(EpisodeCommand::Start),
    ),
    key(
        KeyCode::Right,
        "Right",
        "recording: end the episode now and store it",
        "end + store the episode",
        Intent::Episode(EpisodeCommand::End),
    ),
    key(
        KeyCode::Left,
        "Left",
        "recording: re-record the episode from its start",
        "re-record the episode",
        Intent::Episode(EpisodeCommand::Rerecord),
    ),
    key(
        KeyCode::Backspace,
        "Backspace",
        "recording: discard the episode",
        "discard the episode",
        Intent::Episode(EpisodeCommand::Discard),
    ),
    key(
        KeyCode::Esc,
        "Esc",
        "recording: stop recording (ends the session)",
        "stop recording",
        Intent::StopSession,
    ),
];

/// The intent of a key press while a recording session is selected, if it is one of
/// [`EPISODE_BINDINGS`].
pub fn episode_intent_of(ev: &KeyEvent) -> Option<Intent> {
    if ev.modifiers.contains(KeyModifiers::CONTROL) {
        return None;
    }
    EPISODE_BINDINGS
        .iter()
        .find(|b| b.code == ev.code)
        .map(|b| b.intent)
}

/// The intent of a key press in the main screen, if it has one.
pub fn intent_of(ev: &KeyEvent) -> Option<Intent> {
    let ctrl = ev.modifiers.contains(KeyModifiers::CONTROL);
    if ctrl {
        return ctrl_intent_of(ev);
    }
    BINDINGS
        .iter()
        .find(|b| b.code == ev.code && !b.ctrl)
        .map(|b| b.intent)
}

/// The intents that work on every screen, the prompt included.
pub fn ctrl_intent_of(ev: &KeyEvent) -> Option<Intent> {
    if !ev.modifiers.contains(KeyModifiers::CONTROL) {
        return None;
    }
    // Terminals send Ctrl-Space as NUL, which crossterm reports as Ctrl+' ' or Ctrl+'@'.
    let code = match ev.code {
        KeyCode::Char('@') => KeyCode::Char(' '),
        c => c,
    };
    CTRL_BINDINGS
        .iter()
        .find(|b| b.code == code)
        .map(|b| b.intent)
}

/// The prompt's commands, for the help overlay and the prompt's error messages.
pub const PROMPT_HELP: &[(&str, &str)] = &[
    (
        "start KIND [ROBOT] [SCENE] [OBJECT] [seed=N] [trials=N]",
        "",
    ),
    (
        "start calibration zora [samples=N] [noise_pos=M] [fault=KIND:ARGS@N] [occlude=K]",
        "also noise_orient= outliers= start=nominal arm=",
    ),
    (
        "start teach|record [task=T] [demos=N] [planner=P] [obstacle=O]",
        "episode start|…, obstacle box|u_shape [X Y Z]",
    ),
    (
        "pause|resume|stop|session|state|models [ID]",
        "default: selected",
    ),
    ("select ID | sessions", ""),
    ("records [N] | record ID", "the store"),
    (
        "demos [TASK|delete ID..|trim ID..] | replay ID",
        "demonstrations",
    ),
    ("robots | scenes | kinds | objects [SCENE]", ""),
    (
        "jog [arm=A] [frame=F] [x= y= z= rx= ry= rz=] [dur=S]",
        "m/s, rad/s",
    ),
    ("gripper [ARM] OPENING_M", ""),
    ("base VX VY WZ [DURATION_S]", "m/s, rad/s"),
    ("estop [ID|all] | release [ID|all]", ""),
    (
        "fault (block_joint J | bend_link J RAD | swap_tool ARM M | sim HOW)",
        "",
    ),
    ("clear", "clear injected faults"),
    ("stream (off|spawn|connect[=URL]|save=FILE.rrd)", ""),
    ("sensors NAME[:KIND]... [@HZ] | sensors off", ""),
    ("action {JSON}", "any engine action as JSON"),
    ("help | quit", ""),
];

/// The prompt's verbs in the order of [`PROMPT_HELP`], read off its syntax (the first word
/// of every alternative outside brackets), for the help of a small terminal.
pub fn prompt_verbs() -> Vec<&'static str> {
    let mut verbs = Vec::new();
    for (syntax, _) in PROMPT_HELP {
        for alternative in top_level_alternatives(syntax) {
            if let Some(verb) = alternative.split_whitespace().next()
                && !verbs.contains(&verb)
            {
                verbs.push(verb);
            }
        }
    }
    verbs
}

/// `syntax` split at the `|` that are not inside `[]`, `()` or `{}`.
fn top_level_alternatives(syntax: &str) -> Vec<&str> {
    let mut parts = Vec::new();
    let mut depth = 0usize;
    let mut start = 0;
    for (i, c) in syntax.char_indices() {
        match c {
            '[' | '(' | '{' => depth += 1,
            ']' | ')' | '}' => depth = depth.saturating_sub(1),
            '|' if depth == 0 => {
                parts.push(&syntax[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&syntax[start..]);
    parts
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prompt::{self, PromptContext};
    use mantis_engine::Frame;

    #[test]
    fn every_labelled_key_has_a_brief_that_fits_and_only_those() {
        for b in BINDINGS.iter().chain(CTRL_BINDINGS) {
            assert_eq!(
                b.label.is_empty(),
                b.brief.is_empty(),
                "key {:?}: a brief exactly when the help names the key",
                b.code
            );
            assert!(
                b.brief.chars().count() <= BRIEF_CHARS,
                "brief of {} is longer than {BRIEF_CHARS}: {}",
                b.label,
                b.brief
            );
        }
    }

    #[test]
    fn the_verbs_read_off_the_prompt_help_are_the_prompts_commands() {
        let verbs = prompt_verbs();
        assert!(verbs.len() >= 20, "{verbs:?}");
        for bad in ["block_joint", "bend_link", "spawn", "all", "ID"] {
            assert!(!verbs.contains(&bad), "{bad} is not a verb: {verbs:?}");
        }
        let ctx = PromptContext {
            session: Some("s1"),
            arm: Some("r_arm"),
            frame: Frame::Base,
            robot: "pr2",
            scene: "kitchen",
        };
        for verb in verbs {
            if let Err(e) = prompt::parse(verb, &ctx) {
                assert!(
                    !e.starts_with("unknown command"),
                    "the help lists `{verb}`, the prompt does not know it: {e}"
                );
            }
        }
    }
}
