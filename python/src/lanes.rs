//! Cells stepped in parallel with little hand-over cost. Each step, the calling thread and up
//! to one helper thread per further core take the cells one at a time (a shared counter) and
//! run them, so the work balances itself (a cell that resets takes as long as ~70 ticks) and
//! the caller alone finishes a step when no helper is awake. Helpers spin for a while before
//! they sleep, because a sleeping thread can take long to wake (≈ 150 µs on this project's
//! virtual machines, half a control tick); with at most one thread per core, a spinning
//! thread takes no core from one that runs a cell.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering::SeqCst};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle helper spins for the next step before it sleeps.
const IDLE_SPIN: Duration = Duration::from_millis(2);
/// How long the caller spins for the cells still running before it sleeps.
const RESULT_SPIN: Duration = Duration::from_millis(20);

/// One step's work for a cell: its result, or why it failed.
pub type Work<C, I, O> = fn(&mut C, I) -> Result<O, String>;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Spins until `ready` or `limit` has passed; whether it became ready.
fn spin(limit: Duration, ready: impl Fn() -> bool) -> bool {
    let t = Instant::now();
    while !ready() {
        if t.elapsed() > limit {
            return false;
        }
        std::hint::spin_loop();
    }
    true
}

struct Shared<C, I, O> {
    cells: Vec<Mutex<C>>,
    inputs: Vec<Mutex<Option<I>>>,
    outputs: Vec<Mutex<Option<Result<O, String>>>>,
    work: Work<C, I, O>,
    /// The step posted (helpers work when it passes the last they saw), the next cell to take,
    /// and how many cells have finished this step.
    step: AtomicU64,
    next: AtomicUsize,
    done: AtomicUsize,
    /// Per thread (caller first): its own time on cells this step, ns.
    busy: Vec<AtomicU64>,
    quit: AtomicBool,
    sleepers: AtomicUsize,
    sleep: Mutex<()>,
    wake: Condvar,
    finished: Condvar,
}

impl<C, I, O> Shared<C, I, O> {
    /// Takes cells and runs them until none is left this step.
    fn work_through(&self, thread: usize) {
        loop {
            let i = self.next.fetch_add(1, SeqCst);
            if i >= self.cells.len() {
                return;
            }
            let t = Instant::now();
            let input = lock(&self.inputs[i]).take();
            let out = match input {
                Some(input) => {
                    let mut cell = lock(&self.cells[i]);
                    match catch_unwind(AssertUnwindSafe(|| (self.work)(&mut cell, input))) {
                        Ok(r) => r,
                        Err(p) => Err(format!("the cell panicked: {}", p.downcast_ref::<String>().map(String::as_str).or_else(|| p.downcast_ref::<&str>().copied()).unwrap_or("(no message)"))),
                    }
                }
                None => Err("the cell was given no input".into()),
            };
            *lock(&self.outputs[i]) = Some(out);
            self.busy[thread].fetch_add(t.elapsed().as_nanos() as u64, SeqCst);
            if self.done.fetch_add(1, SeqCst) + 1 == self.cells.len() && self.sleepers.load(SeqCst) > 0 {
                let _g = lock(&self.sleep);
                self.finished.notify_all();
            }
        }
    }

    fn helper(&self, thread: usize) {
        let mut seen = 0;
        loop {
            if !spin(IDLE_SPIN, || self.step.load(SeqCst) > seen || self.quit.load(SeqCst)) {
                let mut g = lock(&self.sleep);
                self.sleepers.fetch_add(1, SeqCst);
                while self.step.load(SeqCst) <= seen && !self.quit.load(SeqCst) {
                    g = self.wake.wait(g).unwrap_or_else(|p| p.into_inner());
                }
                self.sleepers.fetch_sub(1, SeqCst);
            }
            if self.quit.load(SeqCst) {
                return;
            }
            seen = self.step.load(SeqCst);
            self.work_through(thread);
        }
    }
}

/// `n` cells and their helper threads; see the module's documentation.
pub struct Lanes<C, I, O> {
    shared: Arc<Shared<C, I, O>>,
    helpers: Vec<JoinHandle<()>>,
}

