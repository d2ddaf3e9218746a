use std::time::Instant;
fn work(n: u64, seed: f64) -> f64 { let mut a = [seed, seed+1.0, seed+2.0, seed+3.0]; for _ in 0..n { for k in 0..4 { a[k] = a[k] * 0.9999999 + 1e-9; } } a.iter().sum() }
fn main() {
    let n: u64 = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(100_000);
    let reps = 2000;
    for t in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
        let t0 = Instant::now();
        let mut s = 0.0;
        pool.install(|| { for r in 0..reps { let (a, b) = rayon::join(|| work(n, r as f64), || work(n, r as f64 + 0.5)); s += a + b; } });
        let dt = t0.elapsed().as_secs_f64();
        println!("threads {t}: {:.3} s, {:.1} us per region ({s:e})", dt, dt / reps as f64 * 1e6);
    }
    spin_pair(n, reps);
}

#[allow(dead_code)]
pub fn spin_pair(n: u64, reps: usize) -> f64 {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Arc;
    let go = Arc::new(AtomicUsize::new(0));
    let done = Arc::new(AtomicUsize::new(0));
    let out = Arc::new(std::sync::Mutex::new(0.0f64));
    let (g2, d2, o2) = (go.clone(), done.clone(), out.clone());
    let h = std::thread::spawn(move || {
        for r in 1..=reps {
            while g2.load(Ordering::Acquire) < r { std::hint::spin_loop(); }
            let v = work(n, (r - 1) as f64 + 0.5);
            *o2.lock().unwrap() += v;
            d2.store(r, Ordering::Release);
        }
    });
    let t0 = Instant::now();
    let mut s = 0.0;
    for r in 1..=reps {
        go.store(r, Ordering::Release);
        s += work(n, (r - 1) as f64);
        while done.load(Ordering::Acquire) < r { std::hint::spin_loop(); }
    }
    let dt = t0.elapsed().as_secs_f64();
    h.join().unwrap();
    println!("spin pair: {:.3} s, {:.1} us per region ({:e})", dt, dt / reps as f64 * 1e6, s + *out.lock().unwrap());
    dt
}
