//! One frame's pose graph (eq. 4.47-4.49): the part poses follow from the root pose and the
//! object configuration along the graph's spanning tree, every observed part pose is a factor
//! and every other edge a loop-closing factor; solved by Levenberg–Marquardt with a Jacobian
//! that is analytic in the poses.

use nalgebra::{DMatrix, DVector, Matrix3, UnitQuaternion, Vector3};

use crate::config::FitConfig;
use crate::dense;
use crate::evaluate::FittedModel;
use crate::likelihood::NoiseModel;
use crate::multitrack::MultiTrack;
use crate::par;
use crate::pose::{Observation, Pose};
use crate::spanning_tree::minimum_spanning_tree;

use super::pairs::{GraphMask, PairModels};

/// The frames in which every part is observed: the data of the whole-object likelihood.
#[derive(Clone, Debug)]
pub struct ObjectFrames {
    /// `frames[t][part]`.
    pub frames: Vec<Vec<Observation>>,
    /// Noise of one part observation; orientation is used when every part has it.
    pub noise: NoiseModel,
    pub outlier_prior_weight: f64,
    /// Worker threads for scoring graphs ([`FitConfig::threads`] resolved).
    pub threads: usize,
}

impl ObjectFrames {
    pub fn new(track: &MultiTrack, cfg: &FitConfig) -> Self {
        let frames: Vec<Vec<Observation>> = track
            .frames
            .iter()
            .filter_map(|f| f.iter().copied().collect::<Option<Vec<_>>>())
            .collect();
        let with_rotation =
            !frames.is_empty() && frames.iter().flatten().all(Observation::has_rotation);
        Self {
            frames,
            noise: NoiseModel::new(cfg.sigma_pos_m, cfg.sigma_orient_rad, with_rotation),
            outlier_prior_weight: cfg.outlier_prior_weight,
            threads: par::threads(cfg.threads),
        }
    }

    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// At most `max_frames` frames, evenly spaced over the sequence.
    #[must_use]
    pub(crate) fn thinned(&self, max_frames: usize) -> ObjectFrames {
        let n = self.frames.len();
        if n <= max_frames || max_frames == 0 {
            return self.clone();
        }
        let frames = (0..max_frames)
            .map(|k| self.frames[k * (n - 1) / (max_frames - 1).max(1)].clone())
            .collect();
        ObjectFrames {
            frames,
            ..self.clone()
        }
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

/// One traversal step of the spanning tree: the pose of `to` follows from `from` by a pair's
/// model (forward when `from` is that pair's i).
#[derive(Clone, Copy, Debug)]
pub(super) struct Step {
    from: usize,
    to: usize,
    slot: usize,
    forward: bool,
}

/// An edge of the graph with its slice of the stacked configuration.
#[derive(Clone, Copy)]
pub(super) struct Link<'a> {
    /// Index into [`PairModels::pairs`].
    pub(super) pair: usize,
    pub(super) i: usize,
    pub(super) j: usize,
    pub(super) model: &'a FittedModel,
    pub(super) offset: usize,
    pub(super) dofs: usize,
}

impl Link<'_> {
    /// The relative pose of the link at the stacked configuration `q`.
    fn pose(&self, q: &[f64]) -> Pose {
        self.model
            .model
            .forward(&q[self.offset..self.offset + self.dofs])
    }
}

/// The graph's edges as links, each with the offset of its configuration in the stacked
/// vector of all link configurations.
pub(super) fn links_of(pairs: &PairModels, mask: GraphMask) -> Vec<Link<'_>> {
    let mut offset = 0;
    pairs
        .edges_of(mask)
        .into_iter()
        .map(|e| {
            let pm = &pairs.pairs[e];
            let link = Link {
                pair: e,
                i: pm.i,
                j: pm.j,
                model: pm.model(),
                offset,
                dofs: pm.model().dofs(),
            };
            offset += link.dofs;
            link
        })
        .collect()
}

