//! `sppm bench model`: one weak-scaling iteration of a cluster larger than
//! this machine, built only from terms measured here (each [`Terms`] field
//! names the run it comes from), with what remains assumed in [`Shape`].
//!
//! One iteration with N workers, each of P cores tracing p photons per
//! core (n = p P photons per worker, the same for every N):
//!
//!   T(N) = t_cam / P + max(n t_photon, D(N)) + t_radii(N) + t_take(N) + t_merge
//!
//! - t_cam / P: the camera pass, every worker all of it, on its P cores.
//! - n t_photon: tracing, the same on every worker.
//! - D(N) = N c_w: the coordinator's CPU calling N workers (their jobs,
//!   `sppm::run::default_jobs`: 2 to 4 a worker, the first of them with
//!   the camera pass; and without a tree their camera passes); hidden
//!   behind the tracing while shorter.
//! - t_radii(N): the radii down the tree (with `BeginIteration`): C copies of B_r
//!   bytes on the coordinator's link of L bytes/s, then at each relay its
//!   k children's copies at once on its link (k B_r / L), and a one-way
//!   latency a hop; without a tree, N copies on the coordinator's link.
//! - t_take(N): the partials up the aggregation tree, in S stripes of
//!   regions, each up a tree of its own (`cluster::tree::striped` with the
//!   run's fan-ins; S = 1 without a tree). The trees go up at once; a
//!   worker that relays in several of them carries all their children at
//!   once. A node's time is its slowest child's, then the bytes of all its
//!   children over all its trees on its link (k_all B_p / S / L, and never
//!   less than B_p / L: each child sends its S stripes at once on its own
//!   link), decoded and added on its P cores (k_all c_relay / S / P, as
//!   `service::relay::add_up` does them: all at once on the pool; never
//!   less than one stripe's decode, t_dec / S), its stripes' sums encoded
//!   (t_enc / S each), and a round trip (2 l). A leaf's is t_take1 -
//!   t_dec: its scan and encode of the whole partial. The coordinator then
//!   takes its C roots' stripes, C B_p bytes, decoding them one after
//!   another on its own cores (this machine's), without the add and
//!   encode.
//! - t_merge: the coordinator's merge, the same for any N.
//!
//! Efficiency is T(1) / T(N): weak scaling, the same work per worker.

use crate::cluster::tree;

/// The measured terms, seconds and bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct Terms {
    /// Core-seconds per photon traced: `bench scaling --workers 1` (the
    /// batches' wall time x threads / photons).
    pub photon: f64,
    /// Core-seconds of one camera pass of the image (the same run: the
    /// camera pass's wall time x threads).
    pub camera: f64,
    /// One partial taken from one worker on loopback: the worker's scan
    /// and encode, the transfer, our decode and check (the same run).
    pub take_one: f64,
    /// Bytes of one partial (the same run: bytes received less the
    /// image's direct light, 12 bytes a pixel).
    pub partial_bytes: f64,
    /// Bytes of the radii sent to one worker (the same run: bytes sent).
    pub radii_bytes: f64,
    /// The coordinator's merge (the same run).
    pub merge: f64,
    /// Decoding and checking one partial: the load test's (`--replay`)
    /// one-worker row.
    pub decode: f64,
    /// Core-seconds a relay spends on each child's partial (decode and
    /// add), and the seconds it takes to encode its sum: `cargo bench -p
    /// sppm-worker --bench partial` (its relay of 16 children, x its
    /// cores / 16; its encode and protobuf).
    pub relay_child: f64,
    pub encode: f64,
    /// The coordinator's CPU seconds per worker and iteration (its calls:
    /// the camera pass and the worker's jobs, `sppm::run::default_jobs`),
    /// and per iteration besides: a line through the load test's rows (cpu
    /// over workers). Per worker, not per job: the jobs a worker gets
    /// change with the count, and a call costs about the same whatever it
    /// carries.
    pub cpu_per_worker: f64,
    pub cpu_fixed: f64,
    /// The run's regions (its pixels): the default photons an iteration.
    pub regions: f64,
}

