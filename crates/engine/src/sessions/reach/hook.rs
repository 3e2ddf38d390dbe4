//! Hooking a bar with a J hook (Cody's `r_hook_tip`): the bar crosses the hook's plane and
//! enters the cradle over the lip, so the tool passes beside the bar, slides under it and
//! rises into it. Base placements, sides and shaft tilts are searched until the arm's own
//! chain solves every pose on the way.

use mantis_math::IkTarget;
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::arm::{ArmModel, shift, solve};
use super::geometry;
use super::plan::{PRE_GRASP_BACK_OFF_M, Plan, retract_back_offs};
use super::report::Approach;
use crate::motion::world_from_planar_base;

/// Where the bar sits relative to the hook's cradle before it drops in: this far towards
/// the wrist (above the lip's top, clear of the crank), metres.
const HOOK_ABOVE_LIP_M: [f64; 2] = [0.045, 0.035];
/// Sideways clearance of the lip from the bar before the hook slides under it, metres.
const HOOK_LIP_CLEAR_M: f64 = 0.07;
/// Shaft tilts towards the panel to try, radians: 0 lays the shaft along the panel (the lip
/// then needs the least room behind the bar), larger angles keep the forearm off the panel.
const HOOK_TILTS_RAD: [f64; 7] = [0.785, 1.047, 0.262, 0.12, 0.0, 0.524, 1.309];
/// Hook plans tried per object (each a different base, side or tilt).
pub(crate) const HOOK_ATTEMPTS: usize = 4;
/// The cradle's way in keeps this far from every other handle bar, metres: the double doors
/// of a cabinet hold their bars 9 cm apart, and a hook slid under the bar from the
/// neighbour's side lands on the neighbour once perception and odometry are a few
/// centimetres off. Plans that come closer are tried only after all that keep clear.
const HOOK_NEIGHBOUR_CLEAR_M: f64 = 0.07;
/// How far a corrected waypoint may stay from its pose (metres, radians).
const VIA_TOLERANCE_M: f64 = 0.005;
const VIA_TOLERANCE_RAD: f64 = 0.05;
/// Half the length of a handle bar as far as [`HOOK_NEIGHBOUR_CLEAR_M`] is concerned, metres.
const BAR_HALF_LENGTH_M: f64 = 0.2;

/// Another handle near the one hooked: its bar's centre and axis (world).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Neighbour {
    pub centre: Point3<f64>,
    pub axis: Option<Vector3<f64>>,
}

impl Neighbour {
    /// Distance from `p` to the bar: to its segment when the bar's axis is known, else to
    /// its centre.
    fn distance(&self, p: &Point3<f64>) -> f64 {
        let d = p - self.centre;
        match self.axis.and_then(|a| a.try_normalize(1e-9)) {
            Some(a) => {
                let along = d.dot(&a).clamp(-BAR_HALF_LENGTH_M, BAR_HALF_LENGTH_M);
                (d - a * along).norm()
            }
            None => d.norm(),
        }
    }
}

/// Whether the cradle's way in (beside the bar, under it) keeps clear of every neighbour.
fn clear_of(neighbours: &[Neighbour], vias: &[Isometry3<f64>; 2]) -> bool {
    vias.iter().all(|v| {
        let p = Point3::from(v.translation.vector);
        neighbours
            .iter()
            .all(|n| n.distance(&p) >= HOOK_NEIGHBOUR_CLEAR_M)
    })
}

/// A way in whose sideways move runs along the part's opening motion within this angle's
/// cosine drags it.
const DRAG_MIN_COS: f64 = 0.5;

/// Whether a hook going in to `touch` drags the part open on its way: beside the bar the
/// hook slides sideways (along its z, lip first) under it, and a tilted hook's lip rubs the
/// panel as it passes between bar and panel (a J hook at 45° needs more room behind a bar
/// than the 4 cm a kitchen's handles leave). Along a sliding door's opening that pushes
/// the bar ahead of the lip; against it, the door sits on its closed stop.
fn drags_open(opening: Option<Vector3<f64>>, touch: &Isometry3<f64>) -> bool {
    opening.is_some_and(|o| (touch.rotation * Vector3::z()).dot(&o) > DRAG_MIN_COS * o.norm())
}

/// A hook's way onto a bar: pre-grasp, the two waypoints (beside the bar, under it), touch.
type HookPoses = (Isometry3<f64>, [Isometry3<f64>; 2], Isometry3<f64>);

