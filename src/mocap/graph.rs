//! Similar frames across a whole library, dance figures and the transition graph.
//!
//! 1. Every pair of frames (within a clip and between clips) whose [frame distance](super::distance)
//!    is below ε is *similar*; pairs of one clip closer in time than the minimum figure length are
//!    skipped. The search is exact but pruned: frames are sorted along the first principal axis of
//!    their [lower-bound descriptors](super::distance::lower_bound_descriptor), only pairs within ε
//!    along that axis are looked at, then the full descriptor bound, and only then the closed-form
//!    distance. Each step can only drop pairs whose distance is at least ε, so the result is the
//!    brute-force one ([`similar_pairs_brute`] is kept to check that).
//! 2. Only local minima of the distance survive: a pair `(i, j)` of clips `(A, B)` is kept when no
//!    similar neighbour `(i±1, j±1)` in the `A×B` distance matrix is smaller (ties broken by frame
//!    index), so a slow passage gives one transition, not a cluster.
//! 3. Cuts: local minima are taken from the most similar up; a pair is used when neither of its
//!    frames would cut a figure shorter than the minimum figure length (its frames are either already
//!    cuts / clip ends, or at least that far from every cut and clip end). A frame that is too close
//!    to an existing cut may move onto that cut, when the moved pair is still below ε (the closest
//!    such pair is taken). Every used pair cuts its clips at its two frames; a figure runs from one
//!    cut (or clip start) to the next (or clip end).
//! 4. Edges: each figure leads to the next figure of its clip (distance 0, no alignment), and for every
//!    used pair `(p, q)` the figure ending at `p` leads to the figure starting at `q` and vice versa,
//!    with the alignment that puts frame `q` onto frame `p`.

use super::distance;
use super::{BodyPart, BodyPose, Clip, Edge, Figure, MotionGraph};
use rayon::prelude::*;
use std::collections::BTreeSet;

const N: usize = BodyPart::COUNT;
const DESC: usize = 2 * N;

/// A similar pair of frames by global frame index (`a < b`) and its distance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimilarPair {
    pub a: u32,
    pub b: u32,
    pub distance: f32,
}

/// One frame prepared for the closed-form distance: XZ centred on the centroid, heights, Σ|c|².
#[derive(Clone, Copy)]
struct Prep {
    cx: [f32; N],
    cz: [f32; N],
    y: [f32; N],
    ss: f32,
}

impl Prep {
    fn new(p: &BodyPose) -> Prep {
        let (mut mx, mut mz) = (0.0f32, 0.0f32);
        for q in &p.pos {
            mx += q.x;
            mz += q.z;
        }
        let (mx, mz) = (mx / N as f32, mz / N as f32);
        let mut out = Prep {
            cx: [0.0; N],
            cz: [0.0; N],
            y: [0.0; N],
            ss: 0.0,
        };
        for (k, q) in p.pos.iter().enumerate() {
            out.cx[k] = q.x - mx;
            out.cz[k] = q.z - mz;
            out.y[k] = q.y;
            out.ss += out.cx[k] * out.cx[k] + out.cz[k] * out.cz[k];
        }
        out
    }

    /// Squared frame distance (equal weights) between two prepared frames.
    #[inline]
    fn d2(&self, o: &Prep) -> f32 {
        let (mut dot, mut cross, mut dy) = (0.0f32, 0.0f32, 0.0f32);
        for k in 0..N {
            dot += self.cx[k] * o.cx[k] + self.cz[k] * o.cz[k];
            cross += self.cx[k] * o.cz[k] - self.cz[k] * o.cx[k];
            let h = self.y[k] - o.y[k];
            dy += h * h;
        }
        ((self.ss + o.ss - 2.0 * dot.hypot(cross) + dy) / N as f32).max(0.0)
    }
}

/// Every frame of a library, indexed globally (clips one after another).
pub struct LibraryFrames {
    clip_of: Vec<u32>,
    frame_of: Vec<u32>,
    /// Per clip: the smallest time gap, in frames, of a pair within the clip.
    min_sep: Vec<u32>,
    /// Per clip: the global index of its first frame.
    first: Vec<u32>,
    prep: Vec<Prep>,
    desc: Vec<[f32; DESC]>,
}

