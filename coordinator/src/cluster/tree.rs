//! The aggregation tree of a photon pass's partials: which workers the
//! coordinator takes partials from, and whose partials each of those takes
//! and adds up on the way (docs/design.md, "One SPPM iteration"). An
//! F-ary heap over the live workers with C roots: workers 0..C answer the
//! coordinator, worker i relays workers C + F i .. C + F (i + 1). The
//! coordinator then receives at most C partials and no worker takes more
//! than F, whatever the number of workers; the depth is about log_F of it.
//! C = F is the plain F-ary heap. The default C = 1 keeps the coordinator's
//! own work flat in the worker count (`benches/HISTORY.md`, the load test: it
//! decodes one image's partial an iteration, where C = 2 decodes two),
//! at the price of every photon behind one root per stripe (the stripes'
//! trees have different roots, `striped`).
//!
//! Steps 1 and 3 of an SPPM/PPM iteration: the trees the calls go down and the partials come up (docs/design.md, "The iteration, step by step").

use sppm_proto::pb;

/// A worker (its index among the live ones) and the subtree it relays.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Node {
    pub index: usize,
    pub children: Vec<Node>,
}

/// The top nodes for `workers` workers, at most `top` of them, each
/// relaying at most `fan_in`; every worker is in exactly one node.
/// `fan_in` below 2, or no more workers than `top`: no tree, every worker
/// answers the coordinator itself.
pub fn tree(workers: usize, top: usize, fan_in: usize) -> Vec<Node> {
    fn node(index: usize, workers: usize, top: usize, fan_in: usize) -> Node {
        let first = top + fan_in * index;
        Node {
            index,
            children: (first..(first + fan_in).min(workers))
                .map(|c| node(c, workers, top, fan_in))
                .collect(),
        }
    }
    if !has_relays(workers, top, fan_in) {
        return (0..workers)
            .map(|index| Node {
                index,
                children: Vec::new(),
            })
            .collect();
    }
    let top = top.max(1);
    (0..top).map(|i| node(i, workers, top, fan_in)).collect()
}

/// One tree per stripe of a striped take (`PartialRequest.stripe`): each
/// [`tree`], with the workers rotated by `stripes` evenly spaced steps, so
/// that the relays of different stripes are different workers while there
/// are enough of them. A relay then adds about F children's stripes in
/// one or two of the trees, not F whole partials: its link carries about
/// one partial's bytes in all, whatever F, and the trees go up at once.
pub fn striped(workers: usize, top: usize, fan_in: usize, stripes: usize) -> Vec<Vec<Node>> {
    fn rotate(n: &Node, by: usize, workers: usize) -> Node {
        Node {
            index: (n.index + by) % workers,
            children: n.children.iter().map(|c| rotate(c, by, workers)).collect(),
        }
    }
    let base = tree(workers, top, fan_in);
    (0..stripes.max(1))
        .map(|k| {
            let by = k * workers / stripes.max(1);
            base.iter().map(|n| rotate(n, by, workers.max(1))).collect()
        })
        .collect()
}

/// The fewest workers that make a tree, whatever `top`: between two
/// workers a relay costs more than the coordinator saves taking one
/// partial less (benches/HISTORY.md, "The camera pass down the tree": two
/// one-thread workers on two cores, 0.62-0.78 of twice one with the one
/// relaying the other, 0.66-0.87 without).
pub const TREE_FROM: usize = 3;

/// Whether `workers` workers with `top` roots and `fan_in` make a tree
/// with relays (else every worker answers the coordinator itself): more
/// workers than `top` roots, and at least [`TREE_FROM`].
pub fn has_relays(workers: usize, top: usize, fan_in: usize) -> bool {
    fan_in >= 2 && workers > top.max(1) && workers >= TREE_FROM
}

/// `node`'s children as a relay's request names them.
pub fn children(node: &Node, addrs: &[String]) -> Vec<pb::Relay> {
    node.children
        .iter()
        .map(|c| pb::Relay {
            address: addrs[c.index].clone(),
            children: children(c, addrs),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all(nodes: &[Node], out: &mut Vec<usize>) {
        for n in nodes {
            out.push(n.index);
            all(&n.children, out);
        }
    }

    #[test]
    fn every_worker_once_and_at_most_fan_in_partials_anywhere() {
        for workers in [1, 2, 3, 4, 5, 16, 17, 64, 256, 300] {
            for (c, fan_in) in [(2, 2), (3, 3), (4, 4), (16, 16), (1, 16), (2, 16), (1, 2)] {
                let top = tree(workers, c, fan_in);
                // Two workers answer the coordinator themselves.
                assert!(top.len() <= c.max(workers.min(2)), "{workers} {c} {fan_in}");
                let mut seen = Vec::new();
                all(&top, &mut seen);
                seen.sort_unstable();
                assert_eq!(seen, (0..workers).collect::<Vec<_>>());
                fn widest(n: &Node) -> usize {
                    n.children
                        .iter()
                        .map(widest)
                        .max()
                        .unwrap_or(0)
                        .max(n.children.len())
                }
                assert!(
                    top.iter().all(|n| widest(n) <= fan_in),
                    "{workers} {fan_in}"
                );
            }
        }
        // No tree when the coordinator can take every partial itself, or
        // of two workers.
        assert!(tree(16, 16, 16).iter().all(|n| n.children.is_empty()));
        assert!(tree(2, 1, 16).iter().all(|n| n.children.is_empty()));
        assert_eq!(tree(3, 1, 16)[0].children.len(), 2);
        assert!(tree(5, 5, 0).iter().all(|n| n.children.is_empty()));
        assert!(tree(5, 1, 0).iter().all(|n| n.children.is_empty()));
        // One root: worker 0 relays 1..=16, worker 1 relays 17..=32.
        let t = tree(40, 1, 16);
        assert_eq!(t.len(), 1);
        assert_eq!(t[0].children.len(), 16);
        assert_eq!(t[0].children[0].children[0].index, 17);
        assert_eq!(t[0].children[1].children.len(), 7);
        // Three levels of two: 0 relays 2 and 3, 2 relays 6.
        let t = tree(7, 2, 2);
        assert_eq!((t.len(), t[0].index, t[1].index), (2, 0, 1));
        let addrs: Vec<String> = (0..7).map(|i| format!("w{i}")).collect();
        let c = children(&t[0], &addrs);
        assert_eq!((c[0].address.as_str(), c[1].address.as_str()), ("w2", "w3"));
        assert_eq!(c[0].children[0].address, "w6");
    }

    /// Every stripe's tree holds every worker once; with 16 stripes of 256
    /// workers, no worker relays in more than one tree, and 16 children at
    /// most in all.
    #[test]
    fn striped_trees_spread_the_relays() {
        for (workers, stripes) in [(1, 4), (3, 16), (17, 16), (64, 16), (256, 16), (256, 1)] {
            let trees = striped(workers, 2, 16, stripes);
            assert_eq!(trees.len(), stripes);
            let mut children = vec![0; workers];
            for t in &trees {
                let mut seen = Vec::new();
                all(t, &mut seen);
                seen.sort_unstable();
                assert_eq!(seen, (0..workers).collect::<Vec<_>>());
                fn count(n: &Node, c: &mut [usize]) {
                    c[n.index] += n.children.len();
                    n.children.iter().for_each(|k| count(k, c));
                }
                t.iter().for_each(|n| count(n, &mut children));
            }
            if workers >= 64 && stripes == 16 {
                assert!(children.iter().all(|&c| c <= 16), "{workers}: {children:?}");
            }
        }
    }
}