/// World poses of a hook's tool frame (`r_hook_tip`: x along the shaft, z from shaft to
/// lip, origin in the cradle) that hook a bar along `bar` on a panel facing away from
/// `into`: returns (pre-grasp, [beside the bar, under it], touch). The bar lies along the
/// tool's y, so it crosses the hook's plane; the lip passes between bar and panel.
fn hook_poses(
    handle: &Point3<f64>,
    into: &Vector3<f64>,
    bar: &Vector3<f64>,
    tilt_rad: f64,
    above_lip_m: f64,
) -> Option<HookPoses> {
    // The bar and the approach must be perpendicular for the hook's plane to exist.
    let into = (into - bar * bar.dot(into)).try_normalize(1e-6)?;
    let along_panel = bar.cross(&into);
    let x = along_panel * tilt_rad.cos() + into * tilt_rad.sin();
    let y = *bar;
    let z = x.cross(&y);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[x, y, z]));
    let at = |p: Vector3<f64>| Isometry3::from_parts(Translation3::from(p), rot);
    let touch = handle.coords;
    let under = touch + x * above_lip_m;
    let beside = under - z * HOOK_LIP_CLEAR_M;
    let pre = beside - into * PRE_GRASP_BACK_OFF_M;
    Some((at(pre), [at(beside), at(under)], at(touch)))
}

/// Base placements and hook orientations for a hook arm, first plan whose pre-grasp,
/// waypoints and touch all solve on the arm's own chain.
#[allow(
    clippy::too_many_arguments,
    reason = "the placement search's grid and the arm's state, each used once"
)]
pub(super) fn plan_hook(
    arm: &ArmModel,
    q_home: &[f64],
    base_link_offset: &Isometry3<f64>,
    handle_p: &Point3<f64>,
    outward: &Vector3<f64>,
    bar: &Vector3<f64>,
    aheads: &[f64],
    laterals: &[f64],
    opening: Option<Vector3<f64>>,
    neighbours: &[Neighbour],
    skip: usize,
    seed: u64,
) -> Option<Plan> {
    let into = -outward;
    let mut best: Option<Plan> = None;
    let mut feasible = 0;
    // First every way in that keeps clear of the other handles and does not drag the part
    // open, then those clear of the handles only, then the rest.
    for pass in 0..3 {
        for &ahead in aheads {
            for &left in laterals {
                let base = geometry::base_pose_facing(handle_p, outward, ahead, left);
                let world_from_base = world_from_planar_base(&base) * base_link_offset;
                let inv = world_from_base.inverse();
                let shoulder =
                    world_from_base * Point3::from(arm.chain.fk_all(q_home)[0].translation.vector);
                // The shaft points away from the shoulder first: the wrist then stays on the
                // robot's side of the bar.
                let mut signs = [1.0, -1.0];
                if let Some((_, _, t)) =
                    hook_poses(handle_p, &into, bar, HOOK_TILTS_RAD[0], HOOK_ABOVE_LIP_M[0])
                {
                    let x = t.rotation * Vector3::x();
                    if x.dot(&(handle_p - shoulder)) < 0.0 {
                        signs = [-1.0, 1.0];
                    }
                }
                for sign in signs {
                    for (&tilt, &above) in HOOK_TILTS_RAD
                        .iter()
                        .flat_map(|t| HOOK_ABOVE_LIP_M.iter().map(move |a| (t, a)))
                    {
                        let Some((pre, vias, touch)) =
                            hook_poses(handle_p, &into, &(bar * sign), tilt, above)
                        else {
                            continue;
                        };
                        let pass_of =
                            match (clear_of(neighbours, &vias), drags_open(opening, &touch)) {
                                (true, false) => 0,
                                (true, true) => 1,
                                (false, _) => 2,
                            };
                        if pass_of != pass {
                            continue;
                        }
                        let Ok(pre_sol) =
                            solve(&arm.chain, &IkTarget::Pose(inv * pre), q_home, seed)
                        else {
                            continue;
                        };
                        let mut q = pre_sol.q.clone();
                        let mut q_via = Vec::new();
                        let via_targets: Vec<IkTarget> =
                            vias.iter().map(|v| IkTarget::Pose(inv * v)).collect();
                        let mut ok = true;
                        for via in &via_targets {
                            if let Ok(s) = solve(&arm.chain, via, &q, seed) {
                                q.clone_from(&s.q);
                                q_via.push(s.q);
                            } else {
                                ok = false;
                                break;
                            }
                        }
                        if !ok {
                            continue;
                        }
                        let q_retract = retract_back_offs(ahead, 0.0)
                            .find_map(|back| {
                                let mut w_r = pre;
                                w_r.translation.vector -= into * back;
                                solve(&arm.chain, &IkTarget::Pose(inv * w_r), &pre_sol.q, seed).ok()
                            })
                            .map_or_else(|| pre_sol.q.clone(), |s| s.q);
                        let target = IkTarget::Pose(inv * touch);
                        let (touch_q, err, solved) = match solve(&arm.chain, &target, &q, seed) {
                            Ok(t) => (t.q, t.pos_error_m, true),
                            Err(t) => (t.q, t.pos_error_m, false),
                        };
                        let plan = Plan {
                            arm: arm.arm.clone(),
                            base,
                            world_from_base,
                            approach: Approach::Hook,
                            q_retract,
                            q_pre: pre_sol.q,
                            q_via,
                            via_targets,
                            q_touch: touch_q,
                            target,
                            ik_pos_error_m: err,
                        };
                        if solved {
                            if feasible == skip {
                                return Some(plan);
                            }
                            feasible += 1;
                            continue;
                        }
                        if best.as_ref().is_none_or(|b| err < b.ik_pos_error_m) {
                            best = Some(plan);
                        }
                    }
                }
            }
        }
    }
    // The closest unsolved plan is offered once, as a last resort.
    if feasible == skip { best } else { None }
}

