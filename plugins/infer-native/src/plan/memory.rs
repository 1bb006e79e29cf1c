//! The buffers of a plan: one range of a few shared buffers per value slot, laid out once at plan
//! time from the steps' lifetimes.

use super::steps::{Concat, Step};

/// Where each value slot lives: a range of one of a few buffers. A Concat whose inputs lie
/// side by side in its output (every axis before the joined one has size 1) gets those inputs as
/// views of its own buffer, so their producers write in place and the Concat copies nothing.
#[derive(Debug)]
pub(super) struct Memory {
    bufs: Vec<Vec<f32>>,
    /// Per slot: buffer, offset, length.
    views: Vec<(usize, usize, usize)>,
}

impl Memory {
    /// Buffers for the slots of `shapes`: concat inputs as views of the concat's buffer, and
    /// values whose lifetimes do not overlap in one shared buffer, the most recently freed one
    /// first (so a step's output mostly lands in memory still in the cache). Constants and the
    /// `kept` slots (graph inputs and outputs) keep buffers of their own; slots no step touches
    /// (left behind by step folding) get none.
    pub(super) fn new(
        shapes: &[Vec<usize>],
        steps: &mut [Step],
        consts: Vec<(usize, Vec<f32>)>,
        kept: &[usize],
    ) -> Memory {
        let n = shapes.len();
        let len: Vec<usize> = shapes.iter().map(|s| s.iter().product()).collect();
        // Which slots a step writes (in full); constants and graph inputs are written by none.
        let mut produced = vec![false; n];
        for step in steps.iter() {
            if let Some(y) = step.output() {
                produced[y] = true;
            }
        }
        let mut parent: Vec<Option<(usize, usize)>> = vec![None; n];
        for step in steps.iter_mut() {
            if let Step::Concat(Concat {
                xs,
                y,
                outer,
                blocks,
                copy,
            }) = step
            {
                if *outer != 1 {
                    continue;
                }
                let mut off = 0;
                for (i, &x) in xs.iter().enumerate() {
                    let unique = xs.iter().filter(|&&o| o == x).count() == 1;
                    if unique && produced[x] && parent[x].is_none() && x != *y {
                        parent[x] = Some((*y, off));
                        copy[i] = false;
                    }
                    off += blocks[i];
                }
            }
        }
        let mut root_buf = vec![usize::MAX; n];
        let mut views = vec![(0, 0, 0); n];
        let root = |mut s: usize| {
            let mut off = 0;
            while let Some((p, o)) = parent[s] {
                off += o;
                s = p;
            }
            (s, off)
        };
        // Lifetime of each root buffer: the first step writing into it, the last step reading it.
        let mut first = vec![usize::MAX; n];
        let mut last = vec![0usize; n];
        let mut read = vec![false; n];
        for (i, step) in steps.iter().enumerate() {
            if let Some(y) = step.output() {
                let r = root(y).0;
                first[r] = first[r].min(i);
                last[r] = last[r].max(i);
            }
            for x in step.reads() {
                let r = root(x).0;
                last[r] = last[r].max(i);
                read[r] = true;
            }
        }
        let mut pinned = vec![false; n];
        for &o in kept.iter().chain(consts.iter().map(|(s, _)| s)) {
            pinned[root(o).0] = true;
        }
        // Buffer 0 is empty: the one of untouched slots.
        let mut bufs: Vec<Vec<f32>> = vec![Vec::new()];
        // Roots by the step that first writes them; pinned ones have buffers of their own.
        let mut born: Vec<Vec<usize>> = vec![Vec::new(); steps.len()];
        let mut dies: Vec<Vec<usize>> = vec![Vec::new(); steps.len()];
        let mut untouched = vec![false; n];
        for s in 0..n {
            if parent[s].is_some() {
                continue;
            }
            if pinned[s] || (first[s] == usize::MAX && read[s]) {
                root_buf[s] = bufs.len();
                bufs.push(vec![0.0; len[s]]);
            } else if first[s] == usize::MAX {
                root_buf[s] = 0;
                untouched[s] = true;
            } else {
                born[first[s]].push(s);
                dies[last[s]].push(s);
            }
        }
        let mut free: Vec<usize> = Vec::new();
        let mut sizes: Vec<usize> = bufs.iter().map(Vec::len).collect();
        for i in 0..steps.len() {
            for &s in &born[i] {
                // The most recently freed buffer that is big enough, else the most recently
                // freed one grown, else a new one.
                let pick = free
                    .iter()
                    .rposition(|&b| sizes[b] >= len[s])
                    .or_else(|| free.len().checked_sub(1));
                let b = match pick {
                    Some(k) => free.remove(k),
                    None => {
                        sizes.push(0);
                        sizes.len() - 1
                    }
                };
                sizes[b] = sizes[b].max(len[s]);
                root_buf[s] = b;
            }
            // Freed after the step: its outputs must not take its inputs' memory.
            for &s in &dies[i] {
                free.push(root_buf[s]);
            }
        }
        bufs.extend(sizes[bufs.len()..].iter().map(|&l| vec![0.0; l]));
        for (s, v) in views.iter_mut().enumerate() {
            let (r, off) = root(s);
            *v = if untouched[r] {
                (0, 0, 0)
            } else {
                (root_buf[r], off, len[s])
            };
        }
        for (s, data) in consts {
            let (b, o, l) = views[s];
            bufs[b][o..o + l].copy_from_slice(&data);
        }
        Memory { bufs, views }
    }

    pub(super) fn get(&self, s: usize) -> &[f32] {
        let (b, o, l) = self.views[s];
        &self.bufs[b][o..o + l]
    }

    pub(super) fn get_mut(&mut self, s: usize) -> &mut [f32] {
        let (b, o, l) = self.views[s];
        &mut self.bufs[b][o..o + l]
    }

    /// Slots `xs` to read and slot `y` to write, which must not overlap (views of one buffer
    /// are disjoint unless one contains the other: a Concat and its inputs).
    pub(super) fn io(&mut self, xs: &[usize], y: usize) -> (Vec<&[f32]>, &mut [f32]) {
        let (yb, yo, yl) = self.views[y];
        for &x in xs {
            let (xb, xo, xl) = self.views[x];
            assert!(
                xb != yb || xo + xl <= yo || yo + yl <= xo,
                "a step reads and writes overlapping memory"
            );
        }
        let bufs = self.bufs.as_mut_ptr();
        // SAFETY: every range lies inside its buffer (built so in `new`), the written range
        // overlaps none of the read ones (checked above), and all borrows end with `self`'s.
        unsafe {
            let base = |b: usize| (*bufs.add(b)).as_mut_ptr();
            let ins = xs
                .iter()
                .map(|&x| {
                    let (b, o, l) = self.views[x];
                    std::slice::from_raw_parts(base(b).add(o) as *const f32, l)
                })
                .collect();
            (ins, std::slice::from_raw_parts_mut(base(yb).add(yo), yl))
        }
    }

    pub(super) fn pair(&mut self, x: usize, y: usize) -> (&[f32], &mut [f32]) {
        let (mut ins, out) = self.io(&[x], y);
        (ins.remove(0), out)
    }
}