impl LibraryFrames {
    /// Prepares the frames of `clips`; pairs within one clip closer than `min_gap_s` are never similar.
    pub fn new(clips: &[Clip], min_gap_s: f64) -> LibraryFrames {
        let total: usize = clips.iter().map(|c| c.poses.len()).sum();
        let mut f = LibraryFrames {
            clip_of: Vec::with_capacity(total),
            frame_of: Vec::with_capacity(total),
            min_sep: Vec::with_capacity(clips.len()),
            first: Vec::with_capacity(clips.len()),
            prep: Vec::with_capacity(total),
            desc: Vec::with_capacity(total),
        };
        let mut d = Vec::with_capacity(DESC);
        for (ci, c) in clips.iter().enumerate() {
            f.min_sep
                .push(((min_gap_s / c.frame_time_s).ceil() as u32).max(1));
            f.first.push(f.prep.len() as u32);
            for (fi, p) in c.poses.iter().enumerate() {
                f.clip_of.push(ci as u32);
                f.frame_of.push(fi as u32);
                f.prep.push(Prep::new(p));
                distance::lower_bound_descriptor(&p.pos, &[], &mut d);
                let mut arr = [0.0f32; DESC];
                arr.copy_from_slice(&d);
                f.desc.push(arr);
            }
        }
        f
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.prep.len()
    }

    /// True when there are no frames.
    pub fn is_empty(&self) -> bool {
        self.prep.is_empty()
    }

    /// `(clip, frame)` of a global frame index.
    pub fn locate(&self, g: u32) -> (usize, usize) {
        (
            self.clip_of[g as usize] as usize,
            self.frame_of[g as usize] as usize,
        )
    }

    /// The global index of a clip's frame.
    pub fn global(&self, clip: usize, frame: usize) -> u32 {
        self.first[clip] + frame as u32
    }

    #[inline]
    fn allowed(&self, a: usize, b: usize) -> bool {
        let c = self.clip_of[a];
        c != self.clip_of[b]
            || self.frame_of[a].abs_diff(self.frame_of[b]) >= self.min_sep[c as usize]
    }

    /// Frame distance between two global frames.
    pub fn distance(&self, a: u32, b: u32) -> f32 {
        self.prep[a as usize].d2(&self.prep[b as usize]).sqrt()
    }
}

/// How much work the pruned search did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SearchWork {
    /// Pairs within ε along the first principal axis (looked at).
    pub slab_pairs: u64,
    /// Of those, pairs within ε on all [`AXES`] principal axes.
    pub axis_pairs: u64,
    /// Of those, pairs whose full descriptor bound is below ε (closed-form distance computed).
    pub exact_pairs: u64,
}

impl SearchWork {
    fn add(self, o: SearchWork) -> SearchWork {
        SearchWork {
            slab_pairs: self.slab_pairs + o.slab_pairs,
            axis_pairs: self.axis_pairs + o.axis_pairs,
            exact_pairs: self.exact_pairs + o.exact_pairs,
        }
    }
}

/// All similar pairs (distance < `eps`), pruned; sorted by `(a, b)`.
pub fn similar_pairs(frames: &LibraryFrames, eps: f32) -> Vec<SimilarPair> {
    similar_pairs_with_work(frames, eps).0
}

/// Number of principal axes the coarse stage checks.
pub const AXES: usize = 8;

