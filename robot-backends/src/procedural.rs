//! Procedural mechanisms: from a seed, one piece of furniture with one articulated part (a
//! cabinet door hinged on its left, right or bottom edge, a drawer, or a sliding door) and the
//! MJCF scene that holds it. Pure Rust, no simulator: the scene is generated as text and
//! composed with a robot like the embedded scenes (`models.rs`).
//!
//! Scene names: `procedural-<seed>` (a working mechanism), `procedural-<seed>-locked` (the same
//! furniture, its joint bolted shut) and `procedural-<seed>-rigid` (the same furniture with
//! nothing articulated), `<seed>` a u64 written in decimal without sign or leading zeros. The
//! variants do not change any draw, so the three scenes of a seed look exactly alike.
//!
//! The scene follows the kitchen's conventions (`models/README.md`): SI units, radians, scene
//! geoms `contype 1 / conaffinity 3`, default classes prefixed `procedural`, the moving body
//! excluded from colliding with its carcass. The robot starts at the origin facing +x; the
//! carcass front faces −x at x = 1.80 … 1.95 m (a deep carcass stands further forward, its back
//! at least 2 cm short of the back wall's face at x = 2.50 m), its centre at y = −0.3 … 0.3 m;
//! handles end up at x = 1.68 … 1.91 m, as far from the start pose as the kitchen's. The moving
//! part is the one object of the scene, always named [`OBJECT`] (`mechanism`: body
//! `mechanism`, joint `mechanism_joint`, site `mechanism_handle`), so the name says nothing
//! about the kind a learner is meant to find out; the kind is in [`Mechanism`]. As in the kitchen, the joint
//! reads 0 closed and opening is positive, and every part opens toward the robot (−x) or
//! slides across the front.
//!
//! What is drawn, uniformly unless said otherwise (metres, kilograms, radians; the values are
//! rounded to 0.1 mm, 0.1 g, 1e-4 of their unit so the description and the MJCF agree digit
//! for digit):
//!
//! | parameter | cabinet door (left / right) | cabinet door (below) | drawer | sliding door |
//! |---|---|---|---|---|
//! | share of seeds | 20 % / 20 % | 15 % | 25 % | 20 % |
//! | `width_m` | 0.35 … 0.60 | 0.40 … 0.70 | 0.35 … 0.80 | 0.45 … 0.70 |
//! | `height_m` | 0.40 … 0.90 | 0.30 … 0.60 | 0.12 … 0.30 | 0.50 … 1.30 |
//! | `thickness_m` | 0.016 … 0.025 | same | same | same |
//! | `bottom_m` (lower edge; narrowed to keep the handle in its band) | 0.08 … 0.70 | 0.12 … 0.80 | 0.10 … 1.05 | 0.03 … 0.50 |
//! | carcass `depth_m` | 0.35 … 0.60 | 0.35 … 0.60 | bin depth + 0.05 … 0.10 (bin 0.40 … 0.55) | 0.35 … 0.50 |
//! | `mass_kg` (moving part, no handle) | panel at 450 … 850 kg/m³ | same | 1.5 … 6.0 | panel at 450 … 850 kg/m³ |
//! | `range` | 0 … 1.5–2.1 rad | 0 … 1.2–π/2 rad | 0 … 0.35–min(0.5, bin − 0.05) m | 0 … 0.35–(width − 0.06) m |
//! | `damping` | 0.3 … 1.5 N m s/rad | 1 … 3 N m s/rad | 3 … 12 N s/m | 3 … 10 N s/m |
//! | `frictionloss` | 0.1 … 0.6 N m | 0.5 … 2 N m | 0.5 … 3 N | 1 … 3 N |
//! | spring | latch (30 %): 0.5 … 1.5 N m/rad toward −0.1 … −0.3 rad | counterbalance (always): 35 … 55 % of the panel's gravity torque per radian, toward −0.03 … −0.08 rad | latch (30 %): 8 … 20 N/m toward −0.05 … −0.15 m | none |
//! | handle | vertical (75 %) or horizontal bar | horizontal bar | horizontal bar | vertical bar |
//!
//! Every kind: `handle_height_m` (world z of the bar's centre) 0.55 … 1.15 m (the band Cody's
//! hook reaches from its fixed torso, shoulders at 1.0 m, and PR2's gripper), bar length 0.12 … 0.35 m (flap 0.15 … 0.45, drawer
//! 0.10 … 0.40; never wider than the panel allows), bar radius 9 … 13 mm on two posts of
//! radius 7 mm 15 mm inside its ends, standoff (panel face to bar axis) 35 … 70 mm, room for
//! the hook and for PR2's fingers. A vertical door handle sits 0.04 … 0.09 m from the free edge
//! (a horizontal one 0.03 … 0.06 m beyond its half length), a flap's 0.04 … 0.08 m below its top
//! edge, a sliding door's 0.04 … 0.08 m from its trailing edge (the edge the opening appears
//! at); drawers and flaps have theirs centred. Knobs are not generated: a hook cannot hold one.
//!
//! Prismatic parts travel at least 0.35 m, so the thesis's criterion (opened beyond 0.3 m) can
//! be met by every one of them.
//!
//! Joint feel (`feel`): 60 % smooth; 20 % stiff (high viscous damping: the damping becomes
//! 20 … 50 N s/m felt at the handle, i.e. that times the lever squared for a hinge); 20 % sticky
//! (a high break-away force: the friction becomes 8 … 20 N felt at the handle). MuJoCo's joint
//! friction is Coulomb friction with one level, so "sticky" is a high `frictionloss`, not a
//! static level above a kinetic one. Armature: 0.01 (hinges), 0.05 (slides), as the kitchen.
//!
//! The latch is a closing spring whose rest position lies beyond closed, so the part is held
//! against its closed stop with stiffness × |springref| and springs back when let go (a
//! push-latch or soft-close). A bottom-hinged flap always carries a counterbalance spring, as
//! an oven or dishwasher door does; gravity still wins once it is open far enough, so it sinks
//! onto its open stop, as the kitchen's dishwasher door does.
//!
//! Variants for fault tests: `locked` keeps the joint and its range (the description still
//! says what the mechanism would do) and adds a joint equality `mechanism_lock` holding it at
//! 0 with a stiff constraint (`solref` 4 ms): it does not give under a 60 N pull. `rigid` keeps
//! a joint of the same type named `mechanism_joint` (so the object is still described, with
//! its handle pose) but with range `0 0` and the same equality: the description reports limits
//! [0, 0], nothing is articulated.
//!
//! The draw is deterministic per seed and stable across builds: a xoshiro256++ generator
//! seeded through SplitMix64 (a named algorithm with a fixed output, unlike `StdRng`), mapped to
//! floats here rather than by a library's sampling code. Changing the order or the ranges of the
//! draws changes every mechanism, so it is versioned: [`GENERATOR_VERSION`], recorded in each
//! [`Mechanism`].

