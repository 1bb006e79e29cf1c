//! Per-track timelines of the 3D point's source and error, for the tracks that had a gross error
//! (over 0.5 m): where the tails of `rotrack eval --points` come from.
//!
//! `cargo run --release -p rotrack-tests --example point_trace -- <seq dir> <results.txt> <points.csv>`
//!
//! One character per frame: the source (`c` centre, `k` kept offset, `n` new mask, `h` held, `p`
//! predicted, `d` depth layer, `x` no depth), upper case for an error over 0.5 m, `~` for one over
//! 0.2 m; the line below says whether the true point was hidden (`H`) or visible (`.`) on that
//! frame. A blank: the track was not paired with a true box that frame.
use std::collections::BTreeMap;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let gt = rotrack::eval::read_gt_targets(a[1].as_ref())?;
    let tracks = rotrack_viz::read_run(a[2].as_ref(), Some(a[3].as_ref()))?;
    let recs = rotrack::eval::pair_points(&tracks, &gt);
    let mut by: BTreeMap<u64, Vec<&rotrack::eval::PointRecord>> = BTreeMap::new();
    for r in &recs {
        by.entry(r.id).or_default().push(r);
    }
    for (id, rs) in by {
        let gross = rs
            .iter()
            .filter(|r| rotrack::eval::points::point_distance(r) > 0.5)
            .count();
        if gross == 0 {
            continue;
        }
        let (f0, f1) = (rs[0].frame, rs[rs.len() - 1].frame);
        let mut src = vec![' '; (f1 - f0 + 1) as usize];
        let mut hid = vec![' '; src.len()];
        for r in &rs {
            let e = rotrack::eval::points::point_distance(r);
            let c = match r.source.map(|s| s.name()) {
                Some("center") => 'c',
                Some("kept-offset") => 'k',
                Some("new-mask") => 'n',
                Some("held") => 'h',
                Some("predicted") => 'p',
                Some("depth-layer") => 'd',
                _ => 'x',
            };
            let i = (r.frame - f0) as usize;
            src[i] = if e > 0.5 {
                c.to_ascii_uppercase()
            } else if e > 0.2 {
                '~'
            } else {
                c
            };
            hid[i] = if r.occluded { 'H' } else { '.' };
        }
        println!("track {id} frames {f0}-{f1} gross {gross}/{}", rs.len());
        for (s, h) in src.chunks(100).zip(hid.chunks(100)) {
            println!(
                "  {}\n  {}",
                s.iter().collect::<String>(),
                h.iter().collect::<String>()
            );
        }
    }
    Ok(())
}