pub(super) struct GraphCtx<'a> {
    pub(super) links: Vec<Link<'a>>,
    pub(super) steps: Vec<Step>,
    /// Indices into `links` of the edges that close loops.
    pub(super) closures: Vec<usize>,
    pub(super) parts: usize,
    pub(super) link_dofs: usize,
    pub(super) noise: NoiseModel,
    /// q = mean + basis·s.
    pub(super) mean: Vec<f64>,
    pub(super) basis: DMatrix<f64>,
    /// Per link: its traversal step, `None` for a closing edge.
    pub(super) step_of: Vec<Option<usize>>,
    /// Per part: bit mask of the parts below it in the spanning tree (itself included).
    pub(super) subtree: Vec<u32>,
}

impl GraphCtx<'_> {
    pub(super) fn root_dims(&self) -> usize {
        if self.noise.with_rotation { 6 } else { 3 }
    }

    /// Residual rows per compared pose: position, and rotation when orientation is observed.
    fn block(&self) -> usize {
        if self.noise.with_rotation { 6 } else { 3 }
    }

    fn configuration(&self, s: &[f64], q: &mut [f64]) {
        for (r, qr) in q.iter_mut().enumerate() {
            *qr = self.mean[r] + (0..s.len()).map(|c| self.basis[(r, c)] * s[c]).sum::<f64>();
        }
    }

    /// Position-only objects compose in the world frame, as their relative observations do.
    fn chain(&self, a: &Pose, rel: &Pose, forward: bool) -> Pose {
        match (self.noise.with_rotation, forward) {
            (true, true) => a.compose(rel),
            (true, false) => a.compose(&rel.inverse()),
            (false, true) => Pose::new(a.translation_m + rel.translation_m, a.rotation),
            (false, false) => Pose::new(a.translation_m - rel.translation_m, a.rotation),
        }
    }

    fn root_pose(&self, x: &[f64], root0: &Pose) -> Pose {
        let t = Vector3::new(x[0], x[1], x[2]);
        let rot = if self.root_dims() == 6 {
            UnitQuaternion::from_scaled_axis(Vector3::new(x[3], x[4], x[5])) * root0.rotation
        } else {
            UnitQuaternion::identity()
        };
        Pose::new(root0.translation_m + t, rot)
    }

    fn link_poses(&self, q: &[f64], out: &mut [Pose]) {
        for (slot, l) in self.links.iter().enumerate() {
            out[slot] = l.pose(q);
        }
    }

    /// Part poses from the root pose and the links' relative poses, along the spanning tree.
    fn chain_poses(&self, root: Pose, link_poses: &[Pose], poses: &mut [Pose]) {
        poses[0] = root;
        for s in &self.steps {
            poses[s.to] = self.chain(&poses[s.from], &link_poses[s.slot], s.forward);
        }
    }

    pub(super) fn poses(&self, x: &[f64], root0: &Pose, q: &mut [f64], poses: &mut [Pose]) {
        self.configuration(&x[self.root_dims()..], q);
        let mut lp = vec![Pose::identity(); self.links.len()];
        self.link_poses(q, &mut lp);
        self.chain_poses(self.root_pose(x, root0), &lp, poses);
    }

    fn relative(&self, a: &Pose, b: &Pose) -> Pose {
        if self.noise.with_rotation {
            a.between(b)
        } else {
            Pose::new(
                b.translation_m - a.translation_m,
                UnitQuaternion::identity(),
            )
        }
    }

    /// Number of residuals: one block per observed part and per closing edge.
    fn residual_len(&self) -> usize {
        (self.parts + self.closures.len()) * self.block()
    }

    /// (a − b) in σ units: position difference, then log(b_R⁻¹·a_R) with rotation.
    fn block_residual(&self, a: &Pose, b: &Pose, out: &mut [f64]) {
        let d = (a.translation_m - b.translation_m) / self.noise.sigma_pos_m;
        out[..3].copy_from_slice(d.as_slice());
        if self.noise.with_rotation {
            let w =
                log_rotation(&(b.rotation.inverse() * a.rotation)) / self.noise.sigma_orient_rad;
            out[3..6].copy_from_slice(w.as_slice());
        }
    }

    /// Residuals in σ units: observed part poses against the chained poses, then every closing
    /// edge's relative pose against its link model.
    fn residuals_from(
        &self,
        poses: &[Pose],
        link_poses: &[Pose],
        obs: &[Observation],
        out: &mut [f64],
    ) {
        let block = self.block();
        let put = |k: usize, a: &Pose, b: &Pose, out: &mut [f64]| {
            self.block_residual(a, b, &mut out[k * block..(k + 1) * block]);
        };
        for (k, y) in obs.iter().enumerate() {
            let yp = Pose::new(
                y.position_m,
                y.rotation.unwrap_or_else(UnitQuaternion::identity),
            );
            put(k, &poses[k], &yp, out);
        }
        for (c, &slot) in self.closures.iter().enumerate() {
            let l = &self.links[slot];
            let rel = self.relative(&poses[l.i], &poses[l.j]);
            put(obs.len() + c, &rel, &link_poses[slot], out);
        }
    }
}