use std::fmt::Write as _;

use rand::Rng as _;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::BackendError;
use crate::api::JointKind;

/// Bumped whenever a seed would draw a different mechanism.
pub const GENERATOR_VERSION: u32 = 2;

/// The name of the one object of every procedural scene (body, `_joint`, `_handle`).
pub const OBJECT: &str = "mechanism";

/// Scene names start with this, followed by `-<seed>` and optionally `-locked` / `-rigid`.
pub const SCENE_PREFIX: &str = "procedural";

/// The forms of a procedural scene name, for error messages.
pub const SCENE_FORMS: [&str; 3] = [
    "procedural-<seed>",
    "procedural-<seed>-locked",
    "procedural-<seed>-rigid",
];

/// What is done to the drawn mechanism, for fault tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// Works as drawn.
    Normal,
    /// The joint is held at 0 (closed) by an equality constraint; its range is kept.
    Locked,
    /// Nothing is articulated: a zero-range joint held at 0, described with limits [0, 0].
    Rigid,
}

impl Variant {
    /// The scene name's suffix (`""`, `"-locked"`, `"-rigid"`).
    pub fn suffix(self) -> &'static str {
        match self {
            Variant::Normal => "",
            Variant::Locked => "-locked",
            Variant::Rigid => "-rigid",
        }
    }
}

/// Which edge of a cabinet door carries its hinge, as seen from the front (the robot's view:
/// left is +y).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HingeSide {
    /// Vertical axis at the left (+y) edge.
    Left,
    /// Vertical axis at the right (−y) edge.
    Right,
    /// Horizontal axis at the bottom edge: a flap that opens downward (oven, dishwasher).
    Below,
}

/// A direction across the front, as seen from the front (left is +y).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    Left,
    Right,
}

/// The kind of mechanism; serialised flat into [`Mechanism`] as `"kind": "cabinet_door",
/// "hinge": "left"` and so on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MechanismKind {
    /// A hinged door panel.
    CabinetDoor { hinge: HingeSide },
    /// A drawer pulled straight out toward the robot (−x).
    Drawer,
    /// A panel on the front track sliding across the front, in front of a fixed panel.
    SlidingDoor { slides: Side },
}

/// Viscous or dry resistance beyond the usual.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointFeel {
    Smooth,
    /// High damping: the force grows with the speed.
    Stiff,
    /// High friction: a break-away force before anything moves.
    Sticky,
}

/// What the joint's spring is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpringRole {
    /// Holds the part shut with a preload and closes it when let go.
    Latch,
    /// Balances part of a flap's weight.
    Counterbalance,
}

/// MuJoCo's joint spring: torque or force `−stiffness · (q − springref)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointSpring {
    pub role: SpringRole,
    /// N m/rad (hinge) or N/m (slide).
    pub stiffness: f64,
    /// Rest position, rad or m; below 0, so the closed part is pressed onto its stop.
    pub springref: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HandleOrientation {
    /// The bar runs along world z.
    Vertical,
    /// The bar runs along world y.
    Horizontal,
}

/// A bar handle on two posts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Handle {
    pub orientation: HandleOrientation,
    pub bar_length_m: f64,
    pub bar_radius_m: f64,
    /// From the panel's front face to the bar's axis.
    pub standoff_m: f64,
    /// World z of the bar's centre, closed.
    pub height_m: f64,
    /// From the bar's centre to the panel's free edge (a door's edge opposite its hinge, a
    /// flap's top edge, a sliding door's trailing edge); `None` for a drawer (centred).
    pub from_free_edge_m: Option<f64>,
    /// The handle site (`mechanism_handle`, on the bar's axis at mid-bar), world, closed.
    pub position_world_m: [f64; 3],
}

/// The static furniture around the mechanism (body `carcass`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Carcass {
    /// World x of its front face (its back is `depth_m` further in +x).
    pub front_x_m: f64,
    /// World y of its centre.
    pub center_y_m: f64,
    pub width_m: f64,
    pub depth_m: f64,
    pub height_m: f64,
}