/// The cluster modelled; `latency` is the one term not measured (netem is
/// not in this machine kind's kernel).
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    pub cores: u32,
    pub photons_per_core: u64,
    /// Bytes per second of every link, as shaped in the namespace run.
    pub link: f64,
    /// One-way latency, seconds: assumed.
    pub latency: f64,
    pub fan_in: usize,
    pub coordinator_fan_in: usize,
    /// Stripes of the take (`sppm render --take-stripes`).
    pub stripes: usize,
}

/// One modelled worker count.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub workers: usize,
    pub seconds: f64,
    pub efficiency: f64,
    pub camera: f64,
    pub trace: f64,
    pub dispatch: f64,
    pub radii: f64,
    pub take: f64,
    pub merge: f64,
    /// The coordinator's CPU seconds, and their share of the iteration.
    pub coordinator_cpu: f64,
    pub coordinator_share: f64,
    /// The term that grew most from one worker.
    pub limit: &'static str,
}

/// What each worker relays over all the trees of a striped take: its
/// children, and the trees it has any in.
struct Load {
    children: Vec<usize>,
    trees: Vec<usize>,
}

impl Load {
    fn of(trees: &[Vec<tree::Node>], workers: usize) -> Load {
        fn walk(n: &tree::Node, l: &mut Load) {
            if !n.children.is_empty() {
                l.children[n.index] += n.children.len();
                l.trees[n.index] += 1;
            }
            n.children.iter().for_each(|c| walk(c, l));
        }
        let mut l = Load {
            children: vec![0; workers],
            trees: vec![0; workers],
        };
        trees.iter().flatten().for_each(|n| walk(n, &mut l));
        l
    }
}

/// The take's time up the tree under `node`, of `stripes` stripes.
fn node_time(node: &tree::Node, t: &Terms, s: &Shape, load: &Load, stripes: f64) -> f64 {
    let leaf = (t.take_one - t.decode).max(0.0);
    if node.children.is_empty() {
        return leaf;
    }
    let k = load.children[node.index] as f64 / stripes;
    let slowest = node
        .children
        .iter()
        .map(|c| node_time(c, t, s, load, stripes))
        .fold(leaf, f64::max);
    let link = k.max(1.0) * t.partial_bytes / s.link;
    let relay = (k * t.relay_child / s.cores as f64).max(t.decode / stripes);
    let encode = load.trees[node.index] as f64 * t.encode / stripes;
    slowest + link + relay + encode + 2.0 * s.latency
}

/// The stripes a take of `workers` uses: as `sppm::photons::photon_pass`,
/// only with a tree.
pub fn stripes_for(workers: usize, s: &Shape) -> usize {
    if tree::has_relays(workers, s.coordinator_fan_in, s.fan_in) {
        s.stripes.max(1)
    } else {
        1
    }
}

/// The take's time for `workers`: up the trees, then the coordinator's.
pub fn take_time(workers: usize, t: &Terms, s: &Shape) -> f64 {
    let stripes = stripes_for(workers, s);
    let trees = tree::striped(workers, s.coordinator_fan_in, s.fan_in, stripes);
    let load = Load::of(&trees, workers);
    let roots = trees.first().map_or(0, |t| t.len()) as f64;
    let slowest = trees
        .iter()
        .flatten()
        .map(|n| node_time(n, t, s, &load, stripes as f64))
        .fold(0.0, f64::max);
    slowest + roots * t.partial_bytes / s.link + roots * t.decode + 2.0 * s.latency
}