/// The rotation vector of `r` (angle in [0, π]), as `UnitQuaternion::scaled_axis` but with one
/// `atan2` instead of an `acos` and a normalisation.
fn log_rotation(r: &UnitQuaternion<f64>) -> Vector3<f64> {
    let q = r.quaternion();
    let (w, v) = if q.w >= 0.0 {
        (q.w, q.imag())
    } else {
        (-q.w, -q.imag())
    };
    let s = v.norm();
    if s < 1e-12 {
        // 2·atan2(s, w)/s → 2/w as the angle vanishes.
        return v * (2.0 / w.max(1e-300));
    }
    v * (2.0 * s.atan2(w) / s)
}

/// J_r⁻¹(θ): log(exp(θ)·exp(δ)) ≈ θ + J_r⁻¹(θ)·δ.
fn right_jacobian_inv(theta: &Vector3<f64>) -> Matrix3<f64> {
    let a = theta.norm();
    let w = theta.cross_matrix();
    // 1/a² − (1 + cos a)/(2a·sin a), written with tan(a/2) so that it stays finite at π.
    let c = if a < 1e-4 {
        1.0 / 12.0 + a * a / 720.0
    } else {
        1.0 / (a * a) - 1.0 / (2.0 * a * (0.5 * a).tan())
    };
    Matrix3::identity() + 0.5 * w + c * w * w
}

/// The linearisation of one frame's residuals at its current part poses.
struct FrameLinear<'a> {
    ctx: &'a GraphCtx<'a>,
    obs_len: usize,
    poses: &'a [Pose],
    /// J_r⁻¹(e_k)·R_kᵀ/σ_r per part: the rotation rows' response to a world-frame turn.
    rot_maps: &'a [Matrix3<f64>],
    link_poses: &'a [Pose],
    base_r: &'a [f64],
}

impl FrameLinear<'_> {
    fn block(&self) -> usize {
        self.ctx.block()
    }

    /// ∂r/∂h when the parts in `set` move by the world-frame motion `delta` (for a parameter
    /// step h): p ↦ Δ_R·p + Δ_t, R ↦ Δ_R·R.
    fn moved_parts_column(&self, set: u32, delta: &Pose, h: f64, out: &mut [f64]) {
        let ctx = self.ctx;
        let block = self.block();
        let rot = ctx.noise.with_rotation;
        let sp = ctx.noise.sigma_pos_m;
        out.fill(0.0);
        let phi = if rot {
            log_rotation(&delta.rotation) / h
        } else {
            Vector3::zeros()
        };
        let rho = delta.translation_m / h;
        for k in 0..self.obs_len {
            if set >> k & 1 == 0 {
                continue;
            }
            let dp = (rho + phi.cross(&self.poses[k].translation_m)) / sp;
            out[k * block..k * block + 3].copy_from_slice(dp.as_slice());
            if rot {
                let dr = self.rot_maps[k] * phi;
                out[k * block + 3..k * block + 6].copy_from_slice(dr.as_slice());
            }
        }
        // A closing edge sees the motion only when it moves one of its two parts.
        for (c, &slot) in ctx.closures.iter().enumerate() {
            let l = &ctx.links[slot];
            let (mi, mj) = (set >> l.i & 1 == 1, set >> l.j & 1 == 1);
            if mi == mj {
                continue;
            }
            let moved = |k: usize, m: bool| {
                if m {
                    delta.compose(&self.poses[k])
                } else {
                    self.poses[k]
                }
            };
            let rel = ctx.relative(&moved(l.i, mi), &moved(l.j, mj));
            self.closure_difference(c, &rel, &self.link_poses[slot], h, out);
        }
    }

    /// ∂r/∂h when the link of closing edge `slot` takes the pose `link_pose`.
    fn closure_link_column(&self, slot: usize, link_pose: &Pose, h: f64, out: &mut [f64]) {
        out.fill(0.0);
        let ctx = self.ctx;
        let c = ctx
            .closures
            .iter()
            .position(|&s| s == slot)
            .expect("a link off the spanning tree closes a loop");
        let l = &ctx.links[slot];
        let rel = ctx.relative(&self.poses[l.i], &self.poses[l.j]);
        self.closure_difference(c, &rel, link_pose, h, out);
    }

    fn closure_difference(&self, c: usize, rel: &Pose, link_pose: &Pose, h: f64, out: &mut [f64]) {
        let block = self.block();
        let at = (self.obs_len + c) * block;
        let mut r = [0.0; 6];
        self.ctx.block_residual(rel, link_pose, &mut r[..block]);
        for (o, (v, b)) in out[at..at + block]
            .iter_mut()
            .zip(r.iter().zip(&self.base_r[at..at + block]))
        {
            *o = (v - b) / h;
        }
    }
}

