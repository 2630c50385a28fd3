//! Unit tests of `camera`.

use super::*;

/// Five workers of a 2 x 10 image (two rows each): w0 relays w1 and
/// w2, w1 relays w3 and w4.
fn subtree() -> Subtree {
    let leaf = |index| tree::Node {
        index,
        children: Vec::new(),
    };
    let root = tree::Node {
        index: 0,
        children: vec![
            tree::Node {
                index: 1,
                children: vec![leaf(3), leaf(4)],
            },
            leaf(2),
        ],
    };
    let addrs = Arc::new((0..5).map(|i| format!("w{i}")).collect());
    Subtree::new(&root, &addrs, (2, 10), 3, (Some(1.0), false))
}

fn ld(rows: u32) -> bytes::Bytes {
    codec::pack_f32(&vec![0.5; rows as usize * 2 * 3])
}

/// w0's answer with `below` answering and `left_out`.
fn reply(s: &Subtree, below: &[&str], left_out: &[&str]) -> pb::IterationReply {
    pb::IterationReply {
        iteration: 3,
        ld: ld(2),
        seconds: 1.0,
        below: below
            .iter()
            .map(|&a| {
                let (first, rows) = s.rows.get(a).copied().unwrap_or((0, 2));
                pb::Began {
                    address: a.into(),
                    ld_first_row: first,
                    ld_rows: rows,
                    ld: ld(rows),
                    seconds: 1.0,
                    ..Default::default()
                }
            })
            .collect(),
        left_out: left_out.iter().map(|a| a.to_string()).collect(),
        ..Default::default()
    }
}

/// A root's answer holds every worker of its subtree once with its own
/// rows, or leaves it (or a relay above it) out; anything else is the
/// root's fault, named.
#[test]
fn a_root_answers_for_its_whole_subtree_or_is_at_fault() {
    let s = subtree();
    let all = ["w1", "w3", "w4", "w2"];
    let (a, seconds) = s.check(reply(&s, &all, &[])).unwrap();
    let firsts: Vec<u32> = a.rows.iter().map(|l| l.first).collect();
    assert_eq!(firsts, [0, 2, 6, 8, 4]);
    assert!(a.rows.iter().all(|l| l.ld.len() == 12) && a.left_out.is_empty());
    assert_eq!(seconds, 5.0);
    // w1 left out: w3 and w4, below it, need not answer.
    let (a, _) = s.check(reply(&s, &["w2"], &["w1"])).unwrap();
    assert_eq!((a.rows.len(), a.left_out), (2, vec!["w1".to_string()]));
    let faults: [(&[&str], &[&str], &str); 5] = [
        (
            &["w1", "w3", "w2"],
            &[],
            "neither answered for w4 nor left it out",
        ),
        (
            &["w1", "w3", "w4", "w2", "w2"],
            &[],
            "answered for w2 twice",
        ),
        (
            &["w1", "w3", "w4", "w2", "w9"],
            &[],
            "answered for w9, not below it",
        ),
        (&all, &["w2"], "left out w2"),
        (&["w1", "w3", "w4"], &["w7"], "left out w7"),
    ];
    for (below, left, says) in faults {
        let e = s.check(reply(&s, below, left)).err().unwrap();
        assert_eq!(e.code, tonic::Code::DataLoss);
        assert!(e.message.contains(says), "{}: {says}", e.message);
    }
    let mut r = reply(&s, &all, &[]);
    r.below[2].ld_first_row = 2;
    let e = s.check(r).err().unwrap();
    assert!(
        e.message
            .contains("for w4 twice or for rows [2, +2), not [8, +2)"),
        "{}",
        e.message
    );
    let mut r = reply(&s, &all, &[]);
    r.below[1].ld = ld(1);
    assert_eq!(s.check(r).err().unwrap().code, tonic::Code::DataLoss);
    // Radii: each 0 or within the largest a footprint gives, and only
    // if asked for.
    let mut r = reply(&s, &all, &[]);
    r.below[0].radii = codec::pack_f32(&[0.5, 1.0, 0.0, 0.1]);
    let (a, _) = s.check(r.clone()).unwrap();
    assert_eq!(a.rows[1].radii, [0.5, 1.0, 0.0, 0.1]);
    assert!(a.rows[0].radii.is_empty());
    r.below[0].radii = codec::pack_f32(&[0.5, 1.5, 0.0, 0.1]);
    let e = s.check(r.clone()).err().unwrap();
    assert!(
        e.message
            .contains("the radius 1.5 of region 1 of row 2 on is past the largest, 1"),
        "{}",
        e.message
    );
    let mut fixed = subtree();
    fixed.max = None;
    let e = fixed.check(r).err().unwrap();
    assert!(e.message.contains("not asked for"), "{}", e.message);
    let mut r = reply(&s, &all, &[]);
    r.iteration = 2;
    let e = s.check(r).err().unwrap();
    assert!(
        e.message.contains("answered iteration 2 for 3"),
        "{}",
        e.message
    );
}
