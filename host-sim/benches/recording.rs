//! Recording and replay benchmarks (`cargo bench -p host-sim --bench recording`), on the
//! log of the default throw (seed 1, index 0: 909 ticks, 1.818 s):
//! - the tick's side of recording one tick (copy the frame's window and the outputs,
//!   queue them): what the real-time loop pays;
//! - a whole throw through the writer thread (encode, compress, write), waiting for it;
//! - replaying the throw with `verify` from the decoded log (the firmware alone), from the
//!   file as `replay --verify` does (a reader thread decoding ahead), and by reading the
//!   whole log first.
//!
//! It also prints the log's size with frames, without them, and with Foxglove images.

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{Criterion, criterion_group, criterion_main};
use firmware::catcher::CatcherConfig;
use hal::TickSink;
use hal::recording::{Log, Recorder, RecorderOptions, read_log, verify, verify_file};
use host_sim::rig::{LogRequest, Recorders, run_throw_recorded};
use host_sim::world::config::WorldConfig;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("eyecatch-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Records the default throw into `path`.
fn record_throw(path: &Path, frames: bool) -> u64 {
    let (world, catcher) = (WorldConfig::default(), CatcherConfig::default());
    let recorders = Recorders { log: Some(LogRequest { path, frames }), ..Default::default() };
    run_throw_recorded(&world, &catcher, 1, 0, recorders).unwrap();
    std::fs::metadata(path).unwrap().len()
}

/// Writes `log`'s ticks into a new log at `path` through a recorder with `options`.
fn rewrite(log: &Log, path: &Path, options: RecorderOptions) {
    let sensor = (log.config.camera.width_px, log.config.camera.height_px);
    let mut recorder = Recorder::create(path, &log.config, "", &log.metadata, &[], options).unwrap();
    for (input, output) in log.inputs.iter().zip(&log.outputs) {
        recorder.record(&input.inputs(sensor).unwrap(), &output.outputs);
    }
    recorder.finish().unwrap();
}

fn recording(c: &mut Criterion) {
    let path = temp("throw.mcap");
    let with_frames = record_throw(&path, true);
    let without = record_throw(&temp("no_frames.mcap"), false);
    let log = read_log(&path).unwrap();
    let images = temp("images.mcap");
    rewrite(
        &log,
        &images,
        RecorderOptions { images: true, wait_when_full: true, ..RecorderOptions::default() },
    );
    let mb = |b: u64| b as f64 / 1e6;
    println!(
        "log of the default throw ({} ticks): {:.1} MB with frames, {:.2} MB without (--no-frames), {:.1} MB with Foxglove images",
        log.inputs.len(),
        mb(with_frames),
        mb(without),
        mb(std::fs::metadata(&images).unwrap().len())
    );
    let sensor = (log.config.camera.width_px, log.config.camera.height_px);
    let ticks: Vec<_> = log.inputs.iter().map(|i| i.inputs(sensor).unwrap()).zip(&log.outputs).collect();

    // The tick's side: copy and queue, into a queue with room (a recorder per 500 ticks,
    // its start and finish outside the timing).
    c.bench_function("record one tick (the tick's side)", |b| {
        b.iter_custom(|iters| {
            let mut spent = std::time::Duration::ZERO;
            let mut done = 0;
            while done < iters {
                let n = (iters - done).min(500);
                let options = RecorderOptions { queue_ticks: n as usize, ..RecorderOptions::default() };
                let mut recorder =
                    Recorder::create(&temp("tick.mcap"), &log.config, "", &log.metadata, &[], options)
                        .unwrap();
                let start = std::time::Instant::now();
                for k in done..done + n {
                    let (inputs, output) = &ticks[k as usize % ticks.len()];
                    recorder.record(black_box(inputs), &output.outputs);
                }
                spent += start.elapsed();
                assert_eq!(recorder.dropped_ticks(), 0);
                recorder.finish().unwrap();
                done += n;
            }
            spent
        })
    });

    let mut group = c.benchmark_group("recording");
    group.sample_size(10);
    group.bench_function("write a whole throw through the writer thread", |b| {
        let options = RecorderOptions { wait_when_full: true, ..RecorderOptions::default() };
        b.iter(|| rewrite(&log, &temp("writer.mcap"), options))
    });
    group.bench_function("replay the throw (decoded log, firmware only)", |b| {
        b.iter(|| black_box(verify(&log).unwrap()))
    });
    group.bench_function("read and replay the throw from its file (replay --verify)", |b| {
        b.iter(|| black_box(verify_file(&path).unwrap()))
    });
    group.bench_function("read the whole log, then replay it", |b| {
        b.iter(|| black_box(verify(&read_log(&path).unwrap()).unwrap()))
    });
    group.finish();
    let _ = std::fs::remove_dir_all(path.parent().unwrap());
}

criterion_group!(benches, recording);
criterion_main!(benches);