impl<C: Send + 'static, I: Send + 'static, O: Send + 'static> Lanes<C, I, O> {
    /// Cells `0..n` made by `make(i)`, stepped by `threads` threads (the caller and
    /// `threads − 1` helpers; at most one per cell).
    pub fn new(n: usize, threads: usize, make: impl Fn(usize) -> Result<C, String> + Send + Sync + 'static, work: Work<C, I, O>) -> Result<Self, String> {
        let threads = threads.clamp(1, n.max(1));
        // The cells are made in parallel, as many at a time as there are threads.
        let made: Vec<Mutex<Option<Result<C, String>>>> = (0..n).map(|_| Mutex::new(None)).collect();
        let next = AtomicUsize::new(0);
        let build = || {
            loop {
                let i = next.fetch_add(1, SeqCst);
                if i >= n {
                    return;
                }
                let c = catch_unwind(AssertUnwindSafe(|| make(i))).unwrap_or_else(|_| Err(format!("making cell {i} panicked")));
                *lock(&made[i]) = Some(c);
            }
        };
        std::thread::scope(|s| {
            for _ in 1..threads {
                s.spawn(build);
            }
            build();
        });
        let cells = made.into_iter().map(|m| m.into_inner().unwrap_or_else(|p| p.into_inner()).unwrap_or_else(|| Err("a cell was not made".into()))).collect::<Result<Vec<C>, String>>()?;
        let shared = Arc::new(Shared {
            inputs: (0..n).map(|_| Mutex::new(None)).collect(),
            outputs: (0..n).map(|_| Mutex::new(None)).collect(),
            cells: cells.into_iter().map(Mutex::new).collect(),
            work,
            step: AtomicU64::new(0),
            next: AtomicUsize::new(n),
            done: AtomicUsize::new(n),
            busy: (0..threads).map(|_| AtomicU64::new(0)).collect(),
            quit: AtomicBool::new(false),
            sleepers: AtomicUsize::new(0),
            sleep: Mutex::new(()),
            wake: Condvar::new(),
            finished: Condvar::new(),
        });
        let mut helpers = Vec::new();
        for t in 1..threads {
            let s = shared.clone();
            helpers.push(std::thread::Builder::new().name(format!("liftcell-cells-{t}")).spawn(move || s.helper(t)).map_err(|e| e.to_string())?);
        }
        Ok(Self { shared, helpers })
    }
}

impl<C, I, O> Lanes<C, I, O> {
    /// One step of every cell, `inputs` in cell order: the results in cell order, and the
    /// busiest thread's own time on cells.
    pub fn run(&mut self, inputs: Vec<I>) -> (Vec<Result<O, String>>, Duration) {
        let s = &self.shared;
        assert_eq!(inputs.len(), s.cells.len(), "one input per cell");
        for (slot, input) in s.inputs.iter().zip(inputs) {
            *lock(slot) = Some(input);
        }
        for b in &s.busy {
            b.store(0, SeqCst);
        }
        s.done.store(0, SeqCst);
        s.next.store(0, SeqCst);
        s.step.fetch_add(1, SeqCst);
        if s.sleepers.load(SeqCst) > 0 {
            let _g = lock(&s.sleep);
            s.wake.notify_all();
        }
        s.work_through(0);
        let n = s.cells.len();
        if !spin(RESULT_SPIN, || s.done.load(SeqCst) >= n) {
            let mut g = lock(&s.sleep);
            s.sleepers.fetch_add(1, SeqCst);
            while s.done.load(SeqCst) < n {
                g = s.finished.wait_timeout(g, Duration::from_millis(50)).unwrap_or_else(|p| p.into_inner()).0;
            }
            s.sleepers.fetch_sub(1, SeqCst);
        }
        let busiest = s.busy.iter().map(|b| b.load(SeqCst)).max().unwrap_or(0);
        let out = s.outputs.iter().map(|o| lock(o).take().unwrap_or_else(|| Err("the cell gave no result".into()))).collect();
        (out, Duration::from_nanos(busiest))
    }
}

impl<C, I, O> Drop for Lanes<C, I, O> {
    fn drop(&mut self) {
        self.shared.quit.store(true, SeqCst);
        {
            let _g = lock(&self.shared.sleep);
            self.shared.wake.notify_all();
        }
        for h in self.helpers.drain(..) {
            let _ = h.join();
        }
    }
}
