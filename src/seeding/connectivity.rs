//! Pore connectivity on the seeding lattice: which pore points belong to a cluster that
//! touches both faces normal to the flow axis.

use std::collections::VecDeque;

/// Face-connected (4/6-neighbour) clusters of `pore` on a grid (x fastest). Lateral axes wrap
/// where periodic. Along the flow axis a cluster is kept when it spans the grid from the inlet
/// face to the outlet face (it then percolates through the periodic image as well). Where the
/// flow axis is periodic too, a cluster joined across the flow-axis faces to a spanning one is
/// the same pore space and is kept with it: a path that winds once around the period crosses
/// the grid from face to face between two of its passages through the faces, so no other
/// cluster percolates.
pub fn percolating(
    pore: &[bool],
    dims: &[usize],
    periodic: &[bool],
    flow_axis: usize,
) -> Vec<bool> {
    let n = pore.len();
    let dim = dims.len();
    let strides: Vec<usize> = (0..dim).map(|a| dims[..a].iter().product()).collect();
    let mut label = vec![u32::MAX; n];
    let mut keep_label = Vec::new();
    let mut queue = VecDeque::new();
    for seed in 0..n {
        if !pore[seed] || label[seed] != u32::MAX {
            continue;
        }
        let id = keep_label.len() as u32;
        let (mut touches_inlet, mut touches_outlet) = (false, false);
        label[seed] = id;
        queue.push_back(seed);
        while let Some(i) = queue.pop_front() {
            for a in 0..dim {
                let k = (i / strides[a]) % dims[a];
                if a == flow_axis {
                    touches_inlet |= k == 0;
                    touches_outlet |= k == dims[a] - 1;
                }
                let wrap = periodic[a] && a != flow_axis;
                for step in [-1i64, 1] {
                    let kk = k as i64 + step;
                    let kk = if kk < 0 || kk >= dims[a] as i64 {
                        if !wrap {
                            continue;
                        }
                        kk.rem_euclid(dims[a] as i64)
                    } else {
                        kk
                    } as usize;
                    let j = i - k * strides[a] + kk * strides[a];
                    if pore[j] && label[j] == u32::MAX {
                        label[j] = id;
                        queue.push_back(j);
                    }
                }
            }
        }
        keep_label.push(touches_inlet && touches_outlet);
    }
    if periodic[flow_axis] {
        keep_joined_across_the_flow_faces(pore, dims, &strides, flow_axis, &label, &mut keep_label);
    }
    label
        .iter()
        .map(|&l| l != u32::MAX && keep_label[l as usize])
        .collect()
}

/// Marks kept every cluster joined, through pore pairs facing each other across the periodic
/// flow-axis faces (directly or through other clusters), to a kept one.
fn keep_joined_across_the_flow_faces(
    pore: &[bool],
    dims: &[usize],
    strides: &[usize],
    flow_axis: usize,
    label: &[u32],
    keep_label: &mut [bool],
) {
    let mut parent: Vec<u32> = (0..keep_label.len() as u32).collect();
    fn root(parent: &mut [u32], mut l: u32) -> u32 {
        while parent[l as usize] != l {
            let up = parent[parent[l as usize] as usize];
            parent[l as usize] = up;
            l = up;
        }
        l
    }
    let last = (dims[flow_axis] - 1) * strides[flow_axis];
    for i in 0..pore.len() {
        let on_inlet_face = (i / strides[flow_axis]).is_multiple_of(dims[flow_axis]);
        if !on_inlet_face || !pore[i] || !pore[i + last] {
            continue;
        }
        let (a, b) = (
            root(&mut parent, label[i]),
            root(&mut parent, label[i + last]),
        );
        if a != b {
            let kept = keep_label[a as usize] || keep_label[b as usize];
            parent[b as usize] = a;
            keep_label[a as usize] = kept;
        }
    }
    for l in 0..keep_label.len() as u32 {
        let r = root(&mut parent, l);
        keep_label[l as usize] = keep_label[r as usize];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_only_spanning_clusters() {
        // 6 x 4 grid, flow along x. Row 1 is a through channel; (2..4, 3) is an isolated pocket.
        let dims = [6, 4];
        let mut pore = vec![false; 24];
        for i in 0..6 {
            pore[6 + i] = true;
        }
        pore[3 * 6 + 2] = true;
        pore[3 * 6 + 3] = true;
        let keep = percolating(&pore, &dims, &[true, false], 0);
        assert!((0..6).all(|i| keep[6 + i]));
        assert!(!keep[3 * 6 + 2] && !keep[3 * 6 + 3]);
        // A channel broken in the middle does not percolate.
        pore[6 + 3] = false;
        let keep = percolating(&pore, &dims, &[true, false], 0);
        assert!(keep.iter().all(|&k| !k));
    }

    #[test]
    fn a_cluster_joined_across_the_periodic_flow_faces_is_kept() {
        // 6 x 4, flow along x. Row y = 0 spans, with a branch (0, 1)-(0, 2); the pocket
        // (4, 2)-(5, 2) touches only the outlet face and meets the branch across the faces.
        let dims = [6, 4];
        let at = |x: usize, y: usize| y * 6 + x;
        let mut pore = vec![false; 24];
        for x in 0..6 {
            pore[at(x, 0)] = true;
        }
        for (x, y) in [(0, 1), (0, 2), (4, 2), (5, 2)] {
            pore[at(x, y)] = true;
        }
        let periodic = percolating(&pore, &dims, &[true, false], 0);
        assert!(periodic[at(4, 2)] && periodic[at(5, 2)] && periodic[at(0, 2)]);
        // With reservoirs instead of a periodic flow axis the pocket is a dead end cut off at
        // the outlet face.
        let bounded = percolating(&pore, &dims, &[false, false], 0);
        assert!(!bounded[at(4, 2)] && !bounded[at(5, 2)] && bounded[at(0, 2)]);
    }

    #[test]
    fn lateral_periodic_wrap_connects() {
        // 3 x 3, flow along x. Row y = 2 spans; (0,0) touches it only through the y wrap.
        let dims = [3, 3];
        let at = |x: usize, y: usize| y * 3 + x;
        let mut pore = vec![false; 9];
        for (x, y) in [(0, 0), (0, 2), (1, 2), (2, 2)] {
            pore[at(x, y)] = true;
        }
        let with_wrap = percolating(&pore, &dims, &[false, true], 0);
        let without = percolating(&pore, &dims, &[false, false], 0);
        assert!(with_wrap[at(0, 0)] && with_wrap[at(2, 2)]);
        assert!(!without[at(0, 0)] && without[at(2, 2)]);
    }
}