/// One generated mechanism: everything drawn from its seed, and where it ends up in the
/// world. Serialisable for a trial's record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mechanism {
    /// The scene name that produces it.
    pub scene: String,
    pub seed: u64,
    pub generator_version: u32,
    pub variant: Variant,
    #[serde(flatten)]
    pub kind: MechanismKind,
    /// The object's name in the scene ([`OBJECT`]).
    pub object: String,
    /// The joint's type (also for `rigid`, whose joint does not move).
    pub joint: JointKind,
    /// Of the moving panel (a drawer's front), along the front (y).
    pub width_m: f64,
    /// Of the moving panel (a drawer's front), z.
    pub height_m: f64,
    pub thickness_m: f64,
    /// World z of the moving panel's lower edge, closed.
    pub bottom_m: f64,
    /// A drawer's bin, front to back; `None` for the other kinds.
    pub bin_depth_m: Option<f64>,
    /// The moving part without its handle.
    pub mass_kg: f64,
    /// Joint range, rad or m (`[0, 0]` for `rigid`).
    pub range: [f64; 2],
    /// N m s/rad or N s/m.
    pub damping: f64,
    /// N m or N.
    pub frictionloss: f64,
    /// kg m² or kg.
    pub armature: f64,
    pub spring: Option<JointSpring>,
    pub feel: JointFeel,
    pub handle: Handle,
    /// For a hinge, the handle site's distance from the axis; `None` for a slide.
    pub lever_m: Option<f64>,
    /// Unit; opening is positive motion about or along it.
    pub axis_world: [f64; 3],
    /// A point on the joint's axis, world (MuJoCo's `xanchor`).
    pub anchor_world_m: [f64; 3],
    pub carcass: Carcass,
}

/// The seed and variant a procedural scene name stands for; `Ok(None)` if `scene` is not one
/// (does not start with `procedural`), an error naming the fault if it is malformed.
pub fn parse_scene_name(scene: &str) -> Result<Option<(u64, Variant)>, BackendError> {
    let Some(rest) = scene.strip_prefix(SCENE_PREFIX) else {
        return Ok(None);
    };
    let bad = |reason: String| {
        BackendError::invalid(
            format!("scene `{scene}`"),
            format!("{reason}; procedural scenes are {}", SCENE_FORMS.join(", ")),
        )
    };
    let Some(rest) = rest.strip_prefix('-') else {
        if rest.is_empty() {
            return Err(bad("no seed".into()));
        }
        // `procedurals` and the like are ordinary (unknown) scene names.
        return Ok(None);
    };
    let (seed_text, variant) = match rest.split_once('-') {
        None => (rest, Variant::Normal),
        Some((s, "locked")) => (s, Variant::Locked),
        Some((s, "rigid")) => (s, Variant::Rigid),
        Some((_, v)) => {
            return Err(bad(format!(
                "unknown variant `{v}` (valid variants: locked, rigid)"
            )));
        }
    };
    let seed: u64 = seed_text.parse().map_err(|_| {
        bad(format!(
            "seed `{seed_text}` is not a whole number in 0 … {}",
            u64::MAX
        ))
    })?;
    // One name per mechanism: trial records compare scene names as strings.
    if seed.to_string() != seed_text {
        return Err(bad(format!(
            "seed `{seed_text}` must be written as `{seed}` (no sign, no leading zeros)"
        )));
    }
    Ok(Some((seed, variant)))
}

/// Uniform draws from the seeded generator. The float mapping is ours (53 high bits), so the
/// sequence depends on the generator's algorithm only.
struct Draw(Xoshiro256PlusPlus);

