//! The session kinds, one plug-in each ([`SessionPlugin`]), and the one place that maps a
//! [`SessionKind`] to its plug-in. A new kind is a file or folder here, a variant of
//! [`SessionKind`], its line in [`open`] and, when it reports, its variant of
//! [`SessionReport`](crate::report::SessionReport).

pub(crate) mod calibration;
pub(crate) mod door;
pub(crate) mod reach;
pub(crate) mod record;
pub(crate) mod teach;
mod teleop;

use crate::action::ActionKind;
use crate::kind::SessionKind;
use crate::plugin::SessionPlugin;

/// A fresh plug-in (with its own empty state) for one session of `kind`.
pub(crate) fn open(kind: SessionKind) -> Box<dyn SessionPlugin> {
    match kind {
        SessionKind::Teleop => Box::<teleop::Teleop>::default(),
        SessionKind::Reach => Box::<reach::Reach>::default(),
        SessionKind::Door => Box::<door::Door>::default(),
        SessionKind::Calibration => Box::<calibration::Calibration>::default(),
        SessionKind::Teach => Box::<teach::Teach>::default(),
        SessionKind::Record => Box::<record::Record>::default(),
        SessionKind::Replay => Box::<teach::replay::Replay>::default(),
    }
}

impl SessionKind {
    /// Whether a session of this kind ends by itself (a headless `mantis run` waits for
    /// it) rather than running until stopped.
    pub fn ends_by_itself(self) -> bool {
        open(self).ends_by_itself()
    }

    /// The session-scoped actions only some kinds accept that this kind accepts.
    pub fn accepts(self) -> &'static [ActionKind] {
        open(self).accepts()
    }

    /// The kinds that accept `action`.
    pub fn accepting(action: ActionKind) -> Vec<SessionKind> {
        SessionKind::ALL
            .iter()
            .copied()
            .filter(|k| k.accepts().contains(&action))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_has_a_plug_in_and_motion_belongs_to_teleop() {
        assert!(!SessionKind::Teleop.ends_by_itself());
        assert!(SessionKind::Reach.ends_by_itself());
        assert!(SessionKind::Door.ends_by_itself());
        assert!(SessionKind::Calibration.ends_by_itself());
        assert!(SessionKind::Teach.ends_by_itself());
        assert!(!SessionKind::Record.ends_by_itself());
        assert!(SessionKind::Replay.ends_by_itself());
        for action in ActionKind::ALL {
            let accepting = SessionKind::accepting(*action);
            if action.is_motion() {
                assert_eq!(
                    accepting,
                    [SessionKind::Teleop, SessionKind::Record],
                    "{action}"
                );
            } else if *action == ActionKind::Episode {
                assert_eq!(accepting, [SessionKind::Record], "{action}");
            } else if *action == ActionKind::PlaceObstacle {
                assert_eq!(accepting, [SessionKind::Teach], "{action}");
            } else {
                assert!(accepting.is_empty(), "{action}: {accepting:?}");
            }
        }
        for kind in SessionKind::ALL {
            assert!(open(*kind).models().is_empty(), "{kind} starts with models");
        }
    }
}
