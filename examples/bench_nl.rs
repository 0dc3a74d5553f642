use porekit::math::{Domain, Vector};
use porekit::neighbors::{CellList, NeighborList};
use std::time::Instant;
fn main() {
    let n = 64usize;
    let mut pts = Vec::new();
    for z in 0..n { for y in 0..n { for x in 0..n { pts.push(Vector::<3>::new(x as f64 + 0.5, y as f64 + 0.5, z as f64 + 0.5)); } } }
    let d = Domain::<3>::new(Vector::<3>::zeros(), Vector::<3>::new(n as f64, n as f64, n as f64), [true, false, false]);
    for _ in 0..3 {
        let t = Instant::now();
        let c = CellList::new(&pts, &d, 3.1).unwrap();
        let t1 = t.elapsed().as_secs_f64();
        let nl = NeighborList::from_cells(&c, &pts, 0..pts.len());
        let t2 = t.elapsed().as_secs_f64();
        let mut cnt = 0usize;
        let t3 = Instant::now();
        for i in 0..pts.len() { c.for_each_near(&pts[i], |_, _, _| cnt += 1); }
        println!("bin {t1:.3}s list {:.3}s ({} pairs), serial scan {:.3}s", t2 - t1, nl.indices.len(), t3.elapsed().as_secs_f64());
    }
}
