//! The fitted rig's least-squares solvers: each frame's turns with the points fixed
//! ([`solve_turns`], from closed-form swings), and the points with every frame's turns at once
//! ([`solve_jointly`]), both Levenberg-Marquardt on the features' image residuals.

use nalgebra::{DMatrix, DVector, Matrix2, Matrix3, Rotation3, Unit, Vector2, Vector3};

use super::{Turn, turn_matrix, xy};
use crate::skeleton::topology::{Node, NodeKind};

/// Levenberg-Marquardt iterations per frame for the first turns.
const STEPS: usize = 24;
/// Levenberg-Marquardt iterations over points and turns together.
const ITERATIONS: usize = 40;
/// The ridge pulling the points towards their first guess, as a share of the normal
/// equations' mean diagonal: it decides only where the motion does not (a group that never
/// turns against its parent could turn about any point).
const RIDGE: f64 = 1e-6;
/// What a tilt costs for leaving the previous frame's, over what it costs for leaning at all:
/// a branch in the image plane leans either way alike, so the lean could flip from frame to
/// frame. At 10 the default shot's trunk still jumped 5 cm in depth in a frame; at 100 its
/// joints' largest step in a frame is 2.5 cm (the paper rig's 2.2 cm), the fidelity unchanged;
/// more makes a fast lean lag.
const STEADY: f64 = 100.0;

/// The features the rig carries and what stays fixed while it is fitted.
pub(super) struct Carried<'a> {
    pub(super) nodes: &'a [Node],
    /// `(terminal node, feature)` pairs.
    pub(super) members: Vec<(usize, usize)>,
    pub(super) paths: &'a [Vec<Option<Vector2<f64>>>],
    /// Each feature's first-frame point, at its group's depth.
    pub(super) rest: Vec<Vector3<f64>>,
    pub(super) chains: Vec<Vec<usize>>,
    pub(super) axes: Vec<Unit<Vector3<f64>>>,
    /// Whether branches may tilt (only with depth).
    pub(super) tilt: bool,
    /// The price of a tilt, scene units squared per radian squared.
    pub(super) tilt_price: f64,
}