/// The radii's time down the tree to the last worker.
pub fn radii_time(workers: usize, t: &Terms, s: &Shape) -> f64 {
    let hop = |k: usize| k as f64 * t.radii_bytes / s.link + s.latency;
    let top = tree::tree(workers, s.coordinator_fan_in, s.fan_in);
    if top.iter().all(|n| n.children.is_empty()) {
        return hop(workers);
    }
    fn below(n: &tree::Node, hop: &dyn Fn(usize) -> f64) -> f64 {
        if n.children.is_empty() {
            return 0.0;
        }
        let deepest = n.children.iter().map(|c| below(c, hop));
        hop(n.children.len()) + deepest.fold(0.0, f64::max)
    }
    hop(top.len()) + top.iter().map(|n| below(n, &hop)).fold(0.0, f64::max)
}

/// One iteration of `workers`, its terms apart (the efficiency not set).
pub fn iteration(workers: usize, t: &Terms, s: &Shape) -> Row {
    let camera = t.camera / s.cores as f64;
    let trace = s.photons_per_core as f64 * t.photon;
    let dispatch = workers as f64 * t.cpu_per_worker;
    let radii = radii_time(workers, t, s);
    let take = take_time(workers, t, s);
    let seconds = camera + trace.max(dispatch) + radii + take + t.merge;
    let coordinator_cpu = t.cpu_fixed + dispatch;
    Row {
        workers,
        seconds,
        efficiency: 1.0,
        camera,
        trace,
        dispatch,
        radii,
        take,
        merge: t.merge,
        coordinator_cpu,
        coordinator_share: coordinator_cpu / seconds,
        limit: "tracing",
    }
}

/// The model's rows for `counts`.
pub fn model(t: &Terms, s: &Shape, counts: &[usize]) -> Vec<Row> {
    let one = iteration(1, t, s);
    counts
        .iter()
        .map(|&m| {
            let mut r = iteration(m, t, s);
            r.efficiency = one.seconds / r.seconds;
            let grew = [
                (
                    (r.trace.max(r.dispatch) - one.trace.max(one.dispatch)),
                    "the coordinator calling the workers",
                ),
                (r.radii - one.radii, "the radii down the tree"),
                (r.take - one.take, "the partials up the tree"),
            ];
            let (most, name) = grew
                .iter()
                .fold((0.0, "tracing"), |a, g| if g.0 > a.0 { *g } else { a });
            r.limit = if most > 0.01 * r.seconds {
                name
            } else {
                "tracing"
            };
            r
        })
        .collect()
}

/// The `measured` rows of a `scaling.csv`, each as column name -> text.
fn measured_rows(text: &str) -> Result<Vec<std::collections::HashMap<String, String>>, String> {
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<String> = lines
        .next()
        .ok_or("empty file: no header")?
        .split(',')
        .map(|c| c.trim().to_string())
        .collect();
    Ok(lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(|v| v.trim().to_string()))
                .collect()
        })
        .filter(|r: &std::collections::HashMap<String, String>| {
            r.get("kind").is_some_and(|k| k == "measured")
        })
        .collect())
}

/// Column `name` of `row` as a finite number >= 0.
fn number(row: &std::collections::HashMap<String, String>, name: &str) -> Result<f64, String> {
    let v = row.get(name).ok_or(format!("no column {name:?}"))?;
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite() && *x >= 0.0)
        .ok_or(format!("{name} {v:?} is not a number >= 0"))
}

/// A run's or a load test's CSV that does not hold the terms, and why.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ModelInputError(pub String);

/// The terms from a real run's `scaling.csv` (its one-worker row), a load
/// test's (a line through its rows' coordinator CPU over jobs), and the
/// partial bench's relay and encode.
pub fn terms(
    run: &str,
    replay: &str,
    relay_child: f64,
    encode: f64,
) -> Result<Terms, ModelInputError> {
    terms_of(run, replay, relay_child, encode).map_err(ModelInputError)
}

