//! The counter sees an allocation, and only on the thread that made it.

use hisrig_alloc_count::count;

hisrig_alloc_count::install!();

fn spawn_allocating(n: usize) -> u64 {
    let before = count();
    std::thread::spawn(move || {
        for _ in 0..n {
            drop(std::hint::black_box(vec![0u8; 64]));
        }
    })
    .join()
    .unwrap();
    count() - before
}

#[test]
fn allocations_are_counted_per_thread() {
    let before = count();
    let v: Vec<u64> = Vec::with_capacity(16);
    assert_eq!(count(), before + 1);
    drop(v);
    // Spawning costs the caller the same few allocations however much the
    // thread itself allocates.
    assert_eq!(spawn_allocating(1), spawn_allocating(100));
}
