//! Damaged logs found by fuzzing: the reader allocates after the bytes a log has, not after
//! its length fields, and ends on a chunk that decompresses to nothing.
#![cfg(feature = "recording")]

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The system allocator, noting the largest block asked for.
struct Largest;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Largest {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Largest = Largest;

/// An MCAP record: opcode, length, body.
fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
    let mut r = vec![opcode];
    r.extend_from_slice(&(body.len() as u64).to_le_bytes());
    r.extend_from_slice(body);
    r
}

#[test]
fn a_zstd_frame_claiming_3_gb_is_damage_not_3_gb() {
    // Found by fuzzing (log_reader, replay): a 9 KB log made the reader allocate 3.2 GB.
    // A zstd skippable frame of 3 GB is all the chunk has; the reader asks for it.
    let mut frame = 0x184D_2A50u32.to_le_bytes().to_vec();
    frame.extend_from_slice(&0xC000_0000u32.to_le_bytes());
    frame.extend_from_slice(&[0; 16]);
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&[0; 16]); // message start and end times
    chunk.extend_from_slice(&(1u64 << 20).to_le_bytes()); // uncompressed size
    chunk.extend_from_slice(&1u32.to_le_bytes()); // uncompressed CRC
    chunk.extend_from_slice(&4u32.to_le_bytes());
    chunk.extend_from_slice(b"zstd");
    chunk.extend_from_slice(&(frame.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&frame);
    let mut header = 0u32.to_le_bytes().to_vec(); // profile ""
    header.extend_from_slice(&0u32.to_le_bytes()); // library ""
    let mut log = b"\x89MCAP0\r\n".to_vec();
    log.extend(record(0x01, &header));
    log.extend(record(0x06, &chunk));

    let read = hal::recording::read_log_bytes(Path::new("cut.mcap"), log);
    assert!(read.is_err(), "{read:?}");
    let largest = LARGEST.load(Ordering::Relaxed);
    assert!(largest < 100 << 20, "the largest allocation was {largest} bytes");
}

#[test]
fn a_zstd_chunk_that_stops_short_is_damage_not_a_hang() {
    // Found by fuzzing (log_reader): mcap 0.24 looped forever on this chunk; 0.26 says
    // the decompressor made no progress.
    let log = include_bytes!("../../fuzz/corpus/log_reader/timeout-3eaa3226f1a58a19397a0a43a94d3c0b828852dd");
    let (done, finished) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let read = hal::recording::read_log_bytes(Path::new("hang.mcap"), log.to_vec());
        done.send(read.map(|l| l.damage.map(|d| d.to_string()))).unwrap();
    });
    let read = finished.recv_timeout(std::time::Duration::from_secs(60)).expect("the reader ends");
    assert!(matches!(&read, Ok(Some(d)) if d.contains("no progress")), "{read:?}");
}

#[test]
fn a_short_attachment_is_no_panic() {
    // Found by fuzzing (log_reader): mcap's parser sliced past the end of this attachment.
    let log = include_bytes!("../../fuzz/corpus/log_reader/crash-f67f91de1f68ab599296e7fa7e36c53520080c4d");
    let read = hal::recording::read_log_bytes(Path::new("attachment.mcap"), log.to_vec());
    // Its record after the attachment is zeroed: damage, named, before any metadata.
    assert!(matches!(&read, Err(e) if e.is_damage()), "{read:?}");
}
