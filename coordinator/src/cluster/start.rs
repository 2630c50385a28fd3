//! A render's first workers: every named one connected, then sent the
//! scene, each at once, and those that describe the scene as most do
//! kept.

use super::ClusterError;
use super::connect::{self, ConnectError, Credentials, WorkerConn};
use sppm_proto::pb;

/// Connects to every named worker at once (a black-holed address costs
/// its connect timeout once, not once per address before it). One that
/// cannot be reached is named and left out: the image does not depend on
/// how many workers make it. Fails only when none can be reached.
pub(super) async fn connect_all(
    addrs: &[String],
    creds: &Credentials,
) -> Result<Vec<WorkerConn>, ClusterError> {
    let tried = futures::future::join_all(addrs.iter().map(|a| connect::connect(a, creds))).await;
    let (mut workers, mut errors) = (Vec::new(), Vec::new());
    for t in tried {
        match t {
            Ok(w) => workers.push(w),
            Err(e) => errors.push(e),
        }
    }
    if workers.is_empty() && !errors.is_empty() {
        // The first is the render's error; the others are named before it.
        for e in &errors[1..] {
            eprintln!("sppm: {e}");
        }
        return Err(errors.swap_remove(0).into());
    }
    for e in errors {
        tracing::warn!(error = %e, "left out of the render");
        eprintln!("sppm: {e}; left out of the render");
    }
    Ok(workers)
}

/// Loads the scene on every worker at the start of a render. A worker
/// that cannot, or that describes a scene no other worker sees (an
/// infinite diameter from one faulty worker sized the whole render), is
/// left out with a warning; the scene refused as invalid, or no worker
/// left, ends the render. Returns the workers kept and the scene's info as
/// most of them describe it.
pub(super) async fn load_everywhere(
    workers: Vec<WorkerConn>,
    scene: &pb::SceneBundle,
    hash: &[u8; 32],
) -> Result<(Vec<WorkerConn>, pb::SceneInfo), ClusterError> {
    // All at once: one stuck worker costs LOAD_TIMEOUT once.
    let tried = futures::future::join_all(workers.into_iter().map(|mut w| async move {
        let r = connect::load_scene(&mut w, scene, hash).await;
        (w, r)
    }))
    .await;
    let mut loaded = Vec::new();
    let mut first_error = None;
    for (w, r) in tried {
        match r {
            Ok(info) => loaded.push((w, info)),
            Err(e @ ConnectError::Scene(_)) => return Err(e.into()),
            Err(e) => {
                tracing::warn!(worker = %w.addr, error = %e, "left out of the render");
                eprintln!("sppm: {e}; left out of the render");
                first_error.get_or_insert(e);
            }
        }
    }
    // The description most workers give; the first of them on a tie.
    let agree = |i: &pb::SceneInfo| {
        loaded
            .iter()
            .filter(|(_, j)| connect::same_scene(i, j))
            .count()
    };
    let Some(info) = loaded
        .iter()
        .map(|(_, i)| i)
        .rev()
        .max_by_key(|i| agree(i))
        .cloned()
    else {
        return Err(match first_error {
            Some(e) => e.into(),
            None => ClusterError::NoWorkers(
                "no workers: give --workers N, --connect or --listen".into(),
            ),
        });
    };
    let agreeing = agree(&info);
    let mut kept = Vec::new();
    for (w, i) in loaded {
        if connect::same_scene(&i, &info) {
            kept.push(w);
        } else {
            tracing::warn!(worker = %w.addr, "its scene info differs from the others'; left out");
            eprintln!(
                "sppm: worker {}: describes the scene otherwise than {} other worker(s); left out of the render",
                w.addr, agreeing
            );
        }
    }
    Ok((kept, info))
}