impl Draw {
    fn unit(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Rounded to 1e-4 of its unit, so it prints the same in the JSON and the MJCF; the
    /// bounds are rounded inward first, so the rounded value stays within them.
    fn value(&mut self, lo: f64, hi: f64) -> f64 {
        let (lo, hi) = ((lo * 1e4).ceil() / 1e4, (hi * 1e4).floor() / 1e4);
        round4(self.range(lo, hi))
    }

    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// A latch with chance `p`: a closing spring of `stiffness` whose rest position lies
    /// `beyond` closed (both drawn from their ranges).
    fn latch(&mut self, p: f64, stiffness: [f64; 2], beyond: [f64; 2]) -> Option<JointSpring> {
        self.chance(p).then(|| JointSpring {
            role: SpringRole::Latch,
            stiffness: self.value(stiffness[0], stiffness[1]),
            springref: -self.value(beyond[0], beyond[1]),
        })
    }
}

fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// The carcass's walls, boards and fixed panels: 2 cm thick.
const WALL_M: f64 = 0.02;
/// The carcass front's distance from the start pose, before the draw.
const FRONT_X_M: [f64; 2] = [1.80, 1.95];
/// World x of the back wall's front face.
const BACK_WALL_X_M: f64 = 2.50;
/// The handle band both Cody's hook and PR2's gripper reach.
pub const HANDLE_HEIGHT_M: [f64; 2] = [0.55, 1.15];
/// Posts sit this far inside the bar's ends.
const POST_INSET_M: f64 = 0.015;
const POST_RADIUS_M: f64 = 0.007;
const G_M_S2: f64 = 9.81;

impl Mechanism {
    /// The mechanism `seed` draws, with `variant` applied (which changes no draw).
    pub fn generate(seed: u64, variant: Variant) -> Mechanism {
        let mut r = Draw(Xoshiro256PlusPlus::seed_from_u64(seed));
        let u = r.unit();
        let kind = if u < 0.20 {
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Left,
            }
        } else if u < 0.40 {
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Right,
            }
        } else if u < 0.55 {
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Below,
            }
        } else if u < 0.80 {
            MechanismKind::Drawer
        } else {
            MechanismKind::SlidingDoor {
                slides: if r.chance(0.5) {
                    Side::Left
                } else {
                    Side::Right
                },
            }
        };
        let thickness_m = r.value(0.016, 0.025);
        let bar_radius_m = r.value(0.009, 0.013);
        let standoff_m = r.value(0.035, 0.070);
        let feel_u = r.unit();
        let feel = if feel_u < 0.6 {
            JointFeel::Smooth
        } else if feel_u < 0.8 {
            JointFeel::Stiff
        } else {
            JointFeel::Sticky
        };
        let panel_density = r.range(450.0, 850.0);
        let [h_lo, h_hi] = HANDLE_HEIGHT_M;

        // Per kind: panel size, handle on it (local z of the bar centre `rel`), lower edge
        // placed so the handle lands in the reachable band, then the joint.
        let (width_m, height_m, bottom_m, depth_m, bin_depth_m);
        let (orientation, bar_length_m, rel_z, from_free_edge_m);
        let (range_hi, mut damping, mut frictionloss, spring);
        match kind {
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Left | HingeSide::Right,
            } => {
                width_m = r.value(0.35, 0.60);
                height_m = r.value(0.40, 0.90);
                depth_m = r.value(0.35, 0.60);
                bin_depth_m = None;
                if r.chance(0.75) {
                    orientation = HandleOrientation::Vertical;
                    bar_length_m = r.value(0.12, (height_m - 0.10).min(0.35));
                    rel_z = r.value(
                        bar_length_m / 2.0 + 0.03,
                        height_m - bar_length_m / 2.0 - 0.03,
                    );
                    from_free_edge_m = Some(r.value(0.04, 0.09));
                } else {
                    orientation = HandleOrientation::Horizontal;
                    bar_length_m = r.value(0.12, (width_m - 0.12).min(0.30));
                    rel_z = r.value(0.06, height_m - 0.06);
                    from_free_edge_m = Some(round4(bar_length_m / 2.0 + r.range(0.03, 0.06)));
                }
                bottom_m = r.value((h_lo - rel_z).max(0.08), (h_hi - rel_z).min(0.70));
                range_hi = r.value(1.5, 2.1);
                damping = r.value(0.3, 1.5);
                frictionloss = r.value(0.1, 0.6);
                spring = r.latch(0.3, [0.5, 1.5], [0.1, 0.3]);
            }
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Below,
            } => {
                width_m = r.value(0.40, 0.70);
                height_m = r.value(0.30, 0.60);
                depth_m = r.value(0.35, 0.60);
                bin_depth_m = None;
                orientation = HandleOrientation::Horizontal;
                bar_length_m = r.value(0.15, (width_m - 0.10).min(0.45));
                let e = r.value(0.04, 0.08);
                from_free_edge_m = Some(e);
                rel_z = round4(height_m - e);
                bottom_m = r.value((h_lo - rel_z).max(0.12), (h_hi - rel_z).min(0.80));
                range_hi = r.value(1.2, std::f64::consts::FRAC_PI_2);
                damping = r.value(1.0, 3.0);
                frictionloss = r.value(0.5, 2.0);
                let share = r.range(0.35, 0.55);
                let springref = -r.value(0.03, 0.08);
                let mass = round4(panel_density * width_m * height_m * thickness_m);
                spring = Some(JointSpring {
                    role: SpringRole::Counterbalance,
                    stiffness: round4(share * mass * G_M_S2 * height_m / 2.0),
                    springref,
                });
            }
            MechanismKind::Drawer => {
                width_m = r.value(0.35, 0.80);
                height_m = r.value(0.12, 0.30);
                let bin = r.value(0.40, 0.55);
                bin_depth_m = Some(bin);
                depth_m = round4(bin + r.range(0.05, 0.10));
                orientation = HandleOrientation::Horizontal;
                bar_length_m = r.value(0.10, (width_m - 0.10).min(0.40));
                rel_z = r.value(0.4 * height_m, 0.6 * height_m);
                from_free_edge_m = None;
                bottom_m = r.value((h_lo - rel_z).max(0.10), (h_hi - rel_z).min(1.05));
                range_hi = r.value(0.35, (bin - 0.05).min(0.5));
                damping = r.value(3.0, 12.0);
                frictionloss = r.value(0.5, 3.0);
                spring = r.latch(0.3, [8.0, 20.0], [0.05, 0.15]);
            }
            MechanismKind::SlidingDoor { .. } => {
                width_m = r.value(0.45, 0.70);
                height_m = r.value(0.50, 1.30);
                depth_m = r.value(0.35, 0.50);
                bin_depth_m = None;
                orientation = HandleOrientation::Vertical;
                bar_length_m = r.value(0.12, (height_m - 0.10).min(0.35));
                rel_z = r.value(
                    bar_length_m / 2.0 + 0.03,
                    (height_m - bar_length_m / 2.0 - 0.03).min(h_hi - 0.03),
                );
                from_free_edge_m = Some(r.value(0.04, 0.08));
                bottom_m = r.value((h_lo - rel_z).max(0.03), (h_hi - rel_z).min(0.50));
                range_hi = r.value(0.35, width_m - 0.06);
                damping = r.value(3.0, 10.0);
                frictionloss = r.value(1.0, 3.0);
                spring = None;
            }
        }
        let joint = match kind {
            MechanismKind::CabinetDoor { .. } => JointKind::Revolute,
            _ => JointKind::Prismatic,
        };
        let mass_kg = match kind {
            MechanismKind::Drawer => r.value(1.5, 6.0),
            _ => round4(panel_density * width_m * height_m * thickness_m),
        };

        // Placement and the geometry that follows from it.
        // Deep carcasses stand further forward, clear of the back wall.
        let front_x_m = r.value(
            FRONT_X_M[0],
            FRONT_X_M[1].min(BACK_WALL_X_M - 0.02 - depth_m),
        );
        let center_y_m = r.value(-0.3, 0.3);
        let carcass_width_m = match kind {
            // Two panels of the door's width, overlapping by 2 cm in the middle.
            MechanismKind::SlidingDoor { .. } => round4(2.0 * width_m - 0.02),
            // Overlay fronts: 2 mm gaps at the sides.
            _ => round4(width_m + 0.004),
        };
        let carcass_height_m = match kind {
            // Top board above the panels' tracks.
            MechanismKind::SlidingDoor { .. } => round4(bottom_m + height_m + 0.02),
            _ => round4(bottom_m + height_m),
        };
        let carcass = Carcass {
            front_x_m,
            center_y_m,
            width_m: carcass_width_m,
            depth_m,
            height_m: carcass_height_m,
        };
        let geo = Geometry::new(kind, &carcass, width_m, thickness_m, bottom_m);
        let handle_local = Geometry::handle_local(
            kind,
            width_m,
            thickness_m,
            standoff_m,
            rel_z,
            from_free_edge_m.unwrap_or(0.0),
        );
        let position_world_m = add(geo.body_world, handle_local).map(round4);
        let lever_m = (joint == JointKind::Revolute).then(|| {
            // Distance of the handle from the axis: the component of the offset across it.
            let d = handle_local;
            let a = geo.axis;
            let along = d[0] * a[0] + d[1] * a[1] + d[2] * a[2];
            let sq = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - along * along;
            sq.max(0.0).sqrt()
        });

        // Stiff and sticky are defined by what the robot feels at the handle.
        let lever_sq = lever_m.map_or(1.0, |l| l * l);
        let lever = lever_m.unwrap_or(1.0);
        let feel_scale = r.unit();
        match feel {
            JointFeel::Smooth => {}
            JointFeel::Stiff => damping = round4((20.0 + 30.0 * feel_scale) * lever_sq),
            JointFeel::Sticky => frictionloss = round4((8.0 + 12.0 * feel_scale) * lever),
        }
        let armature = if joint == JointKind::Revolute {
            0.01
        } else {
            0.05
        };
        let range = match variant {
            Variant::Rigid => [0.0, 0.0],
            Variant::Normal | Variant::Locked => [0.0, range_hi],
        };
        Mechanism {
            scene: format!("{SCENE_PREFIX}-{seed}{}", variant.suffix()),
            seed,
            generator_version: GENERATOR_VERSION,
            variant,
            kind,
            object: OBJECT.to_string(),
            joint,
            width_m,
            height_m,
            thickness_m,
            bottom_m,
            bin_depth_m,
            mass_kg,
            range,
            damping,
            frictionloss,
            armature,
            spring,
            feel,
            handle: Handle {
                orientation,
                bar_length_m,
                bar_radius_m,
                standoff_m,
                height_m: position_world_m[2],
                from_free_edge_m,
                position_world_m,
            },
            lever_m,
            axis_world: geo.axis,
            anchor_world_m: geo.body_world,
            carcass,
        }
    }

    /// The scene's MJCF document: floor, back wall, lights, the carcass and the mechanism.
    pub fn scene_xml(&self) -> String {
        let mut x = String::with_capacity(8 * 1024);
        let c = &self.carcass;
        let (d2, w2, hc) = (c.depth_m / 2.0, c.width_m / 2.0, c.height_m);
        let geo = Geometry::new(self.kind, c, self.width_m, self.thickness_m, self.bottom_m);
        let palette = Palette::of(self.seed);
        let _ = write!(
            x,
            r#"<mujoco model="{scene}">
  <compiler angle="radian" autolimits="true"/>
  <!-- Same global options as every robot and scene file (models/README.md). -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic"/>
  <size memory="64M"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="2048"/>
  </visual>
  <default>
    <default class="procedural">
      <!-- Scene geoms: contype 1 / conaffinity 3, as the kitchen's. -->
      <geom contype="1" conaffinity="3" condim="3" friction="0.8 0.005 0.0001"/>
      <site group="3" size="0.01" rgba="0 1 0 1"/>
      <default class="procedural_body"><geom rgba="{body_rgba}" density="600"/></default>
      <default class="procedural_panel"><geom rgba="{panel_rgba}"/></default>
      <default class="procedural_handle"><geom rgba="0.55 0.55 0.58 1" density="2000" friction="1 0.01 0.001"/></default>
    </default>
  </default>
  <asset>
    <texture name="procedural_floor_tex" type="2d" builtin="checker" width="512" height="512" rgb1="0.55 0.5 0.45" rgb2="0.45 0.4 0.36"/>
    <material name="procedural_floor_mat" texture="procedural_floor_tex" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light name="procedural_sun" directional="true" pos="0 0 4" dir="0.3 0.2 -1" diffuse="0.7 0.7 0.7"/>
    <light name="procedural_fill" pos="0 0 3" dir="0 0 -1" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" class="procedural" type="plane" size="6 6 0.05" material="procedural_floor_mat"/>
    <geom name="back_wall" class="procedural" type="box" pos="{wall_x} 0 1.25" size="0.05 3.0 1.25" rgba="0.95 0.95 0.93 1"/>
    <!-- {summary} -->
    <body name="carcass" childclass="procedural" pos="{cx} {cy} 0">
"#,
            scene = self.scene,
            body_rgba = palette.body,
            panel_rgba = palette.panel,
            wall_x = f(BACK_WALL_X_M + 0.05),
            summary = self.summary(),
            cx = f(c.front_x_m + d2),
            cy = f(c.center_y_m),
        );
        let boxg = |x: &mut String, name: &str, class: &str, pos: [f64; 3], size: [f64; 3]| {
            let _ = writeln!(
                x,
                r#"      <geom name="{name}" class="{class}" type="box" pos="{}" size="{}"/>"#,
                v3(pos),
                v3(size)
            );
        };
        let t = WALL_M / 2.0;
        let zb = self.bottom_m;
        boxg(
            &mut x,
            "carcass_side_l",
            "procedural_body",
            [0.0, w2 - t, hc / 2.0],
            [d2, t, hc / 2.0],
        );
        boxg(
            &mut x,
            "carcass_side_r",
            "procedural_body",
            [0.0, -(w2 - t), hc / 2.0],
            [d2, t, hc / 2.0],
        );
        boxg(
            &mut x,
            "carcass_back",
            "procedural_body",
            [d2 - t, 0.0, hc / 2.0],
            [t, w2 - WALL_M, hc / 2.0],
        );
        boxg(
            &mut x,
            "carcass_top",
            "procedural_body",
            [0.0, 0.0, hc - t],
            [d2, w2 - WALL_M, t],
        );
        // The bottom board sits behind the moving part's lower edge; below it a front apron
        // closes the carcass down to the floor.
        boxg(
            &mut x,
            "carcass_bottom",
            "procedural_body",
            [0.0, 0.0, zb + t],
            [d2, w2 - WALL_M, t],
        );
        if zb > 0.01 {
            boxg(
                &mut x,
                "carcass_apron",
                "procedural_body",
                [-d2 + t, 0.0, zb / 2.0],
                [t, w2 - WALL_M, zb / 2.0],
            );
        }
        if let MechanismKind::SlidingDoor { slides } = self.kind {
            // The fixed panel on the rear track covers the half the door slides over.
            let y = match slides {
                Side::Left => w2 - self.width_m / 2.0,
                Side::Right => -(w2 - self.width_m / 2.0),
            };
            boxg(
                &mut x,
                "carcass_fixed_panel",
                "procedural_panel",
                [-d2 - t, y, zb + self.height_m / 2.0],
                [t, self.width_m / 2.0, self.height_m / 2.0],
            );
        }
        self.write_moving_body(&mut x, &geo);
        let _ = write!(
            x,
            r#"    </body>
  </worldbody>
  <contact>
    <!-- The moving part touches its carcass only through its joint limits. -->
    <exclude body1="carcass" body2="{OBJECT}"/>
  </contact>
"#
        );
        if self.variant != Variant::Normal {
            let _ = write!(
                x,
                r#"  <equality>
    <!-- {what}: the joint is held at 0 by a stiff constraint (4 ms, twice the timestep). -->
    <joint name="{OBJECT}_lock" joint1="{OBJECT}_joint" polycoef="0 0 0 0 0" solref="0.004 1"/>
  </equality>
"#,
                what = match self.variant {
                    Variant::Locked => "Locked",
                    _ => "Rigid",
                }
            );
        }
        x.push_str("</mujoco>\n");
        x
    }

    fn write_moving_body(&self, x: &mut String, geo: &Geometry) {
        let (w, h, th) = (self.width_m, self.height_m, self.thickness_m);
        let body_local = sub(geo.body_world, geo.carcass_world);
        let joint_type = match self.joint {
            JointKind::Revolute => "hinge",
            JointKind::Prismatic => "slide",
        };
        let spring = self.spring.map_or(String::new(), |s| {
            format!(
                r#" stiffness="{}" springref="{}""#,
                f(s.stiffness),
                f(s.springref)
            )
        });
        // Every geom of the moving part (the handle's aside) shares one density, so the part
        // weighs `mass_kg` whatever its shape.
        let mut parts: Vec<(&str, [f64; 3], [f64; 3])> = Vec::new();
        let panel_center = match self.kind {
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Left,
            } => [0.0, -w / 2.0, h / 2.0],
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Right,
            } => [0.0, w / 2.0, h / 2.0],
            _ => [0.0, 0.0, h / 2.0],
        };
        let front_name = if self.kind == MechanismKind::Drawer {
            "front"
        } else {
            "panel"
        };
        parts.push((front_name, panel_center, [th / 2.0, w / 2.0, h / 2.0]));
        if let Some(bin) = self.bin_depth_m {
            // Bin: 12 mm boards, 3 cm narrower than the front on each side, standing on the
            // carcass's bottom board.
            let (bw2, wall, bh) = (w / 2.0 - 0.03, 0.006, (h - 0.04).max(0.06));
            let x0 = th / 2.0;
            parts.push((
                "bin_bottom",
                [x0 + bin / 2.0, 0.0, WALL_M + wall],
                [bin / 2.0, bw2, wall],
            ));
            parts.push((
                "bin_back",
                [x0 + bin - wall, 0.0, WALL_M + bh / 2.0],
                [wall, bw2 - 2.0 * wall, bh / 2.0],
            ));
            for (name, y) in [("bin_l", bw2 - wall), ("bin_r", -(bw2 - wall))] {
                parts.push((
                    name,
                    [x0 + bin / 2.0, y, WALL_M + bh / 2.0],
                    [bin / 2.0, wall, bh / 2.0],
                ));
            }
        }
        let volume: f64 = parts.iter().map(|(_, _, s)| 8.0 * s[0] * s[1] * s[2]).sum();
        let density = self.mass_kg / volume;
        let _ = writeln!(
            x,
            r#"      <body name="{OBJECT}" pos="{}">"#,
            v3(body_local)
        );
        let _ = writeln!(
            x,
            r#"        <joint name="{OBJECT}_joint" type="{joint_type}" axis="{}" range="{} {}" damping="{}" frictionloss="{}" armature="{}"{spring}/>"#,
            v3(geo.axis_local),
            f(self.range[0]),
            f(self.range[1]),
            f(self.damping),
            f(self.frictionloss),
            f(self.armature),
        );
        for (name, pos, size) in &parts {
            let _ = writeln!(
                x,
                r#"        <geom name="{OBJECT}_{name}" class="procedural_panel" type="box" pos="{}" size="{}" density="{density}"/>"#,
                v3(*pos),
                v3(*size)
            );
        }
        let hl = &self.handle;
        let site = sub(hl.position_world_m, geo.body_world);
        let along = match hl.orientation {
            HandleOrientation::Vertical => [0.0, 0.0, 1.0],
            HandleOrientation::Horizontal => [0.0, 1.0, 0.0],
        };
        let half = hl.bar_length_m / 2.0;
        let _ = writeln!(
            x,
            r#"        <geom name="{OBJECT}_handle_bar" class="procedural_handle" type="capsule" fromto="{} {}" size="{}"/>"#,
            v3(add(site, scale(along, -half))),
            v3(add(site, scale(along, half))),
            f(hl.bar_radius_m)
        );
        for (i, s) in [-1.0, 1.0].into_iter().enumerate() {
            let at = add(site, scale(along, s * (half - POST_INSET_M)));
            let mut face = at;
            face[0] = -th / 2.0;
            let _ = writeln!(
                x,
                r#"        <geom name="{OBJECT}_handle_post{i}" class="procedural_handle" type="capsule" fromto="{} {}" size="{POST_RADIUS_M}"/>"#,
                v3(at),
                v3(face)
            );
        }
        // Site frame (models/README.md): x into the object, y across the bar, z along it.
        let quat = match hl.orientation {
            HandleOrientation::Vertical => String::new(),
            HandleOrientation::Horizontal => r#" quat="0.707106781 0.707106781 0 0""#.into(),
        };
        let _ = writeln!(
            x,
            r#"        <site name="{OBJECT}_handle" pos="{}"{quat}/>"#,
            v3(site)
        );
        x.push_str("      </body>\n");
    }

    /// One line for the MJCF comment and logs.
    pub fn summary(&self) -> String {
        let kind = match self.kind {
            MechanismKind::CabinetDoor { hinge } => format!("cabinet door hinged {hinge:?}"),
            MechanismKind::Drawer => "drawer".into(),
            MechanismKind::SlidingDoor { slides } => format!("sliding door sliding {slides:?}"),
        }
        .to_lowercase();
        let unit = if self.joint == JointKind::Revolute {
            "rad"
        } else {
            "m"
        };
        format!(
            "{}: {kind}, {:.3} x {:.3} m, {:.2} kg, range {:.3} {unit}, {:?}{}{}, handle at {:.3} m",
            self.scene,
            self.width_m,
            self.height_m,
            self.mass_kg,
            self.range[1],
            self.feel,
            self.spring
                .map_or(String::new(), |s| format!(", {:?} spring", s.role)),
            match self.variant {
                Variant::Normal => "",
                Variant::Locked => ", locked",
                Variant::Rigid => ", rigid",
            },
            self.handle.height_m
        )
        .to_lowercase()
    }
}