impl Carried<'_> {
    /// Parameters per frame: a swing per node, then a tilt per node where tilting.
    pub(super) fn per_frame(&self) -> usize {
        self.nodes.len() * if self.tilt { 2 } else { 1 }
    }

    pub(super) fn turns_of(&self, v: &[f64]) -> Vec<Turn> {
        let m = self.nodes.len();
        (0..m).map(|j| Turn { swing: v[j], tilt: if self.tilt { v[m + j] } else { 0.0 } }).collect()
    }

    pub(super) fn vector_of(&self, turns: &[Turn]) -> Vec<f64> {
        let mut v: Vec<f64> = turns.iter().map(|t| t.swing).collect();
        if self.tilt {
            v.extend(turns.iter().map(|t| t.tilt));
        }
        v
    }

    /// Every node's rotation and point at one frame.
    pub(super) fn place(&self, points: &[Vector3<f64>], turns: &[Turn]) -> (Vec<Matrix3<f64>>, Vec<Vector3<f64>>) {
        let q: Vec<Matrix3<f64>> = turns.iter().zip(&self.axes).map(|(t, a)| turn_matrix(*t, a)).collect();
        let mut at = points.to_vec();
        for i in 1..self.nodes.len() {
            let p = self.nodes[i].parent.expect("every node but the base has a parent");
            at[i] = at[p] + q[i] * (points[i] - points[p]);
        }
        (q, at)
    }

    /// The squared residual at frame `t`, the tilts' price included.
    pub(super) fn frame_cost(&self, points: &[Vector3<f64>], turns: &[Turn], t: usize) -> f64 {
        self.frame_cost_from(points, turns, t, &[])
    }

    /// As [`Carried::frame_cost`], with the tilts' price for leaving `before` (the previous
    /// frame's turns, where given) as well as for leaning at all.
    pub(super) fn frame_cost_from(&self, points: &[Vector3<f64>], turns: &[Turn], t: usize, before: &[Turn]) -> f64 {
        let (q, at) = self.place(points, turns);
        let change: f64 = turns.iter().zip(before).map(|(u, b)| (u.tilt - b.tilt).powi(2)).sum();
        let tilts: f64 =
            turns.iter().map(|u| u.tilt * u.tilt).sum::<f64>() * self.tilt_price + change * self.tilt_price * STEADY;
        tilts
            + self
                .members
                .iter()
                .filter_map(|&(g, f)| {
                    let seen = self.paths[f][t]?;
                    let parent = self.nodes[g].parent.expect("a terminal has a parent");
                    Some((xy(at[parent] + q[g] * (self.rest[f] - points[parent])) - seen).norm_squared())
                })
                .sum::<f64>()
    }

    pub(super) fn cost(&self, points: &[Vector3<f64>], turns: &[Vec<Turn>]) -> f64 {
        turns.iter().enumerate().skip(1).map(|(t, u)| self.frame_cost(points, u, t)).sum()
    }

    /// The derivatives of one feature's image position at one frame: `(parameter, d x)` for
    /// the turns up its chain and `(point slot, d x / d P)` for the intermediate points on it
    /// (their image-plane coordinates), and its residual against `seen`.
    #[allow(clippy::type_complexity)]
    pub(super) fn terms(
        &self,
        slot: &[Option<usize>],
        points: &[Vector3<f64>],
        (q, at): &(Vec<Matrix3<f64>>, Vec<Vector3<f64>>),
        turns: &[Turn],
        (g, f): (usize, usize),
        seen: Vector2<f64>,
    ) -> (Vec<(usize, Vector2<f64>)>, Vec<(usize, Matrix2<f64>)>, Vector2<f64>) {
        let m = self.nodes.len();
        let chain = &self.chains[g];
        let parent = self.nodes[g].parent.expect("a terminal has a parent");
        let arm = self.rest[f] - points[parent];
        let mut columns = Vec::with_capacity(2 * chain.len());
        let mut add = |j: usize, u: Vector3<f64>| {
            let w = q[j] * u;
            columns.push((j, Vector2::new(-w.y, w.x)));
            if self.tilt {
                let t = turns[j];
                let tilted = Rotation3::from_axis_angle(&self.axes[j], t.tilt) * u;
                let d = Rotation3::from_axis_angle(&Vector3::z_axis(), t.swing) * self.axes[j].cross(&tilted);
                columns.push((m + j, xy(d)));
            }
        };
        for &j in &chain[..chain.len() - 1] {
            add(j, points[j] - points[self.nodes[j].parent.expect("not the base")]);
        }
        add(g, arm);
        let blocks = chain[..chain.len() - 1]
            .iter()
            .enumerate()
            .filter_map(|(k, &j)| {
                slot[j].map(|s| {
                    let d = q[j] - q[chain[k + 1]];
                    (s, Matrix2::new(d[(0, 0)], d[(0, 1)], d[(1, 0)], d[(1, 1)]))
                })
            })
            .collect();
        (columns, blocks, xy(at[parent] + q[g] * arm) - seen)
    }
}

/// Each joint's swing at frame `t`, root first, as the rotation about its (already placed)
/// joint that best carries every feature above it on screen: a closed form, free of local
/// minima, that ignores the joints further up; no tilt.
fn first_turns(c: &Carried, points: &[Vector3<f64>], t: usize) -> Vec<Turn> {
    let nodes = c.nodes;
    let mut turns = vec![Turn::default(); nodes.len()];
    let mut at: Vec<Vector2<f64>> = points.iter().map(|p| xy(*p)).collect();
    for j in 1..nodes.len() {
        let p = nodes[j].parent.expect("not the base");
        let (mut dot, mut cross) = (0.0, 0.0);
        for &(g, f) in &c.members {
            let Some(seen) = c.paths[f][t] else { continue };
            if !c.chains[g].contains(&j) {
                continue;
            }
            let (a, b) = (xy(c.rest[f] - points[p]), seen - at[p]);
            dot += a.dot(&b);
            cross += a.x * b.y - a.y * b.x;
        }
        let swing = if dot == 0.0 && cross == 0.0 { turns[p].swing } else { cross.atan2(dot) };
        turns[j].swing = swing;
        let (s, co) = swing.sin_cos();
        let v = xy(points[j] - points[p]);
        at[j] = at[p] + Vector2::new(co * v.x - s * v.y, s * v.x + co * v.y);
    }
    turns
}

