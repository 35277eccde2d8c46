//! Cells stepped in parallel with little hand-over cost. Work is a queue of cells that have
//! been given an input; the calling thread (while it waits for results) and one helper thread
//! per further core take cells from it one at a time and run them, so the work balances itself
//! and the caller alone finishes the work when no helper is awake. Results come back either
//! all at once in cell order ([`Lanes::run`], the vector env's `step`) or as they finish
//! ([`Lanes::send`] and [`Lanes::recv`], its asynchronous interface).
//!
//! Work is long (a reset: the next object's vision and the hand closing on it, tens of ticks)
//! or short (one tick). Helpers take long work first. Waiting for asynchronous results, the
//! caller takes short work only (where there are helpers): a caller busy with a reset could
//! not hand back the results that come in meanwhile, and the cells that gave them would wait.
//!
//! Helpers spin for a while before they sleep, because a sleeping thread can take long to wake
//! (154 µs per step on this project's virtual machines, half a control tick); with at most one
//! thread per core, a spinning thread takes no core from one that runs a cell.

use std::collections::VecDeque;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering::SeqCst};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long an idle helper spins for work before it sleeps.
const IDLE_SPIN: Duration = Duration::from_millis(2);
/// How long the caller spins for results before it sleeps.
const RESULT_SPIN: Duration = Duration::from_millis(20);
/// The two queues: long work (resets) and short (ticks).
const LONG: usize = 0;
const SHORT: usize = 1;

/// One step's work for a cell: its result, or why it failed.
pub type Work<C, I, O> = fn(&mut C, I) -> Result<O, String>;
/// Whether a cell's next work is long (a reset: tens of ticks). While it waits for results
/// of the asynchronous interface, the caller leaves long work to the helpers, so that it is
/// free to hand back the results that come in meanwhile.
pub type IsLong<C, I> = fn(&C, &I) -> bool;
/// Results as they finished: `(cell, its result)`.
pub type Received<O> = Vec<(usize, Result<O, String>)>;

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
    is_long: IsLong<C, I>,
    helpers: usize,
    /// Cells given an input and not yet taken by a thread, long work and short, and how many
    /// of each.
    queue: Mutex<[VecDeque<usize>; 2]>,
    queued: [AtomicUsize; 2],
    /// Cells whose result waits to be received, in the order they finished.
    ready: Mutex<VecDeque<usize>>,
    ready_count: AtomicUsize,
    /// Per cell: sent and not yet received.
    in_flight: Vec<AtomicBool>,
    /// Per thread (caller first): its own time on cells since the last reset, ns.
    busy: Vec<AtomicU64>,
    quit: AtomicBool,
    helpers_asleep: AtomicUsize,
    caller_asleep: AtomicUsize,
    /// Held while cells are checked and queued, so that two senders cannot both send a cell.
    sending: Mutex<()>,
    /// Held by the one caller collecting results (`recv`, or `run` from its send to its last
    /// result): a second thread's `recv` waits for it, then finds what is left to receive (or
    /// raises), instead of taking a `run`'s results and leaving that `run` waiting for ever.
    receiving: Mutex<()>,
    sleep: Mutex<()>,
    wake: Condvar,
    finished: Condvar,
}

impl<C, I, O> Shared<C, I, O> {
    /// Long work first (started early, it holds up least), then short; or short only.
    fn take_job(&self, short_only: bool) -> Option<usize> {
        let kinds: &[usize] = if short_only { &[SHORT] } else { &[LONG, SHORT] };
        for &kind in kinds {
            if self.queued[kind].load(SeqCst) > 0
                && let Some(i) = lock(&self.queue)[kind].pop_front()
            {
                self.queued[kind].fetch_sub(1, SeqCst);
                return Some(i);
            }
        }
        None
    }

    fn any_queued(&self, short_only: bool) -> bool {
        self.queued[SHORT].load(SeqCst) > 0 || (!short_only && self.queued[LONG].load(SeqCst) > 0)
    }

