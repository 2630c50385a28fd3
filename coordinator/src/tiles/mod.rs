//! Tiled integrators (the path tracer): the image cut into tiles, handed
//! from one queue to whichever worker is free, checked on arrival and
//! assembled. A worker that fails loses its tile to the others.

use crate::output::Image;
use crate::pool::WorkerConn;
use sppm_proto::pb;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

/// A rectangle [x0, x1) x [y0, y1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Rect {
    pub fn pixels(&self) -> u64 {
        (self.x1 - self.x0) as u64 * (self.y1 - self.y0) as u64
    }
}

/// Row-major tiles of side `size` covering a `width` x `height` image.
pub fn tiles(width: u32, height: u32, size: u32) -> Vec<Rect> {
    let mut out = Vec::new();
    for y0 in (0..height).step_by(size as usize) {
        for x0 in (0..width).step_by(size as usize) {
            out.push(Rect {
                x0,
                y0,
                x1: (x0 + size).min(width),
                y1: (y0 + size).min(height),
            });
        }
    }
    out
}

#[derive(Debug, thiserror::Error)]
pub enum TileError {
    #[error("every worker failed; the last said: {0}")]
    NoWorkers(String),
    #[error("the workers refused the request: {0}")]
    Refused(String),
}

/// Per-worker accounting for the summary.
#[derive(Clone, Debug, Default)]
pub struct WorkerStats {
    pub addr: String,
    pub tiles: u64,
    pub samples: u64,
    pub seconds: f64,
    pub failures: u64,
}

/// Checks a worker's answer against what was asked; `Err` names the fault.
pub fn check_result(r: &pb::TileResult, asked: &Rect) -> Result<Vec<f32>, String> {
    let got = Rect {
        x0: r.x0,
        y0: r.y0,
        x1: r.x1,
        y1: r.y1,
    };
    if got != *asked {
        return Err(format!("answered tile {got:?} for {asked:?}"));
    }
    let n = asked.pixels() as usize * 3;
    if r.rgb.len() != n * 4 {
        return Err(format!(
            "sent {} bytes of radiance for {} values",
            r.rgb.len(),
            n
        ));
    }
    let rgb: Vec<f32> = r
        .rgb
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    if let Some(v) = rgb.iter().find(|v| !v.is_finite() || **v < 0.0) {
        return Err(format!(
            "sent radiance {v}, which is not finite and non-negative"
        ));
    }
    Ok(rgb)
}