/// Stopping rules of the per-frame Levenberg–Marquardt: the cost is a sum of squares in σ units
/// (χ² ≈ 60 per frame), so a relative change of 1e-5 is far below one nat of likelihood.
const FRAME_FTOL: f64 = 1e-5;
const FRAME_XTOL: f64 = 1e-5;
const FRAME_GTOL: f64 = 1e-8;
const FRAME_MAX_ITERATIONS: usize = 30;

/// The state of one evaluation of the frame residuals, kept so that the Jacobian can reuse the
/// link poses (the expensive part: GP and screw forwards).
#[derive(Clone)]
struct FrameEval {
    q: Vec<f64>,
    link_poses: Vec<Pose>,
    root: Pose,
    r: Vec<f64>,
    cost: f64,
}

/// Levenberg–Marquardt on one frame's pose graph, with a Jacobian that is analytic in its
/// structure and numerical only inside the link models: the root columns move no link, so they
/// reuse the link poses; a configuration column perturbs only the links it touches (one
/// forward per link DOF, not one per link and column).
pub(super) struct FrameSolver<'a> {
    ctx: &'a GraphCtx<'a>,
    obs: &'a [Observation],
    root0: Pose,
    m: usize,
    n: usize,
    /// Column-major m × n.
    jac: Vec<f64>,
    poses: Vec<Pose>,
    scratch_q: Vec<f64>,
    /// Column-major m × link_dofs, the derivative by the stacked link configuration.
    jac_q: Vec<f64>,
    rot_maps: Vec<Matrix3<f64>>,
    /// Parts (bit k) whose observation is left out: the outliers of a first solve.
    dropped: u32,
    /// Scratch: the columns of J that touch one residual block.
    touching: Vec<usize>,
}

impl<'a> FrameSolver<'a> {
    pub(super) fn new(
        ctx: &'a GraphCtx<'a>,
        obs: &'a [Observation],
        root0: Pose,
        n: usize,
    ) -> Self {
        let m = ctx.residual_len();
        Self {
            ctx,
            obs,
            root0,
            m,
            n,
            jac: vec![0.0; m * n],
            poses: vec![Pose::identity(); ctx.parts],
            scratch_q: vec![0.0; ctx.link_dofs],
            jac_q: vec![0.0; m * ctx.link_dofs],
            rot_maps: vec![Matrix3::zeros(); ctx.parts],
            dropped: 0,
            touching: Vec::with_capacity(n),
        }
    }

    /// The solver with the observations of the parts in `dropped` (bit k: part k) left out.
    pub(super) fn without(mut self, dropped: u32) -> Self {
        self.dropped = dropped;
        self
    }

    fn block(&self) -> usize {
        self.ctx.block()
    }

    fn eval(&mut self, x: &[f64], out: &mut FrameEval) {
        let ctx = self.ctx;
        ctx.configuration(&x[ctx.root_dims()..], &mut out.q);
        ctx.link_poses(&out.q, &mut out.link_poses);
        out.root = ctx.root_pose(x, &self.root0);
        ctx.chain_poses(out.root, &out.link_poses, &mut self.poses);
        ctx.residuals_from(&self.poses, &out.link_poses, self.obs, &mut out.r);
        if self.dropped != 0 {
            let block = self.block();
            for k in (0..self.obs.len()).filter(|k| self.dropped >> k & 1 == 1) {
                out.r[k * block..(k + 1) * block].fill(0.0);
            }
        }
        let c = 0.5 * out.r.iter().map(|v| v * v).sum::<f64>();
        out.cost = if c.is_finite() { c } else { f64::INFINITY };
    }