    fn run_job(&self, thread: usize, i: usize) {
        let t = Instant::now();
        let out = match lock(&self.inputs[i]).take() {
            Some(input) => {
                let mut cell = lock(&self.cells[i]);
                match catch_unwind(AssertUnwindSafe(|| (self.work)(&mut cell, input))) {
                    Ok(r) => r,
                    Err(p) => Err(format!(
                        "the cell panicked: {}",
                        p.downcast_ref::<String>().map(String::as_str).or_else(|| p.downcast_ref::<&str>().copied()).unwrap_or("(no message)")
                    )),
                }
            }
            None => Err("the cell was given no input".into()),
        };
        *lock(&self.outputs[i]) = Some(out);
        self.busy[thread].fetch_add(t.elapsed().as_nanos() as u64, SeqCst);
        lock(&self.ready).push_back(i);
        self.ready_count.fetch_add(1, SeqCst);
        if self.caller_asleep.load(SeqCst) > 0 {
            let _g = lock(&self.sleep);
            self.finished.notify_all();
        }
    }

    fn helper(&self, thread: usize) {
        loop {
            if !spin(IDLE_SPIN, || self.any_queued(false) || self.quit.load(SeqCst)) {
                let mut g = lock(&self.sleep);
                self.helpers_asleep.fetch_add(1, SeqCst);
                while !self.any_queued(false) && !self.quit.load(SeqCst) {
                    g = self.wake.wait(g).unwrap_or_else(|p| p.into_inner());
                }
                self.helpers_asleep.fetch_sub(1, SeqCst);
            }
            if self.quit.load(SeqCst) {
                return;
            }
            while !self.quit.load(SeqCst)
                && let Some(i) = self.take_job(false)
            {
                self.run_job(thread, i);
            }
        }
    }
}

/// `n` cells and their helper threads; see the module's documentation.
pub struct Lanes<C, I, O> {
    shared: Arc<Shared<C, I, O>>,
    helpers: Vec<JoinHandle<()>>,
}