/// Renders every tile of `template`'s image on `workers`. `progress` is
/// called with the samples of each finished tile.
pub async fn render(
    workers: Vec<WorkerConn>,
    template: pb::TileRequest,
    tile_size: u32,
    progress: impl Fn(u64) + Send + Sync + 'static,
) -> Result<(Image, Vec<WorkerStats>), TileError> {
    let (w, h) = (template.width, template.height);
    let all = tiles(w, h, tile_size);
    let total = all.len();
    let queue = Arc::new(Mutex::new(VecDeque::from(all)));
    // Tiles not yet assembled: a worker with nothing to take waits while
    // this is positive, in case a failing worker gives its tile back.
    let remaining = Arc::new(std::sync::atomic::AtomicUsize::new(total));
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<(Rect, Vec<f32>)>();
    let progress = Arc::new(progress);
    let mut tasks = Vec::new();
    for mut conn in workers {
        let (queue, tx, template, progress) = (
            queue.clone(),
            tx.clone(),
            template.clone(),
            progress.clone(),
        );
        let remaining = remaining.clone();
        tasks.push(tokio::spawn(async move {
            let mut stats = WorkerStats {
                addr: conn.addr.clone(),
                ..Default::default()
            };
            loop {
                let next = queue.lock().unwrap().pop_front();
                let Some(rect) = next else {
                    if remaining.load(std::sync::atomic::Ordering::SeqCst) == 0 {
                        return (stats, None);
                    }
                    tokio::time::sleep(std::time::Duration::from_millis(10)).await;
                    continue;
                };
                let req = pb::TileRequest {
                    x0: rect.x0,
                    y0: rect.y0,
                    x1: rect.x1,
                    y1: rect.y1,
                    ..template.clone()
                };
                let outcome = match conn.client.render_tile(req).await {
                    Ok(r) => {
                        let r = r.into_inner();
                        check_result(&r, &rect).map(|rgb| (r, rgb)).map_err(|m| (tonic::Code::DataLoss, m))
                    }
                    Err(s) => Err((s.code(), s.message().to_string())),
                };
                match outcome {
                    Ok((r, rgb)) => {
                        stats.tiles += 1;
                        stats.samples += r.samples;
                        stats.seconds += r.seconds;
                        progress(r.samples);
                        remaining.fetch_sub(1, std::sync::atomic::Ordering::SeqCst);
                        if tx.send((rect, rgb)).is_err() {
                            return (stats, None);
                        }
                    }
                    Err((code, message)) => {
                        // Give the tile back and retire this worker.
                        queue.lock().unwrap().push_front(rect);
                        stats.failures += 1;
                        tracing::warn!(worker = %conn.addr, %message, "worker failed; its tile goes to another");
                        return (stats, Some((code, format!("worker {}: {message}", conn.addr))));
                    }
                }
            }
        }));
    }
    drop(tx);
    let mut img = Image::new(w, h);
    let mut done = 0usize;
    while let Some((rect, rgb)) = rx.recv().await {
        let tw = (rect.x1 - rect.x0) as usize;
        for row in 0..(rect.y1 - rect.y0) as usize {
            let dst = ((rect.y0 as usize + row) * w as usize + rect.x0 as usize) * 3;
            img.rgb[dst..dst + tw * 3].copy_from_slice(&rgb[row * tw * 3..(row + 1) * tw * 3]);
        }
        done += 1;
        if done == total {
            break;
        }
    }
    let mut stats = Vec::new();
    let mut last_error = None;
    for t in tasks {
        if let Ok((s, e)) = t.await {
            stats.push(s);
            if e.is_some() {
                last_error = e;
            }
        }
    }
    if done < total {
        return Err(match last_error {
            Some((tonic::Code::InvalidArgument, m)) => TileError::Refused(m),
            Some((_, m)) => TileError::NoWorkers(m),
            None => TileError::NoWorkers("no worker was available".into()),
        });
    }
    Ok((img, stats))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_cover_the_image_once() {
        let t = tiles(70, 33, 32);
        assert_eq!(t.len(), 3 * 2);
        assert_eq!(t.iter().map(Rect::pixels).sum::<u64>(), 70 * 33);
        assert_eq!(
            t.last().unwrap(),
            &Rect {
                x0: 64,
                y0: 32,
                x1: 70,
                y1: 33
            }
        );
    }

    #[test]
    fn bad_answers_are_named() {
        let asked = Rect {
            x0: 0,
            y0: 0,
            x1: 1,
            y1: 1,
        };
        let mut r = pb::TileResult {
            x0: 0,
            y0: 0,
            x1: 1,
            y1: 1,
            rgb: [1f32, 2.0, 3.0]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect::<Vec<u8>>()
                .into(),
            samples: 1,
            seconds: 0.0,
        };
        assert_eq!(check_result(&r, &asked).unwrap(), vec![1.0, 2.0, 3.0]);
        r.rgb = [1f32, f32::NAN, 3.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect::<Vec<u8>>()
            .into();
        assert!(check_result(&r, &asked).unwrap_err().contains("not finite"));
        r.rgb = vec![0u8; 8].into();
        assert!(check_result(&r, &asked).unwrap_err().contains("8 bytes"));
        r.x1 = 2;
        assert!(
            check_result(&r, &asked)
                .unwrap_err()
                .contains("answered tile")
        );
    }
}
