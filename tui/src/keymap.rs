//! The key map: one table drives both the dispatch and the help overlay, so the help
//! always lists exactly the keys that work.

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};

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
}

/// One row of the key map.
pub struct Binding {
    pub code: KeyCode,
    /// Ctrl must be held (other modifiers are ignored: `S` arrives as Shift+`S`).
    pub ctrl: bool,
    /// How the help overlay names the key.
    pub label: &'static str,
    pub help: &'static str,
    pub intent: Intent,
}

const fn key(code: KeyCode, label: &'static str, help: &'static str, intent: Intent) -> Binding {
    Binding {
        code,
        ctrl: false,
        label,
        help,
        intent,
    }
}

const fn ch(c: char, label: &'static str, help: &'static str, intent: Intent) -> Binding {
    key(KeyCode::Char(c), label, help, intent)
}

const fn jog(c: char, label: &'static str, help: &'static str, axis: usize, sign: f64) -> Binding {
    ch(c, label, help, Intent::Jog { axis, sign })
}

const fn drive(
    code: KeyCode,
    label: &'static str,
    help: &'static str,
    vx: f64,
    vy: f64,
    wz: f64,
) -> Binding {
    key(code, label, help, Intent::Drive { vx, vy, wz })
}

/// Every key of the console, in the order the help overlay shows them.
pub const BINDINGS: &[Binding] = &[
    key(
        KeyCode::Char(' '),
        "SPACE",
        "EMERGENCY STOP every session (any screen)",
        Intent::EmergencyStop,
    ),
    ch(
        'e',
        "e",
        "emergency stop the selected session only",
        Intent::EmergencyStopSession,
    ),
    ch(
        'x',
        "x",
        "release the emergency stop (asks to confirm)",
        Intent::AskRelease,
    ),
    jog('w', "w / s", "jog tool +x / -x", 0, 1.0),
    jog('s', "", "", 0, -1.0),
    jog('a', "a / d", "jog tool +y / -y", 1, 1.0),
    jog('d', "", "", 1, -1.0),
    jog('r', "r / f", "jog tool +z / -z", 2, 1.0),
    jog('f', "", "", 2, -1.0),
    jog('u', "u / o", "rotate tool about x (roll) + / -", 3, 1.0),
    jog('o', "", "", 3, -1.0),
    jog('i', "i / k", "rotate tool about y (pitch) + / -", 4, 1.0),
    jog('k', "", "", 4, -1.0),
    jog('j', "j / l", "rotate tool about z (yaw) + / -", 5, 1.0),
    jog('l', "", "", 5, -1.0),
    ch(
        't',
        "t",
        "toggle the jog frame: base / tool",
        Intent::ToggleFrame,
    ),
    ch('+', "+ / -", "speed scale up / down", Intent::SpeedUp),
    ch('=', "", "", Intent::SpeedUp),
    ch('-', "", "", Intent::SpeedDown),
    ch('g', "g / h", "gripper open / close", Intent::GripperOpen),
    ch('h', "", "", Intent::GripperClose),
    drive(
        KeyCode::Up,
        "Up / Down",
        "drive the base forward / back",
        1.0,
        0.0,
        0.0,
    ),
    drive(KeyCode::Down, "", "", -1.0, 0.0, 0.0),
    drive(
        KeyCode::Left,
        "Left / Right",
        "turn the base left / right",
        0.0,
        0.0,
        1.0,
    ),
    drive(KeyCode::Right, "", "", 0.0, 0.0, -1.0),
    drive(
        KeyCode::Char('['),
        "[ / ]",
        "strafe the base left / right (holonomic bases)",
        0.0,
        1.0,
        0.0,
    ),
    drive(KeyCode::Char(']'), "", "", 0.0, -1.0, 0.0),
    key(KeyCode::Tab, "Tab", "next arm", Intent::NextArm),
    key(
        KeyCode::BackTab,
        "Shift-Tab",
        "next session",
        Intent::NextSession,
    ),
    ch(
        'n',
        "n",
        "start a reach session (console robot and scene)",
        Intent::StartReach,
    ),
    ch(
        'T',
        "T",
        "start another teleop session",
        Intent::StartTeleop,
    ),
    ch(
        'p',
        "p",
        "pause / resume the selected session",
        Intent::PauseResume,
    ),
    ch('S', "S", "stop the selected session", Intent::StopSession),
    ch(
        'c',
        "c",
        "clear the injected faults of the selected session",
        Intent::ClearFaults,
    ),
    ch(
        'm',
        "m",
        "fetch the learned models of the selected session",
        Intent::RefreshModels,
    ),
    ch(
        'v',
        "v",
        "fetch the selected session's state now",
        Intent::RefreshState,
    ),
    ch(':', ":", "command prompt (see below)", Intent::OpenPrompt),
    ch('?', "?", "this help", Intent::Help),
    ch(
        'q',
        "q",
        "quit (stops the console's sessions)",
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
        intent: Intent::Quit,
    },
    Binding {
        code: KeyCode::Char(' '),
        ctrl: true,
        label: "Ctrl-SPACE",
        help: "EMERGENCY STOP, also while typing in the prompt",
        intent: Intent::EmergencyStop,
    },
];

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
        "pause|resume|stop|session|state|models [ID]",
        "default: selected",
    ),
    ("select ID | sessions", ""),
    ("records [N] | record ID", "the store"),
    ("robots | scenes | kinds | objects [SCENE]", ""),
    (
        "jog [arm=A] [frame=F] [x= y= z= rx= ry= rz=] [dur=S]",
        "m/s, rad/s",
    ),
    ("gripper [ARM] OPENING_M", ""),
    ("base VX VY WZ [DURATION_S]", "m/s, rad/s"),
    ("estop [ID|all] | release [ID|all]", ""),
    (
        "fault block_joint J | bend_link J RAD | swap_tool ARM M | sim HOW",
        "",
    ),
    ("clear", "clear injected faults"),
    ("stream off|spawn|connect[=URL]|save=FILE.rrd", ""),
    ("sensors NAME[:KIND]... [@HZ] | sensors off", ""),
    ("action {JSON}", "any engine action as JSON"),
    ("help | quit", ""),
];