/// [`similar_pairs`] and how many pairs each pruning stage let through.
///
/// Coarse to fine: frames are projected onto the first [`AXES`] principal axes of their descriptors
/// (orthonormal, so a projected distance never exceeds the descriptor distance) and sorted along the
/// first; a sweep looks only at pairs within ε along it, then checks all axes, then the full
/// descriptor, then the closed-form distance. Arrays are laid out in sweep order so the inner loop
/// reads memory in sequence.
pub fn similar_pairs_with_work(frames: &LibraryFrames, eps: f32) -> (Vec<SimilarPair>, SearchWork) {
    let n = frames.len();
    if n < 2 {
        return (Vec::new(), SearchWork::default());
    }
    let axes = principal_axes(&frames.desc);
    let proj: Vec<[f32; AXES]> = frames
        .desc
        .iter()
        .map(|d| axes.map(|ax| dot(d, &ax)))
        .collect();
    let mut order: Vec<u32> = (0..n as u32).collect();
    order.sort_by(|&a, &b| {
        proj[a as usize][0]
            .total_cmp(&proj[b as usize][0])
            .then(a.cmp(&b))
    });
    let sp: Vec<[f32; AXES]> = order.iter().map(|&g| proj[g as usize]).collect();
    let sd: Vec<[f32; DESC]> = order.iter().map(|&g| frames.desc[g as usize]).collect();
    let eps2 = eps * eps;
    // Prune with a little slack against rounding; the closed-form distance alone decides.
    let slack = eps * 1.0001;
    let slack2 = eps2 * 1.0002;
    let (mut pairs, work) = (0..n)
        .into_par_iter()
        .with_min_len(256)
        .fold(
            || (Vec::new(), SearchWork::default()),
            |(mut out, mut work), s| {
                let (ps, ds) = (&sp[s], &sd[s]);
                let ga = order[s] as usize;
                for t in s + 1..n {
                    let pt = &sp[t];
                    if pt[0] - ps[0] >= slack {
                        break;
                    }
                    work.slab_pairs += 1;
                    let mut acc = 0.0f32;
                    for k in 0..AXES {
                        let d = pt[k] - ps[k];
                        acc += d * d;
                    }
                    if acc >= slack2 {
                        continue;
                    }
                    let gb = order[t] as usize;
                    if !frames.allowed(ga, gb) {
                        continue;
                    }
                    work.axis_pairs += 1;
                    if !within(ds, &sd[t], slack2) {
                        continue;
                    }
                    work.exact_pairs += 1;
                    let d2 = frames.prep[ga].d2(&frames.prep[gb]);
                    if d2 < eps2 {
                        let (a, b) = if ga < gb { (ga, gb) } else { (gb, ga) };
                        out.push(SimilarPair {
                            a: a as u32,
                            b: b as u32,
                            distance: d2.sqrt(),
                        });
                    }
                }
                (out, work)
            },
        )
        .reduce(
            || (Vec::new(), SearchWork::default()),
            |(mut a, wa), (b, wb)| {
                a.extend(b);
                (a, wa.add(wb))
            },
        );
    pairs.sort_by_key(|p| (p.a, p.b));
    (pairs, work)
}

/// All similar pairs by checking every pair: the reference [`similar_pairs`] must equal.
pub fn similar_pairs_brute(frames: &LibraryFrames, eps: f32) -> Vec<SimilarPair> {
    let n = frames.len();
    let eps2 = eps * eps;
    let mut out = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            if !frames.allowed(a, b) {
                continue;
            }
            let d2 = frames.prep[a].d2(&frames.prep[b]);
            if d2 < eps2 {
                out.push(SimilarPair {
                    a: a as u32,
                    b: b as u32,
                    distance: d2.sqrt(),
                });
            }
        }
    }
    out
}