impl<C: Send + 'static, I: Send + 'static, O: Send + 'static> Lanes<C, I, O> {
    /// Cells `0..n` made by `make(i)` (as many at a time as there are threads), stepped by
    /// `threads` threads: the caller and `threads − 1` helpers, at most one per cell.
    pub fn new(n: usize, threads: usize, make: impl Fn(usize) -> Result<C, String> + Sync, work: Work<C, I, O>, is_long: IsLong<C, I>) -> Result<Self, String> {
        let threads = threads.clamp(1, n.max(1));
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
        let cells = made
            .into_iter()
            .map(|m| m.into_inner().unwrap_or_else(|p| p.into_inner()).unwrap_or_else(|| Err("a cell was not made".into())))
            .collect::<Result<Vec<C>, String>>()?;
        let shared = Arc::new(Shared {
            inputs: (0..n).map(|_| Mutex::new(None)).collect(),
            outputs: (0..n).map(|_| Mutex::new(None)).collect(),
            in_flight: (0..n).map(|_| AtomicBool::new(false)).collect(),
            cells: cells.into_iter().map(Mutex::new).collect(),
            work,
            is_long,
            helpers: threads - 1,
            queue: Mutex::new([VecDeque::with_capacity(n), VecDeque::with_capacity(n)]),
            queued: [AtomicUsize::new(0), AtomicUsize::new(0)],
            ready: Mutex::new(VecDeque::with_capacity(n)),
            ready_count: AtomicUsize::new(0),
            busy: (0..threads).map(|_| AtomicU64::new(0)).collect(),
            quit: AtomicBool::new(false),
            helpers_asleep: AtomicUsize::new(0),
            caller_asleep: AtomicUsize::new(0),
            sending: Mutex::new(()),
            receiving: Mutex::new(()),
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
    /// The cells sent and not yet received.
    pub fn in_flight(&self) -> usize {
        self.shared.in_flight.iter().filter(|f| f.load(SeqCst)).count()
    }

    /// Gives cells their inputs; they start at once, on the helpers. A cell still in flight
    /// (or out of range) is refused, and then no cell is given anything.
    pub fn send(&self, jobs: Vec<(usize, I)>) -> Result<(), String> {
        let s = &self.shared;
        let _sending = lock(&s.sending);
        let mut seen = vec![false; s.cells.len()];
        for &(i, _) in &jobs {
            if i >= s.cells.len() {
                return Err(format!("env {i} does not exist (0..{})", s.cells.len()));
            }
            if seen[i] {
                return Err(format!("env {i} is sent twice"));
            }
            if s.in_flight[i].load(SeqCst) {
                return Err(format!("env {i} is still running: receive its step first"));
            }
            seen[i] = true;
        }
        let mut kinds: [Vec<usize>; 2] = [Vec::new(), Vec::new()];
        for (i, input) in jobs {
            // The cell is not running (it is not in flight), so its state is settled.
            kinds[if (s.is_long)(&lock(&s.cells[i]), &input) { LONG } else { SHORT }].push(i);
            s.in_flight[i].store(true, SeqCst);
            *lock(&s.inputs[i]) = Some(input);
        }
        {
            let mut queue = lock(&s.queue);
            for (kind, ids) in kinds.into_iter().enumerate() {
                s.queued[kind].fetch_add(ids.len(), SeqCst);
                queue[kind].extend(ids);
            }
        }
        if s.helpers_asleep.load(SeqCst) > 0 {
            let _g = lock(&s.sleep);
            s.wake.notify_all();
        }
        Ok(())
    }

    /// The first `k` results to finish, `(cell, result)` in the order they finished; the
    /// caller runs queued cells itself while it waits (short ones only, where there are
    /// helpers, unless `all` says that every result is waited for anyway).
    pub fn recv(&self, k: usize) -> Result<Received<O>, String> {
        let _one_receiver = lock(&self.shared.receiving);
        self.receive(k, false)
    }

    fn receive(&self, k: usize, all: bool) -> Result<Received<O>, String> {
        let s = &self.shared;
        let in_flight = self.in_flight();
        if k == 0 || k > in_flight {
            return Err(format!("{k} results asked for, {in_flight} envs running"));
        }
        let short_only = !all && s.helpers > 0;
        while s.ready_count.load(SeqCst) < k {
            if let Some(i) = s.take_job(short_only) {
                s.run_job(0, i);
                continue;
            }
            if !spin(RESULT_SPIN, || s.ready_count.load(SeqCst) >= k || s.any_queued(short_only)) {
                let mut g = lock(&s.sleep);
                s.caller_asleep.fetch_add(1, SeqCst);
                while s.ready_count.load(SeqCst) < k && !s.any_queued(short_only) {
                    g = s.finished.wait_timeout(g, Duration::from_millis(50)).unwrap_or_else(|p| p.into_inner()).0;
                }
                s.caller_asleep.fetch_sub(1, SeqCst);
            }
        }
        let ids: Vec<usize> = {
            let mut ready = lock(&s.ready);
            s.ready_count.fetch_sub(k, SeqCst);
            ready.drain(..k).collect()
        };
        Ok(ids
            .into_iter()
            .map(|i| {
                let out = lock(&s.outputs[i]).take().unwrap_or_else(|| Err("the cell gave no result".into()));
                s.in_flight[i].store(false, SeqCst);
                (i, out)
            })
            .collect())
    }

    /// One step of every cell, `inputs` in cell order: the results in cell order, and the
    /// busiest thread's own time on cells in it. Refused while cells are in flight.
    pub fn run(&self, inputs: Vec<I>) -> Result<(Vec<Result<O, String>>, Duration), String> {
        let s = &self.shared;
        assert_eq!(inputs.len(), s.cells.len(), "one input per cell");
        let _one_receiver = lock(&s.receiving);
        if self.in_flight() > 0 {
            return Err(format!("{} envs are still running (sent, not received): receive them first", self.in_flight()));
        }
        for b in &s.busy {
            b.store(0, SeqCst);
        }
        self.send(inputs.into_iter().enumerate().collect())?;
        let mut out = self.receive(s.cells.len(), true)?;
        out.sort_unstable_by_key(|(i, _)| *i);
        let busiest = s.busy.iter().map(|b| b.load(SeqCst)).max().unwrap_or(0);
        Ok((out.into_iter().map(|(_, o)| o).collect(), Duration::from_nanos(busiest)))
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