/// Each frame's turns with the points fixed, by Levenberg-Marquardt from `first_turns` (or,
/// with `refine`, from the turns given); frame 0 stays at rest. Where branches tilt, frames go
/// in order, each starting from and priced against the previous frame's tilts.
pub(super) fn solve_turns(c: &Carried, points: &[Vector3<f64>], turns: &mut [Vec<Turn>], refine: bool) {
    let np = c.per_frame();
    let slot = vec![None; c.nodes.len()];
    for t in 1..turns.len() {
        let before: Vec<Turn> = if c.tilt { turns[t - 1].clone() } else { Vec::new() };
        let mut start = if refine { turns[t].clone() } else { first_turns(c, points, t) };
        for (u, b) in start.iter_mut().zip(&before) {
            u.tilt = b.tilt;
        }
        let mut v = c.vector_of(&start);
        let mut current = c.frame_cost_from(points, &start, t, &before);
        let mut damping = Damping::new();
        for _ in 0..STEPS {
            let u = c.turns_of(&v);
            let placed = c.place(points, &u);
            let mut jtj = DMatrix::<f64>::zeros(np, np);
            let mut jtr = DVector::<f64>::zeros(np);
            for &(g, f) in &c.members {
                let Some(seen) = c.paths[f][t] else { continue };
                let (columns, _, residual) = c.terms(&slot, points, &placed, &u, (g, f), seen);
                add_turn_terms(&columns, residual, &mut jtj, &mut jtr);
            }
            price_tilts(c, &u, &before, &mut jtj, &mut jtr);
            condition(&mut jtj, damping.0);
            let Some(step) = jtj.cholesky().map(|ch| ch.solve(&jtr)) else { break };
            let tried: Vec<f64> = v.iter().zip(step.iter()).map(|(a, d)| a - d).collect();
            let cost = c.frame_cost_from(points, &c.turns_of(&tried), t, &before);
            let (take, done) = damping.judge(current, cost);
            if take {
                v = tried;
                current = cost;
            }
            if done {
                break;
            }
        }
        turns[t] = c.turns_of(&v);
    }
}

/// Levenberg-Marquardt's damping: lowered after a step that lowers the cost, raised after one
/// that does not.
struct Damping(f64);

impl Damping {
    fn new() -> Self {
        Damping(1e-4)
    }

    /// Whether to take a step from the cost `current` to `tried`, and whether the search is
    /// over (the step gained next to nothing, or no damping finds a lower cost).
    fn judge(&mut self, current: f64, tried: f64) -> (bool, bool) {
        if tried < current {
            self.0 = (self.0 * 0.3).max(1e-9);
            (true, current - tried <= 1e-12 * tried.max(1e-300))
        } else {
            self.0 *= 10.0;
            (false, self.0 > 1e8)
        }
    }
}

/// Adds one feature's derivatives with respect to the turns, and its residual, to one frame's
/// normal equations.
fn add_turn_terms(
    columns: &[(usize, Vector2<f64>)],
    residual: Vector2<f64>,
    jtj: &mut DMatrix<f64>,
    jtr: &mut DVector<f64>,
) {
    for &(a, da) in columns {
        jtr[a] += da.dot(&residual);
        for &(b, db) in columns {
            jtj[(a, b)] += da.dot(&db);
        }
    }
}

/// Damps normal equations (Levenberg-Marquardt) and floors their diagonal at a millionth of
/// its mean, so a turn nothing measures (a tilt of a branch in the image plane) stays put
/// rather than making them singular.
fn condition(a: &mut DMatrix<f64>, damping: f64) {
    let n = a.nrows();
    let floor = 1e-6 * (0..n).map(|i| a[(i, i)]).sum::<f64>() / n.max(1) as f64 + 1e-15;
    for i in 0..n {
        a[(i, i)] = a[(i, i)] * (1.0 + damping) + floor;
    }
}

/// Adds the tilts' price to one frame's normal equations.
fn price_tilts(c: &Carried, turns: &[Turn], before: &[Turn], jtj: &mut DMatrix<f64>, jtr: &mut DVector<f64>) {
    if !c.tilt {
        return;
    }
    let m = c.nodes.len();
    for (j, u) in turns.iter().enumerate() {
        jtj[(m + j, m + j)] += c.tilt_price;
        jtr[m + j] += c.tilt_price * u.tilt;
        if let Some(b) = before.get(j) {
            jtj[(m + j, m + j)] += c.tilt_price * STEADY;
            jtr[m + j] += c.tilt_price * STEADY * (u.tilt - b.tilt);
        }
    }
}