fn terms_of(run: &str, replay: &str, relay_child: f64, encode: f64) -> Result<Terms, String> {
    let rows = measured_rows(run).map_err(|e| format!("the run: {e}"))?;
    let one = rows
        .iter()
        .find(|r| r.get("workers").is_some_and(|w| w == "1"))
        .ok_or("the run: no measured row of 1 worker")?;
    let n = |c: &str| number(one, c).map_err(|e| format!("the run: {e}"));
    let threads = n("threads")?.max(1.0);
    let photons = n("photons_per_iteration")?.max(1.0);
    let pixels = n("pixels")?;
    let load = measured_rows(replay).map_err(|e| format!("the load test: {e}"))?;
    let points = load
        .iter()
        .map(|r| Ok((number(r, "workers")?, number(r, "coordinator_cpu_seconds")?)))
        .collect::<Result<Vec<_>, String>>()
        .map_err(|e| format!("the load test: {e}"))?;
    if points.len() < 2 {
        return Err("the load test: fewer than 2 measured rows to fit a line through".into());
    }
    let (cpu_fixed, cpu_per_worker) = super::scaling::line(&points);
    Ok(Terms {
        photon: n("trace_wall")? * threads / photons,
        camera: n("camera_wall")? * threads,
        take_one: n("take_wall")?,
        // The direct light comes back too: 3 f32 a pixel.
        partial_bytes: (n("bytes_received_per_iteration")? - 12.0 * pixels).max(0.0),
        radii_bytes: n("bytes_sent_per_iteration")?,
        merge: n("merge_seconds_per_iteration")?,
        decode: n("check_seconds")?,
        relay_child,
        encode,
        cpu_per_worker: cpu_per_worker.max(0.0),
        cpu_fixed: cpu_fixed.max(0.0),
        regions: pixels.max(1.0),
    })
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    pub(in crate::bench) fn measured() -> Terms {
        Terms {
            photon: 4e-6,
            camera: 0.1,
            take_one: 0.03,
            partial_bytes: 8e6,
            radii_bytes: 6e5,
            merge: 0.02,
            decode: 0.015,
            relay_child: 0.032,
            encode: 0.01,
            cpu_per_worker: 4e-4,
            cpu_fixed: 0.05,
            regions: 262144.0,
        }
    }

    pub(in crate::bench) fn shape() -> Shape {
        Shape {
            cores: 16,
            photons_per_core: 65536,
            link: 1.25e9,
            latency: 1e-4,
            fan_in: 16,
            coordinator_fan_in: 16,
            stripes: 1,
        }
    }

    /// One worker: every term as measured; no tree up to the fan-in; one
    /// level of relays past it, whose time is its children's bytes one
    /// after another and their decodes and adds over its cores.
    #[test]
    fn the_model_adds_its_terms_and_the_tree_s_levels() {
        let (t, s) = (measured(), shape());
        let r = &model(&t, &s, &[1])[0];
        let trace = 65536.0 * 4e-6;
        let take1 = 0.015 + 8e6 / 1.25e9 + 0.015 + 2e-4;
        assert!((r.take - take1).abs() < 1e-12, "{}", r.take);
        let want = 0.1 / 16.0 + trace + 6e5 / 1.25e9 + 1e-4 + take1 + 0.02;
        assert!((r.seconds - want).abs() < 1e-12);
        assert_eq!(r.efficiency, 1.0);
        // 16 workers: the coordinator takes 16 partials itself.
        let take16 = 0.015 + 16.0 * (8e6 / 1.25e9 + 0.015) + 2e-4;
        assert!((take_time(16, &t, &s) - take16).abs() < 1e-12);
        // 17: worker 0 relays worker 16 first (one child: one decode).
        let relay = 0.015 + 8e6 / 1.25e9 + 0.015 + 0.01 + 2e-4;
        let take17 = relay + 16.0 * (8e6 / 1.25e9 + 0.015) + 2e-4;
        assert!((take_time(17, &t, &s) - take17).abs() < 1e-12);
        // 16 roots of 16 children each: 16 x 32 ms of cores over 16.
        let wide = 0.015 + 16.0 * 8e6 / 1.25e9 + 0.032 + 0.01 + 2e-4;
        let take272 = wide + 16.0 * (8e6 / 1.25e9 + 0.015) + 2e-4;
        assert!((take_time(272, &t, &s) - take272).abs() < 1e-12);
        // Striped, 16 stripes of 272: 16 trees, each worker relays in one
        // of them (16 children of 1/16 of a partial: one partial's bytes,
        // its cores' decodes over 16, one stripe's encode).
        let striped = Shape {
            stripes: 16,
            ..s.clone()
        };
        let wide = 0.015 + 8e6 / 1.25e9 + 0.032 / 16.0 + 0.01 / 16.0 + 2e-4;
        let take272 = wide + 16.0 * (8e6 / 1.25e9 + 0.015) + 2e-4;
        assert!((take_time(272, &t, &striped) - take272).abs() < 1e-12);
        // Without a tree, no stripes: 16 workers as before.
        assert_eq!(take_time(16, &t, &striped), take16);
        // The radii: 16 copies from the coordinator without a tree; with
        // one (17 workers, 16 roots), 16 copies to the roots, then worker
        // 0's one child.
        let hop = |k: f64| k * 6e5 / 1.25e9 + 1e-4;
        assert!((radii_time(16, &t, &s) - hop(16.0)).abs() < 1e-12);
        assert!((radii_time(17, &t, &s) - (hop(16.0) + hop(1.0))).abs() < 1e-12);
        // More workers never take less time; the efficiency falls.
        let rows = model(&t, &s, &[1, 4, 16, 64, 256]);
        assert!(rows.windows(2).all(|w| w[1].seconds >= w[0].seconds));
        assert!(rows[4].efficiency < rows[1].efficiency);
    }

    /// Jobs handed out past the tracing time hold the iteration, and the
    /// limit then names them.
    #[test]
    fn a_coordinator_slower_than_the_tracing_is_the_limit() {
        let (mut t, s) = (measured(), shape());
        t.cpu_per_worker = 4e-3;
        let r = &model(&t, &s, &[256])[0];
        assert!(r.dispatch > r.trace);
        assert_eq!(r.limit, "the coordinator calling the workers");
        assert!(r.coordinator_share > 0.5);
    }

    /// The terms come from the runs' CSVs; a missing row or column is named.
    #[test]
    fn terms_are_read_from_the_runs() {
        let run = "kind,workers,threads,photons_per_iteration,pixels,trace_wall,camera_wall,take_wall,\
                   bytes_received_per_iteration,bytes_sent_per_iteration,merge_seconds_per_iteration,check_seconds\n\
                   measured,1,2,1000,10,0.5,0.05,0.03,500,200,0.02,0.01\n";
        let replay =
            "kind,workers,jobs,coordinator_cpu_seconds\nmeasured,1,4,0.05\nmeasured,4,16,0.062\n";
        let t = terms(run, replay, 0.006, 0.011).unwrap();
        assert!((t.photon - 1e-3).abs() < 1e-12);
        assert!((t.camera - 0.1).abs() < 1e-12);
        assert_eq!(t.partial_bytes, 380.0);
        assert!((t.cpu_per_worker - 4e-3).abs() < 1e-9 && (t.cpu_fixed - 0.046).abs() < 1e-9);
        let e = terms_of(&run.replace("measured,1,", "measured,2,"), replay, 0.0, 0.0).unwrap_err();
        assert!(e.contains("no measured row of 1 worker"), "{e}");
        let e = terms_of(&run.replace("pixels", "pix"), replay, 0.0, 0.0).unwrap_err();
        assert!(e.contains("\"pixels\""), "{e}");
        let bad = "kind,workers,jobs,coordinator_cpu_seconds\nmeasured,1,4,x\nmeasured,1,4,1\n";
        let e = terms(run, bad, 0.0, 0.0).unwrap_err().to_string();
        assert!(e.starts_with("the load test:"), "{e}");
    }
}