    fn new_eval(&self) -> FrameEval {
        FrameEval {
            q: vec![0.0; self.ctx.link_dofs],
            link_poses: vec![Pose::identity(); self.ctx.links.len()],
            root: Pose::identity(),
            r: vec![0.0; self.m],
            cost: f64::INFINITY,
        }
    }

    /// Jacobian at `base` (evaluated at `x`); false if not finite. Every column is the effect of
    /// a world-frame rigid motion Δ of a set of parts (the root: all parts; a tree link: the
    /// subtree below it), so the part rows are analytic, −∂ of log(Y⁻¹R) by the right Jacobian's
    /// inverse; only the link models (GP, screws) and the few loop-closing rows are
    /// differenced. Each link DOF costs one forward of its own link.
    fn jacobian(&mut self, x: &[f64], base: &FrameEval) -> bool {
        let ctx = self.ctx;
        let (m, rd) = (self.m, ctx.root_dims());
        let d_obj = self.n - rd;
        ctx.chain_poses(base.root, &base.link_poses, &mut self.poses);
        if ctx.noise.with_rotation {
            let so = ctx.noise.sigma_orient_rad;
            for k in 0..self.obs.len() {
                let th = Vector3::new(base.r[k * 6 + 3], base.r[k * 6 + 4], base.r[k * 6 + 5]) * so;
                let rt = self.poses[k]
                    .rotation
                    .to_rotation_matrix()
                    .into_inner()
                    .transpose();
                self.rot_maps[k] = right_jacobian_inv(&th) * rt / so;
            }
        }
        let frame = FrameLinear {
            ctx,
            obs_len: self.obs.len(),
            poses: &self.poses,
            rot_maps: &self.rot_maps,
            link_poses: &base.link_poses,
            base_r: &base.r,
        };
        // The root translation shifts every part position by the same vector and moves no
        // relative pose: its columns are exactly 1/σ_pos on the part position rows.
        let block = frame.block();
        for c in 0..3 {
            let col = &mut self.jac[c * m..(c + 1) * m];
            col.fill(0.0);
            for k in 0..self.obs.len() {
                col[k * block + c] = 1.0 / ctx.noise.sigma_pos_m;
            }
        }
        let all = u32::MAX;
        let mut xp = x.to_vec();
        for c in 3..rd {
            let h = 1e-6 * x[c].abs().max(1.0);
            xp[c] = x[c] + h;
            let root = ctx.root_pose(&xp, &self.root0);
            xp[c] = x[c];
            let dr = root.rotation * base.root.rotation.inverse();
            let delta = Pose::new(root.translation_m - dr * base.root.translation_m, dr);
            frame.moved_parts_column(all, &delta, h, &mut self.jac[c * m..(c + 1) * m]);
        }
        if d_obj > 0 {
            self.scratch_q.copy_from_slice(&base.q);
            for (slot, l) in ctx.links.iter().enumerate() {
                for k in l.offset..l.offset + l.dofs {
                    let h = 1e-6 * base.q[k].abs().max(1.0);
                    self.scratch_q[k] = base.q[k] + h;
                    let lp = l.pose(&self.scratch_q);
                    self.scratch_q[k] = base.q[k];
                    let col = &mut self.jac_q[k * m..(k + 1) * m];
                    match ctx.step_of[slot] {
                        Some(si) => {
                            let s = ctx.steps[si];
                            let to = ctx.chain(&self.poses[s.from], &lp, s.forward);
                            let delta = to.compose(&self.poses[s.to].inverse());
                            frame.moved_parts_column(ctx.subtree[s.to], &delta, h, col);
                        }
                        None => frame.closure_link_column(slot, &lp, h, col),
                    }
                }
            }
            // ∂r/∂s = ∂r/∂q · basis.
            for c in 0..d_obj {
                let col = &mut self.jac[(rd + c) * m..(rd + c + 1) * m];
                col.fill(0.0);
                for k in 0..ctx.link_dofs {
                    let b = ctx.basis[(k, c)];
                    if b != 0.0 {
                        let jq = &self.jac_q[k * m..(k + 1) * m];
                        for (v, &j) in col.iter_mut().zip(jq) {
                            *v += b * j;
                        }
                    }
                }
            }
        }
        if self.dropped != 0 {
            let block = self.block();
            for col in self.jac.chunks_exact_mut(m) {
                for k in (0..self.obs.len()).filter(|k| self.dropped >> k & 1 == 1) {
                    col[k * block..(k + 1) * block].fill(0.0);
                }
            }
        }
        self.jac.iter().all(|v| v.is_finite())
    }