/// Where the carcass and the moving body are and how the joint is oriented; shared by the
/// draw (world positions in [`Mechanism`]) and the MJCF writer, so the two agree.
struct Geometry {
    carcass_world: [f64; 3],
    /// The moving body's origin (on the joint axis), world.
    body_world: [f64; 3],
    axis: [f64; 3],
    /// The joint axis in the body frame (= world: bodies are not rotated).
    axis_local: [f64; 3],
}

impl Geometry {
    fn new(
        kind: MechanismKind,
        carcass: &Carcass,
        width_m: f64,
        thickness_m: f64,
        bottom_m: f64,
    ) -> Geometry {
        let (front_x_m, center_y_m) = (carcass.front_x_m, carcass.center_y_m);
        let carcass_world = [front_x_m + carcass.depth_m / 2.0, center_y_m, 0.0];
        let w2 = carcass.width_m / 2.0;
        // Fronts overlay the carcass: the panel's back face on the carcass's front face.
        let x_panel = front_x_m - thickness_m / 2.0;
        let (body, axis) = match kind {
            // Axis through the panel's mid-plane at the hinge edge (as the kitchen's doors):
            // `-z` at the left edge and `+z` at the right edge both swing the free edge to −x.
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Left,
            } => (
                [x_panel, center_y_m + w2 - 0.002, bottom_m],
                [0.0, 0.0, -1.0],
            ),
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Right,
            } => (
                [x_panel, center_y_m - (w2 - 0.002), bottom_m],
                [0.0, 0.0, 1.0],
            ),
            // `-y` at the bottom edge tips the top toward the robot.
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Below,
            } => ([x_panel, center_y_m, bottom_m], [0.0, -1.0, 0.0]),
            MechanismKind::Drawer => ([x_panel, center_y_m, bottom_m], [-1.0, 0.0, 0.0]),
            // Front track, 4 mm in front of the fixed panel; the door starts over the half
            // away from where it slides to.
            MechanismKind::SlidingDoor { slides } => {
                let x = front_x_m - WALL_M - 0.004 - thickness_m / 2.0;
                let y = w2 - width_m / 2.0;
                match slides {
                    Side::Left => ([x, center_y_m - y, bottom_m], [0.0, 1.0, 0.0]),
                    Side::Right => ([x, center_y_m + y, bottom_m], [0.0, -1.0, 0.0]),
                }
            }
        };
        Geometry {
            carcass_world,
            body_world: body.map(round4),
            axis,
            axis_local: axis,
        }
    }

    /// The handle site in the moving body's frame.
    fn handle_local(
        kind: MechanismKind,
        width_m: f64,
        thickness_m: f64,
        standoff_m: f64,
        rel_z: f64,
        from_free_edge_m: f64,
    ) -> [f64; 3] {
        let x = -thickness_m / 2.0 - standoff_m;
        let y = match kind {
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Left,
            } => -(width_m - from_free_edge_m),
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Right,
            } => width_m - from_free_edge_m,
            MechanismKind::CabinetDoor {
                hinge: HingeSide::Below,
            }
            | MechanismKind::Drawer => 0.0,
            // The trailing edge is the one the opening appears at, opposite the slide.
            MechanismKind::SlidingDoor { slides: Side::Left } => {
                -(width_m / 2.0 - from_free_edge_m)
            }
            MechanismKind::SlidingDoor {
                slides: Side::Right,
            } => width_m / 2.0 - from_free_edge_m,
        };
        [x, y, rel_z].map(round4)
    }
}