/// Levenberg-Marquardt over the intermediate points and every frame's turns at once. The
/// normal equations are a block per frame (its turns) bordered by the shared points, so the
/// frames are eliminated (their Schur complement) and the points solved first.
pub(super) fn solve_jointly(c: &Carried, points: &mut [Vector3<f64>], turns: &mut [Vec<Turn>], guess: &[Vector3<f64>]) {
    let nodes = c.nodes;
    let m = c.per_frame();
    let unknown: Vec<usize> = (1..nodes.len()).filter(|&i| nodes[i].kind == NodeKind::Intermediate).collect();
    let mut slot = vec![None; nodes.len()];
    for (k, &i) in unknown.iter().enumerate() {
        slot[i] = Some(k);
    }
    let n = 2 * unknown.len();
    let mut damping = Damping::new();
    let mut current = c.cost(points, turns);
    for _ in 0..ITERATIONS {
        let mut d = DMatrix::<f64>::zeros(n, n);
        let mut gp = DVector::<f64>::zeros(n);
        let mut frames = Vec::with_capacity(turns.len());
        for (t, u) in turns.iter().enumerate().skip(1) {
            let placed = c.place(points, u);
            let mut a = DMatrix::<f64>::zeros(m, m);
            let mut cross = DMatrix::<f64>::zeros(m, n);
            let mut ga = DVector::<f64>::zeros(m);
            for &(g, f) in &c.members {
                let Some(seen) = c.paths[f][t] else { continue };
                let (da, dp, res) = c.terms(&slot, points, &placed, u, (g, f), seen);
                add_turn_terms(&da, res, &mut a, &mut ga);
                for &(i, w) in &da {
                    for &(s, b) in &dp {
                        let row = w.transpose() * b;
                        cross[(i, 2 * s)] += row[0];
                        cross[(i, 2 * s + 1)] += row[1];
                    }
                }
                for &(s, b) in &dp {
                    let g2 = b.transpose() * res;
                    gp[2 * s] += g2.x;
                    gp[2 * s + 1] += g2.y;
                    for &(q, e) in &dp {
                        let block = b.transpose() * e;
                        for (x, y) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                            d[(2 * s + x, 2 * q + y)] += block[(x, y)];
                        }
                    }
                }
            }
            price_tilts(c, u, &[], &mut a, &mut ga);
            frames.push((t, a, cross, ga));
        }
        let ridge = RIDGE * (0..n).map(|i| d[(i, i)]).sum::<f64>() / n.max(1) as f64 + 1e-12;
        for (k, &i) in unknown.iter().enumerate() {
            for x in 0..2 {
                d[(2 * k + x, 2 * k + x)] += ridge;
                gp[2 * k + x] += ridge * (points[i][x] - guess[i][x]);
            }
        }
        for i in 0..n {
            d[(i, i)] *= 1.0 + damping.0;
        }
        let mut schur = d;
        let mut rhs = -gp;
        let mut inverses = Vec::with_capacity(frames.len());
        for (_, a, cross, ga) in &mut frames {
            condition(a, damping.0);
            let Some(inv) = a.clone().cholesky().map(|ch| ch.inverse()) else { return };
            let ic = &inv * &*cross;
            schur -= cross.transpose() * &ic;
            rhs += cross.transpose() * (&inv * &*ga);
            inverses.push((inv, ic));
        }
        let dp = if n > 0 {
            match schur.cholesky() {
                Some(ch) => ch.solve(&rhs),
                None => return,
            }
        } else {
            DVector::zeros(0)
        };
        let mut tried_points = points.to_vec();
        for (k, &i) in unknown.iter().enumerate() {
            tried_points[i].x += dp[2 * k];
            tried_points[i].y += dp[2 * k + 1];
        }
        let mut tried_turns = turns.to_vec();
        for ((t, _, _, ga), (inv, ic)) in frames.iter().zip(&inverses) {
            let step = -(inv * ga) - ic * &dp;
            let v: Vec<f64> = c.vector_of(&turns[*t]).iter().zip(step.iter()).map(|(a, s)| a + s).collect();
            tried_turns[*t] = c.turns_of(&v);
        }
        let tried = c.cost(&tried_points, &tried_turns);
        let (take, done) = damping.judge(current, tried);
        if take {
            points.copy_from_slice(&tried_points);
            turns.clone_from_slice(&tried_turns);
            current = tried;
        }
        if done {
            break;
        }
    }
}