    /// JᵀJ and Jᵀr, residual block by residual block over the columns that touch it: a
    /// part's rows see the root and the links on its path to the root (and a closing edge's
    /// those of its loop), so most of J is zero and a dense product did three times the work.
    fn normal_equations(&mut self, r: &[f64]) -> (DMatrix<f64>, DVector<f64>) {
        let (m, n, block) = (self.m, self.n, self.block());
        let mut a = DMatrix::<f64>::zeros(n, n);
        let mut g = DVector::<f64>::zeros(n);
        let cols = &mut self.touching;
        for rows in (0..m).step_by(block).map(|s| s..s + block) {
            cols.clear();
            cols.extend((0..n).filter(|&c| {
                self.jac[c * m + rows.start..c * m + rows.end]
                    .iter()
                    .any(|v| *v != 0.0)
            }));
            let rb = &r[rows.clone()];
            for (i, &ca) in cols.iter().enumerate() {
                let ja = &self.jac[ca * m + rows.start..ca * m + rows.end];
                g[ca] += dot(ja, rb);
                for &cb in &cols[..=i] {
                    let jb = &self.jac[cb * m + rows.start..cb * m + rows.end];
                    a[(ca, cb)] += dot(ja, jb);
                }
            }
        }
        for c in 0..n {
            for c2 in 0..c {
                a[(c2, c)] = a[(c, c2)];
            }
        }
        (a, g)
    }

    /// Minimise ½‖r(x)‖² from `x0` (Levenberg–Marquardt with Marquardt's diagonal scaling and
    /// Nielsen's damping update). Returns the last accepted point.
    pub(super) fn solve(&mut self, x0: &[f64]) -> Vec<f64> {
        let n = self.n;
        let mut x = x0.to_vec();
        let mut cur = self.new_eval();
        self.eval(&x, &mut cur);
        if !cur.cost.is_finite() {
            return x;
        }
        let mut trial = self.new_eval();
        let mut lambda = -1.0;
        let mut nu = 2.0;
        let mut xt = vec![0.0; n];
        let mut damped = vec![0.0; n * n];
        let mut delta = vec![0.0; n];
        for _ in 0..FRAME_MAX_ITERATIONS {
            if !self.jacobian(&x, &cur) {
                break;
            }
            let (a, g) = self.normal_equations(&cur.r);
            if g.amax() <= FRAME_GTOL {
                break;
            }
            let max_diag = (0..n).map(|c| a[(c, c)]).fold(0.0, f64::max);
            if lambda < 0.0 {
                lambda = 1e-3;
            }
            let mut accepted = false;
            let mut converged = false;
            for _ in 0..12 {
                damped.copy_from_slice(a.as_slice());
                for c in 0..n {
                    damped[c * n + c] += lambda * a[(c, c)].max(1e-9 * max_diag).max(1e-12);
                }
                for c in 0..n {
                    delta[c] = -g[c];
                }
                if !dense::cholesky_in_place(&mut damped, n) {
                    lambda *= nu;
                    nu *= 2.0;
                    continue;
                }
                dense::cholesky_solve(&damped, n, &mut delta);
                for c in 0..n {
                    xt[c] = x[c] + delta[c];
                }
                self.eval(&xt, &mut trial);
                // Predicted reduction of the linear model: −(δᵀg + ½δᵀAδ).
                let quad: f64 = (0..n)
                    .map(|i| delta[i] * (0..n).map(|j| a[(i, j)] * delta[j]).sum::<f64>())
                    .sum();
                let pred = -(dot(&delta, g.as_slice()) + 0.5 * quad);
                let actual = cur.cost - trial.cost;
                if trial.cost < cur.cost {
                    let rho = if pred > 0.0 { actual / pred } else { 1.0 };
                    lambda *= (1.0 / 3.0f64).max(1.0 - (2.0 * rho - 1.0).powi(3));
                    nu = 2.0;
                    let step = dot(&delta, &delta).sqrt();
                    let xn = xt.iter().map(|v| v * v).sum::<f64>().sqrt();
                    converged = (actual <= FRAME_FTOL * cur.cost && pred <= FRAME_FTOL * cur.cost)
                        || step <= FRAME_XTOL * (xn + FRAME_XTOL);
                    x.copy_from_slice(&xt);
                    std::mem::swap(&mut cur, &mut trial);
                    accepted = true;
                    break;
                }
                lambda *= nu;
                nu *= 2.0;
                // A step that no longer changes x cannot reduce the cost.
                if dot(&delta, &delta).sqrt()
                    <= FRAME_XTOL
                        * 1e-3
                        * (x.iter().map(|v| v * v).sum::<f64>().sqrt() + FRAME_XTOL)
                {
                    break;
                }
            }
            if !accepted || converged {
                break;
            }
        }
        x
    }
}