/// The way in from the pre-grasp (waypoints and touch) moved by `by` (base frame): the
/// waypoints' and the touch's solutions, each seeded from the one before; `None` when one
/// of them does not solve, and the plan's way in stays.
pub(crate) fn shifted_way_in(
    arm: &ArmModel,
    plan: &Plan,
    by: &Vector3<f64>,
    seed: u64,
) -> Option<(Vec<Vec<f64>>, Vec<f64>, IkTarget)> {
    let mut q = plan.q_pre.clone();
    let mut q_via = Vec::with_capacity(plan.via_targets.len());
    for via in &plan.via_targets {
        q = match solve(&arm.chain, &shift(via, by), &q, seed) {
            Ok(s) => s.q,
            // The way in has a centimetre or two to spare: a waypoint the arm misses by a
            // few millimetres still takes the lip past the bar.
            Err(s)
                if s.pos_error_m <= VIA_TOLERANCE_M && s.orient_error_rad <= VIA_TOLERANCE_RAD =>
            {
                s.q
            }
            Err(_) => return None,
        };
        q_via.push(q.clone());
    }
    let target = shift(&plan.target, by);
    let touch = solve(&arm.chain, &target, &q, seed).ok()?;
    Some((q_via, touch.q, target))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
        Isometry3::translation(x, y, z)
    }

    #[test]
    fn a_way_in_that_slides_along_the_opening_drags_the_part() {
        // A standing bar on a panel facing -x, the robot in front: the hook's plane is
        // horizontal and its sideways slide (tool z) runs along the panel, one way or the
        // other with the bar's sign.
        let handle = Point3::new(1.7, -0.5, 1.0);
        let into = Vector3::x();
        let (_, _, touch) = hook_poses(&handle, &into, &Vector3::z(), 0.785, 0.045).unwrap();
        let slide = touch.rotation * Vector3::z();
        assert!(slide.x.abs() > 0.5 && slide.y.abs() > 0.5, "{slide}");
        let along = Vector3::new(0.0, slide.y.signum(), 0.0);
        assert!(drags_open(Some(along), &touch));
        assert!(!drags_open(Some(-along), &touch));
        // A hinged door's handle starts out of the panel, across the slide.
        assert!(!drags_open(Some(-Vector3::x()), &touch));
        assert!(!drags_open(None, &touch));
        // The other sign of the bar slides the other way.
        let (_, _, flipped) = hook_poses(&handle, &into, &-Vector3::z(), 0.785, 0.045).unwrap();
        assert!(drags_open(Some(-along), &flipped));
    }

    #[test]
    fn a_neighbours_distance_is_to_its_bar_segment() {
        let n = Neighbour {
            centre: Point3::new(1.7, 1.0, 0.56),
            axis: Some(Vector3::z()),
        };
        // Beside the bar, anywhere along it.
        assert!((n.distance(&Point3::new(1.7, 0.95, 0.66)) - 0.05).abs() < 1e-12);
        // Beyond its end, the distance is to the end.
        let past = n.distance(&Point3::new(1.7, 1.0, 0.56 + BAR_HALF_LENGTH_M + 0.1));
        assert!((past - 0.1).abs() < 1e-12);
        // Without an axis, to its centre.
        let dot = Neighbour { axis: None, ..n };
        assert!((dot.distance(&Point3::new(1.7, 1.0, 0.66)) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn a_way_in_past_the_neighbouring_bar_is_not_clear() {
        // The cabinet's double doors: bars 9 cm apart.
        let left = Neighbour {
            centre: Point3::new(1.73, 1.045, 0.56),
            axis: Some(Vector3::z()),
        };
        // Sliding in from the neighbour's side comes within 4.5 cm of it ...
        let towards = [at(1.66, 1.0, 0.56), at(1.73, 1.0, 0.56)];
        assert!(!clear_of(&[left], &towards));
        // ... from the other side the way in stays 13 cm off.
        let away = [at(1.66, 0.91, 0.56), at(1.73, 0.91, 0.56)];
        assert!(clear_of(&[left], &away));
        assert!(clear_of(&[], &towards));
    }
}