#[inline]
fn dot(a: &[f32; DESC], b: &[f32; DESC]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Squared Euclidean distance below `limit2`, with an early exit.
#[inline]
fn within(a: &[f32; DESC], b: &[f32; DESC], limit2: f32) -> bool {
    let mut s = 0.0f32;
    for (ca, cb) in a.chunks_exact(2 * 4).zip(b.chunks_exact(2 * 4)) {
        for k in 0..8 {
            let d = ca[k] - cb[k];
            s += d * d;
        }
        if s >= limit2 {
            return false;
        }
    }
    for k in (DESC / 8) * 8..DESC {
        let d = a[k] - b[k];
        s += d * d;
    }
    s < limit2
}

/// The first [`AXES`] principal axes of the descriptors (power iteration on the covariance with
/// deflation, then Gram–Schmidt), orthonormal and shrunk by 1e-4 so that rounding cannot make a
/// projected distance exceed the descriptor distance. Any orthonormal axes keep the search exact;
/// principal ones make it prune well.
fn principal_axes(desc: &[[f32; DESC]]) -> [[f32; DESC]; AXES] {
    let n = desc.len() as f64;
    let mut mean = [0.0f64; DESC];
    for d in desc {
        for k in 0..DESC {
            mean[k] += d[k] as f64 / n;
        }
    }
    let mut cov = vec![0.0f64; DESC * DESC];
    for d in desc {
        let c: [f64; DESC] = std::array::from_fn(|k| d[k] as f64 - mean[k]);
        for i in 0..DESC {
            for j in 0..DESC {
                cov[i * DESC + j] += c[i] * c[j];
            }
        }
    }
    let mut found: Vec<[f64; DESC]> = Vec::new();
    for a in 0..AXES {
        // A start vector that is not orthogonal to much: all ones, tilted per axis.
        let mut v: [f64; DESC] = std::array::from_fn(|k| 1.0 + ((k * (a + 1)) % 7) as f64 * 0.1);
        for _ in 0..300 {
            let mut w = [0.0f64; DESC];
            for i in 0..DESC {
                w[i] = (0..DESC).map(|j| cov[i * DESC + j] * v[j]).sum();
            }
            for u in &found {
                let p: f64 = w.iter().zip(u).map(|(x, y)| x * y).sum();
                w.iter_mut().zip(u).for_each(|(x, y)| *x -= p * y);
            }
            let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm <= 1e-30 {
                break;
            }
            v = w.map(|x| x / norm);
        }
        for u in &found {
            let p: f64 = v.iter().zip(u).map(|(x, y)| x * y).sum();
            v.iter_mut().zip(u).for_each(|(x, y)| *x -= p * y);
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 1e-12 {
            v = v.map(|x| x / norm);
        } else {
            // Degenerate data: any unit vector orthogonal to the others will do.
            v = std::array::from_fn(|k| if k == a { 1.0 } else { 0.0 });
            for u in &found {
                let p: f64 = v.iter().zip(u).map(|(x, y)| x * y).sum();
                v.iter_mut().zip(u).for_each(|(x, y)| *x -= p * y);
            }
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
            v = v.map(|x| x / norm);
        }
        found.push(v);
    }
    std::array::from_fn(|a| found[a].map(|x| (x * (1.0 - 1e-4)) as f32))
}

/// The similar pairs that are local minima of the distance in their clips' distance matrix.
pub fn local_minima(frames: &LibraryFrames, pairs: &[SimilarPair]) -> Vec<SimilarPair> {
    let key = |p: &SimilarPair| (p.a, p.b);
    let lookup = |a: u32, b: u32| {
        pairs
            .binary_search_by_key(&(a, b), key)
            .ok()
            .map(|i| pairs[i].distance)
    };
    pairs
        .iter()
        .filter(|p| {
            let (ca, cb) = (frames.clip_of[p.a as usize], frames.clip_of[p.b as usize]);
            for di in -1i64..=1 {
                for dj in -1i64..=1 {
                    if di == 0 && dj == 0 {
                        continue;
                    }
                    let (na, nb) = (p.a as i64 + di, p.b as i64 + dj);
                    if na < 0
                        || nb < 0
                        || na as usize >= frames.len()
                        || nb as usize >= frames.len()
                    {
                        continue;
                    }
                    let (na, nb) = (na as u32, nb as u32);
                    if frames.clip_of[na as usize] != ca
                        || frames.clip_of[nb as usize] != cb
                        || na >= nb
                    {
                        continue;
                    }
                    if let Some(d) = lookup(na, nb) {
                        if (d, na, nb) < (p.distance, p.a, p.b) {
                            return false;
                        }
                    }
                }
            }
            true
        })
        .copied()
        .collect()
}

/// How the graph came out of the analysis, for reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SearchStats {
    /// Frame pairs below ε.
    pub similar_pairs: usize,
    /// Of those, local minima.
    pub local_minima: usize,
    /// Of those, pairs used to cut figures.
    pub used_pairs: usize,
    /// Seconds spent finding the feet's contacts and the figures' leg phases.
    pub legs_s: f64,
}

/// Cuts the clips into figures and connects them. `moves` holds each clip's moves by frame.
pub fn build(
    clips: Vec<Clip>,
    frames: &LibraryFrames,
    minima: &[SimilarPair],
    min_figure_s: f64,
    eps: f32,
    moves: &[Vec<super::Move>],
) -> (MotionGraph, SearchStats) {
    let mut order: Vec<SimilarPair> = minima.to_vec();
    order.sort_by(|x, y| {
        x.distance
            .total_cmp(&y.distance)
            .then((x.a, x.b).cmp(&(y.a, y.b)))
    });
    let mut cuts: Vec<BTreeSet<usize>> = clips
        .iter()
        .map(|c| [0, c.poses.len().saturating_sub(1)].into_iter().collect())
        .collect();
    let gap: Vec<usize> = clips
        .iter()
        .map(|c| ((min_figure_s / c.frame_time_s).ceil() as usize).max(1))
        .collect();
    let fits = |cuts: &[BTreeSet<usize>], clip: usize, f: usize| {
        let set = &cuts[clip];
        if set.contains(&f) {
            return true;
        }
        let below = set.range(..f).next_back().map_or(usize::MAX, |&c| f - c);
        let above = set.range(f..).next().map_or(usize::MAX, |&c| c - f);
        below >= gap[clip] && above >= gap[clip]
    };
    // A frame that would cut too close to an existing cut may move onto that cut instead, if the pair
    // stays similar there.
    let options = |cuts: &[BTreeSet<usize>], clip: usize, f: usize| -> Vec<usize> {
        if fits(cuts, clip, f) {
            vec![f]
        } else {
            cuts[clip]
                .range(f.saturating_sub(gap[clip] - 1)..f.saturating_add(gap[clip]))
                .copied()
                .collect()
        }
    };
    let mut used: Vec<SimilarPair> = Vec::new();
    let mut seen = BTreeSet::new();
    for p in &order {
        let (ca, fa) = frames.locate(p.a);
        let (cb, fb) = frames.locate(p.b);
        let mut best: Option<SimilarPair> = None;
        for x in options(&cuts, ca, fa) {
            for y in options(&cuts, cb, fb) {
                let (ga, gb) = (frames.global(ca, x), frames.global(cb, y));
                if ga == gb || !frames.allowed(ga as usize, gb as usize) {
                    continue;
                }
                let d = if (x, y) == (fa, fb) {
                    p.distance
                } else {
                    frames.distance(ga, gb)
                };
                if d < eps
                    && best.is_none_or(|b| (d, ga.min(gb), ga.max(gb)) < (b.distance, b.a, b.b))
                {
                    best = Some(SimilarPair {
                        a: ga.min(gb),
                        b: ga.max(gb),
                        distance: d,
                    });
                }
            }
        }
        if let Some(q) = best {
            if seen.insert((q.a, q.b)) {
                let ((c1, f1), (c2, f2)) = (frames.locate(q.a), frames.locate(q.b));
                cuts[c1].insert(f1);
                cuts[c2].insert(f2);
                used.push(q);
            }
        }
    }
    // Figures, clip by clip.
    let mut figures = Vec::new();
    let mut first_fig = Vec::with_capacity(clips.len());
    let cut_lists: Vec<Vec<usize>> = cuts.iter().map(|s| s.iter().copied().collect()).collect();
    for (ci, list) in cut_lists.iter().enumerate() {
        first_fig.push(figures.len());
        let last = clips[ci].poses.len() - 1;
        let n_figs = list.len().saturating_sub(1).max(1);
        for k in 0..n_figs {
            let (start, end) = (list[k], *list.get(k + 1).unwrap_or(&last));
            let moves_in = moves[ci]
                .iter()
                .filter(|m| m.frame >= start && (m.frame < end || (end == last && m.frame == last)))
                .copied()
                .collect();
            figures.push(Figure {
                id: figures.len(),
                clip: ci,
                start_frame: start,
                end_frame: end,
                moves: moves_in,
                legs: Default::default(),
            });
        }
    }
    let ending_at = |clip: usize, f: usize| -> Option<usize> {
        let list = &cut_lists[clip];
        match list.binary_search(&f) {
            Ok(k) if k > 0 => Some(first_fig[clip] + k - 1),
            _ => None,
        }
    };
    let starting_at = |clip: usize, f: usize| -> Option<usize> {
        let list = &cut_lists[clip];
        match list.binary_search(&f) {
            Ok(k) if k + 1 < list.len() => Some(first_fig[clip] + k),
            _ => None,
        }
    };
    let mut next: Vec<Vec<Edge>> = vec![Vec::new(); figures.len()];
    for f in &figures {
        if let Some(to) = starting_at(f.clip, f.end_frame) {
            next[f.id].push(Edge {
                to,
                rot_y: 0.0,
                offset_xz: [0.0, 0.0],
                distance: 0.0,
            });
        }
    }
    for p in &used {
        let (ca, fa) = frames.locate(p.a);
        let (cb, fb) = frames.locate(p.b);
        for ((c1, f1), (c2, f2)) in [((ca, fa), (cb, fb)), ((cb, fb), (ca, fa))] {
            if let (Some(from), Some(to)) = (ending_at(c1, f1), starting_at(c2, f2)) {
                let al = distance::align(&clips[c1].poses[f1].pos, &clips[c2].poses[f2].pos, &[]);
                next[from].push(Edge {
                    to,
                    rot_y: al.rot_y,
                    offset_xz: al.offset_xz,
                    distance: al.distance,
                });
            }
        }
    }
    for edges in &mut next {
        edges.sort_by(|x, y| x.distance.total_cmp(&y.distance).then(x.to.cmp(&y.to)));
        let mut seen = BTreeSet::new();
        edges.retain(|e| seen.insert(e.to));
    }
    let stats = SearchStats {
        similar_pairs: 0,
        local_minima: minima.len(),
        used_pairs: used.len(),
        legs_s: 0.0,
    };
    (
        MotionGraph {
            clips,
            figures,
            next,
        },
        stats,
    )
}

impl MotionGraph {
    /// Figures with no outgoing edge.
    pub fn dead_ends(&self) -> Vec<usize> {
        (0..self.figures.len())
            .filter(|&i| self.next[i].is_empty())
            .collect()
    }

    /// Number of edges that jump (all edges but each figure's continuation in its clip).
    pub fn transition_count(&self) -> usize {
        self.next
            .iter()
            .enumerate()
            .map(|(i, es)| es.iter().filter(|e| !self.is_continuation(i, e.to)).count())
            .sum()
    }

    /// True when `to` is the figure that follows `from` in its own clip.
    pub fn is_continuation(&self, from: usize, to: usize) -> bool {
        let (a, b) = (&self.figures[from], &self.figures[to]);
        a.clip == b.clip && a.end_frame == b.start_frame
    }

    /// Strongly connected components (Tarjan's algorithm, iterative), each sorted, largest first
    /// (ties by smallest figure id).
    pub fn strongly_connected_components(&self) -> Vec<Vec<usize>> {
        let n = self.figures.len();
        const UNSEEN: usize = usize::MAX;
        let (mut index, mut low, mut on_stack) = (vec![UNSEEN; n], vec![0usize; n], vec![false; n]);
        let (mut stack, mut comps, mut counter) = (Vec::new(), Vec::new(), 0usize);
        for root in 0..n {
            if index[root] != UNSEEN {
                continue;
            }
            let mut call: Vec<(usize, usize)> = vec![(root, 0)];
            index[root] = counter;
            low[root] = counter;
            counter += 1;
            stack.push(root);
            on_stack[root] = true;
            while let Some(&mut (v, ref mut k)) = call.last_mut() {
                if let Some(e) = self.next[v].get(*k) {
                    *k += 1;
                    let w = e.to;
                    if index[w] == UNSEEN {
                        index[w] = counter;
                        low[w] = counter;
                        counter += 1;
                        stack.push(w);
                        on_stack[w] = true;
                        call.push((w, 0));
                    } else if on_stack[w] {
                        low[v] = low[v].min(index[w]);
                    }
                } else {
                    call.pop();
                    if let Some(&(u, _)) = call.last() {
                        low[u] = low[u].min(low[v]);
                    }
                    if low[v] == index[v] {
                        let mut comp = Vec::new();
                        while let Some(w) = stack.pop() {
                            on_stack[w] = false;
                            comp.push(w);
                            if w == v {
                                break;
                            }
                        }
                        comp.sort_unstable();
                        comps.push(comp);
                    }
                }
            }
        }
        comps.sort_by(|a, b| b.len().cmp(&a.len()).then(a[0].cmp(&b[0])));
        comps
    }

    /// The figures of the largest strongly connected component, sorted.
    pub fn largest_scc(&self) -> Vec<usize> {
        self.strongly_connected_components()
            .into_iter()
            .next()
            .unwrap_or_default()
    }

    /// The graph restricted to some figures (renumbered in the given order, edges to figures outside
    /// dropped); clips are kept as they are. `restricted_to(&g.largest_scc())` is the graph with no
    /// dead ends.
    pub fn restricted_to(&self, keep: &[usize]) -> MotionGraph {
        let mut new_id = vec![usize::MAX; self.figures.len()];
        for (i, &f) in keep.iter().enumerate() {
            new_id[f] = i;
        }
        let figures = keep
            .iter()
            .enumerate()
            .map(|(i, &f)| Figure {
                id: i,
                ..self.figures[f].clone()
            })
            .collect();
        let next = keep
            .iter()
            .map(|&f| {
                self.next[f]
                    .iter()
                    .filter(|e| new_id[e.to] != usize::MAX)
                    .map(|e| Edge {
                        to: new_id[e.to],
                        ..*e
                    })
                    .collect()
            })
            .collect();
        MotionGraph {
            clips: self.clips.clone(),
            figures,
            next,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{Quat, Vec3};
    use rand::{Rng, SeedableRng};

    /// A random walk of poses: clips that come back near earlier poses now and then.
    fn wander(seed: u64, frames: usize) -> Clip {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut p = [Vec3::ZERO; BodyPart::COUNT];
        for (k, q) in p.iter_mut().enumerate() {
            *q = Vec3::new(
                rng.gen_range(-0.2..0.2),
                k as f32 / 17.0,
                rng.gen_range(-0.2..0.2),
            );
        }
        let mut poses = Vec::new();
        for _ in 0..frames {
            for q in p.iter_mut() {
                *q += Vec3::new(
                    rng.gen_range(-0.01..0.01),
                    rng.gen_range(-0.005..0.005),
                    rng.gen_range(-0.01..0.01),
                );
                *q = q.clamp(Vec3::new(-0.3, 0.0, -0.3), Vec3::new(0.3, 1.0, 0.3));
            }
            let spin = Quat::from_rotation_y(rng.gen_range(-3.0..3.0));
            let mut pose = BodyPose {
                pos: p,
                rot: [Quat::IDENTITY; BodyPart::COUNT],
            };
            pose.pos
                .iter_mut()
                .for_each(|q| *q = spin * *q + Vec3::new(1.0, 0.0, -2.0));
            poses.push(pose);
        }
        Clip {
            name: format!("w{seed}"),
            frame_time_s: 1.0 / 30.0,
            poses,
        }
    }

    #[test]
    fn pruned_search_equals_brute_force() {
        let clips = vec![wander(1, 400), wander(2, 300), wander(3, 250)];
        let frames = LibraryFrames::new(&clips, 0.3);
        for eps in [0.02f32, 0.05, 0.1, 0.3] {
            let (fast, work) = similar_pairs_with_work(&frames, eps);
            let slow = similar_pairs_brute(&frames, eps);
            assert_eq!(fast, slow, "eps {eps}");
            assert!(
                eps > 0.1 || !slow.is_empty() || work.slab_pairs > 0,
                "eps {eps}: nothing looked at"
            );
        }
        // The test is only worth something if some pairs are similar.
        assert!(!similar_pairs_brute(&frames, 0.1).is_empty());
    }

    #[test]
    fn local_minima_keep_one_pair_per_valley() {
        // The same clip twice: a whole diagonal of zero distances, one local minimum at its start.
        let c = wander(7, 60);
        let mut twice = c.clone();
        twice.poses.extend(c.poses.iter().copied());
        let frames = LibraryFrames::new(std::slice::from_ref(&twice), 0.5);
        let pairs = similar_pairs(&frames, 0.01);
        assert!(pairs.len() >= 60, "{}", pairs.len());
        let minima = local_minima(&frames, &pairs);
        assert_eq!(minima.len(), 1, "{minima:?}");
        assert_eq!((minima[0].a, minima[0].b), (0, 60));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(12))]
        #[test]
        fn graph_invariants(seed in 0u64..1000, lens in proptest::collection::vec(20usize..200, 1..4), eps in 0.03f32..0.2) {
            let clips: Vec<Clip> = lens.iter().enumerate().map(|(i, &n)| wander(seed * 10 + i as u64, n)).collect();
            let min_s = 0.3;
            let frames = LibraryFrames::new(&clips, min_s);
            let pairs = similar_pairs(&frames, eps);
            let minima = local_minima(&frames, &pairs);
            let moves = vec![Vec::new(); clips.len()];
            let (g, _) = build(clips, &frames, &minima, min_s, eps, &moves);
            for (ci, c) in g.clips.iter().enumerate() {
                // The figures of a clip tile it, each at least the minimum length.
                let figs: Vec<&Figure> = g.figures.iter().filter(|f| f.clip == ci).collect();
                proptest::prop_assert_eq!(figs[0].start_frame, 0);
                proptest::prop_assert_eq!(figs.last().unwrap().end_frame, c.poses.len() - 1);
                for w in figs.windows(2) {
                    proptest::prop_assert_eq!(w[0].end_frame, w[1].start_frame);
                }
                let gap = (min_s / c.frame_time_s).ceil() as usize;
                if figs.len() > 1 {
                    proptest::prop_assert!(figs.iter().all(|f| f.end_frame - f.start_frame >= gap));
                }
            }
            for (i, es) in g.next.iter().enumerate() {
                for e in es {
                    let (a, b) = (&g.figures[i], &g.figures[e.to]);
                    let d = distance::frame_distance(&g.clips[a.clip].poses[a.end_frame].pos, &g.clips[b.clip].poses[b.start_frame].pos, &[]);
                    proptest::prop_assert!(d < eps * 1.001, "edge {} -> {}: {}", i, e.to, d);
                }
            }
            let mut all: Vec<usize> = g.strongly_connected_components().concat();
            all.sort_unstable();
            proptest::prop_assert_eq!(all, (0..g.figures.len()).collect::<Vec<_>>());
        }
    }

    #[test]
    fn scc_of_a_small_graph() {
        let fig = |id| Figure {
            id,
            clip: 0,
            start_frame: id,
            end_frame: id + 1,
            moves: vec![],
            legs: Default::default(),
        };
        let e = |to| Edge {
            to,
            rot_y: 0.0,
            offset_xz: [0.0, 0.0],
            distance: 0.0,
        };
        // 0 -> 1 -> 2 -> 0, 2 -> 3, 3 dead end, 4 -> 4.
        let g = MotionGraph {
            clips: vec![],
            figures: (0..5).map(fig).collect(),
            next: vec![vec![e(1)], vec![e(2)], vec![e(0), e(3)], vec![], vec![e(4)]],
        };
        assert_eq!(
            g.strongly_connected_components(),
            vec![vec![0, 1, 2], vec![3], vec![4]]
        );
        assert_eq!(g.dead_ends(), vec![3]);
        let sub = g.restricted_to(&g.largest_scc());
        assert_eq!(sub.figures.len(), 3);
        assert!(sub.dead_ends().is_empty());
        assert_eq!(sub.next[2].len(), 1);
    }
}