/// a·b of short vectors (a residual block, the step).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The slots of `links` that form the graph's minimum spanning tree over the pair BICs (ties by
/// pair index, the order of the links): Kruskal's, as for the tree the search starts from.
fn tree_slots(parts: usize, links: &[Link]) -> Vec<bool> {
    let costs: Vec<(usize, usize, f64)> = links.iter().map(|l| (l.i, l.j, l.model.bic)).collect();
    let mut tree = vec![false; links.len()];
    for slot in minimum_spanning_tree(parts, &costs) {
        tree[slot] = true;
    }
    tree
}

/// The graph's traversal from part 0, breadth first along its minimum spanning tree over the
/// pair BICs ([`tree_slots`]): traversal steps and closing edges. The part poses follow the best
/// links, and every graph that contains the search's starting tree follows that tree, so its
/// likelihood is bounded by the tree's ([`neighbourhood_search`]).
fn spanning_steps(parts: usize, links: &[Link]) -> (Vec<Step>, Vec<usize>) {
    let mut seen = vec![false; parts];
    // Edges off the tree are never traversal steps.
    let mut used: Vec<bool> = tree_slots(parts, links).iter().map(|t| !t).collect();
    let mut steps = Vec::new();
    seen[0] = true;
    let mut queue = std::collections::VecDeque::from([0usize]);
    while let Some(u) = queue.pop_front() {
        for (slot, l) in links.iter().enumerate() {
            if used[slot] {
                continue;
            }
            let (to, forward) = if l.i == u && !seen[l.j] {
                (l.j, true)
            } else if l.j == u && !seen[l.i] {
                (l.i, false)
            } else {
                continue;
            };
            used[slot] = true;
            seen[to] = true;
            queue.push_back(to);
            steps.push(Step {
                from: u,
                to,
                slot,
                forward,
            });
        }
    }
    let mut in_steps = vec![false; links.len()];
    for st in &steps {
        in_steps[st.slot] = true;
    }
    let closures = (0..links.len()).filter(|&s| !in_steps[s]).collect();
    (steps, closures)
}

/// [`spanning_steps`], plus each link's step (`None` for a closing edge) and each part's subtree
/// as a bit mask.
pub(super) type Traversal = (Vec<Step>, Vec<usize>, Vec<Option<usize>>, Vec<u32>);

pub(super) fn traversal(parts: usize, links: &[Link]) -> Traversal {
    let (steps, closures) = spanning_steps(parts, links);
    let mut step_of = vec![None; links.len()];
    for (si, st) in steps.iter().enumerate() {
        step_of[st.slot] = Some(si);
    }
    // Breadth-first order: a step's own subtree steps come after it.
    let mut subtree: Vec<u32> = (0..parts).map(|k| 1 << k).collect();
    for st in steps.iter().rev() {
        subtree[st.from] |= subtree[st.to];
    }
    (steps, closures, step_of, subtree)
}

#[cfg(test)]
mod tests {
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::closed::pairs::fit_pairs;
    use crate::objects::{four_bar, structure_config};