struct Palette {
    body: &'static str,
    panel: &'static str,
}

impl Palette {
    /// Colours only: drawn from their own stream so they never shift a physical parameter.
    fn of(seed: u64) -> Palette {
        const BODIES: [&str; 3] = ["0.92 0.9 0.85 1", "0.85 0.86 0.88 1", "0.35 0.33 0.32 1"];
        const PANELS: [&str; 4] = [
            "0.75 0.6 0.42 1",
            "0.9 0.9 0.88 1",
            "0.45 0.52 0.6 1",
            "0.6 0.35 0.3 1",
        ];
        let mut r = Draw(Xoshiro256PlusPlus::seed_from_u64(
            seed ^ 0x636f_6c6f_7572_7321,
        ));
        Palette {
            body: BODIES[(r.unit() * BODIES.len() as f64) as usize % BODIES.len()],
            panel: PANELS[(r.unit() * PANELS.len() as f64) as usize % PANELS.len()],
        }
    }
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// A number for the MJCF: at most 6 decimals (sub-micrometre), no trailing zeros.
fn f(x: f64) -> String {
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

fn v3(v: [f64; 3]) -> String {
    format!("{} {} {}", f(v[0]), f(v[1]), f(v[2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_or_say_what_is_wrong() {
        assert_eq!(parse_scene_name("kitchen").unwrap(), None);
        assert_eq!(parse_scene_name("procedurals").unwrap(), None);
        assert_eq!(
            parse_scene_name("procedural-0").unwrap(),
            Some((0, Variant::Normal))
        );
        assert_eq!(
            parse_scene_name("procedural-18446744073709551615-rigid").unwrap(),
            Some((u64::MAX, Variant::Rigid))
        );
        assert_eq!(
            parse_scene_name("procedural-42-locked").unwrap(),
            Some((42, Variant::Locked))
        );
        for (bad, says) in [
            ("procedural", "no seed"),
            ("procedural-", "seed ``"),
            ("procedural-x", "seed `x`"),
            ("procedural-1-foo", "unknown variant `foo`"),
            (
                "procedural-1-locked-rigid",
                "unknown variant `locked-rigid`",
            ),
            ("procedural-007", "written as `7`"),
            ("procedural-+7", "written as `7`"),
            ("procedural-18446744073709551616", "not a whole number"),
        ] {
            let e = parse_scene_name(bad).unwrap_err();
            let msg = e.to_string();
            assert!(matches!(e, BackendError::InvalidArgument { .. }), "{bad}");
            assert!(msg.contains(says), "{bad}: {msg}");
            assert!(msg.contains("procedural-<seed>-locked"), "{bad}: {msg}");
        }
    }

    #[test]
    fn numbers_print_short() {
        assert_eq!(f(0.1 + 0.2), "0.3");
        assert_eq!(f(-0.0), "0");
        assert_eq!(f(2.0), "2");
        assert_eq!(f(-1.25), "-1.25");
    }
}