    /// The structured Jacobian against central differences of the whole residual vector, on
    /// the four-bar's loop graph (a closing revolute edge) with poses and with positions only,
    /// at the full configuration and in a PCA-like subspace.
    #[test]
    fn frame_jacobian_matches_central_differences() {
        for position_only in [false, true] {
            let mut rng = StdRng::seed_from_u64(5);
            let (mut mt, sigma) = four_bar(12, &mut rng);
            if position_only {
                for o in mt.frames.iter_mut().flatten().flatten() {
                    o.rotation = None;
                }
            }
            let cfg = structure_config(sigma);
            let pairs = fit_pairs(&mt, &cfg).unwrap();
            let frames = ObjectFrames::new(&mt, &cfg);
            // Edges 0-1, 1-2, 2-3 and 0-3: a loop, so one edge closes it.
            let mask = pairs
                .pairs
                .iter()
                .enumerate()
                .filter(|(_, p)| p.j == p.i + 1 || (p.i, p.j) == (0, 3))
                .fold(0, |m, (e, _)| m | 1 << e);
            let links = links_of(&pairs, mask);
            let offset: usize = links.iter().map(|l| l.dofs).sum();
            let (steps, closures, step_of, subtree) = traversal(pairs.parts, &links);
            assert_eq!(closures.len(), 1);
            for d_obj in [offset, 2] {
                let basis = DMatrix::from_fn(offset, d_obj, |r, c| {
                    if d_obj == offset {
                        f64::from(u8::from(r == c))
                    } else {
                        0.3 + 0.2 * (r + 2 * c) as f64
                    }
                });
                let ctx = GraphCtx {
                    links: links.clone(),
                    steps: steps.clone(),
                    closures: closures.clone(),
                    parts: pairs.parts,
                    link_dofs: offset,
                    noise: frames.noise,
                    mean: vec![0.1; offset],
                    basis,
                    step_of: step_of.clone(),
                    subtree: subtree.clone(),
                };
                let f = &frames.frames[5];
                let root0 = Pose::new(
                    f[0].position_m,
                    f[0].rotation.unwrap_or_else(UnitQuaternion::identity),
                );
                let rd = ctx.root_dims();
                let n = rd + d_obj;
                let x: Vec<f64> = (0..n)
                    .map(|k| 0.01 * (k as f64 - 2.0) + if k >= rd { 0.5 } else { 0.0 })
                    .collect();
                let mut solver = FrameSolver::new(&ctx, f, root0, n);
                let mut base = solver.new_eval();
                solver.eval(&x, &mut base);
                assert!(solver.jacobian(&x, &base));
                let m = solver.m;
                let (mut plus, mut minus) = (solver.new_eval(), solver.new_eval());
                for c in 0..n {
                    let h = 1e-6;
                    let mut xp = x.clone();
                    xp[c] += h;
                    solver.eval(&xp, &mut plus);
                    xp[c] -= 2.0 * h;
                    solver.eval(&xp, &mut minus);
                    let col = &solver.jac[c * m..(c + 1) * m];
                    let scale = col.iter().map(|v| v.abs()).fold(1.0, f64::max);
                    for (r, &analytic) in col.iter().enumerate() {
                        let fd = (plus.r[r] - minus.r[r]) / (2.0 * h);
                        assert!(
                            (analytic - fd).abs() < 1e-4 * scale,
                            "position_only {position_only}, D {d_obj}, column {c}, row {r}: \
                             {analytic} vs {fd}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn log_rotation_matches_scaled_axis() {
        let mut rng = StdRng::seed_from_u64(3);
        for k in 0..2000 {
            let axis = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0f64),
            );
            // Angles from 1e-9 rad up to just below π, and both quaternion signs.
            let angle = match k % 4 {
                0 => 1e-9 * rng.random_range(0.0..1.0f64),
                1 => std::f64::consts::PI - 1e-7 * rng.random_range(0.0..1.0f64),
                _ => rng.random_range(0.0..std::f64::consts::PI),
            };
            let r = UnitQuaternion::from_scaled_axis(axis.normalize() * angle);
            let r = if k % 2 == 0 {
                r
            } else {
                UnitQuaternion::new_unchecked(-r.into_inner())
            };
            let (a, b) = (log_rotation(&r), r.scaled_axis());
            assert!((a - b).norm() < 1e-9, "{a:?} vs {b:?} at angle {angle}");
        }
    }
}
