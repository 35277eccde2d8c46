//! Safety of the real hand (docs/sdh_protocol.md §3, docs/design.md §5): every command is clamped to the
//! configured joint, velocity and acceleration limits, a non-finite value never reaches a
//! motor, and a dead-man timer stops the hand when the control loop falls silent.

use crate::sdh_wire::NUM_AXES;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The firmware's own velocity limit per axis (`vlim`), °/s: no scene may ask for more.
pub const VELOCITY_LIMITS_DEG_S: [f64; NUM_AXES] = [80.0, 100.0, 100.0, 100.0, 100.0, 100.0, 100.0];
/// The firmware's own acceleration limit per axis (`alim`), °/s².
pub const ACCELERATION_LIMITS_DEG_S2: [f64; NUM_AXES] = [5000.0, 400.0, 1500.0, 400.0, 1500.0, 400.0, 1500.0];
/// Joint angle limits per firmware axis, degrees (docs/sdh_protocol.md §1).
pub const ANGLE_LIMITS_DEG: [(f64, f64); NUM_AXES] = [(0.0, 90.0), (-90.0, 90.0), (-90.0, 90.0), (-90.0, 90.0), (-90.0, 90.0), (-90.0, 90.0), (-90.0, 90.0)];

/// The limits every command is clamped to, firmware axis order.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits {
    /// Angle range per axis, degrees.
    pub angle_deg: [(f64, f64); NUM_AXES],
    /// Largest |velocity| per axis, °/s.
    pub velocity_deg_s: [f64; NUM_AXES],
    /// Largest |acceleration| per axis, °/s².
    pub acceleration_deg_s2: [f64; NUM_AXES],
    /// Motor current limit, A.
    pub current_a: f64,
}

/// Why a command was refused outright (rather than clamped).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// A NaN or infinite value: the hand is stopped instead.
    #[error("non-finite value {value} for axis {axis}: command refused, hand stopped")]
    NonFinite {
        /// Firmware axis.
        axis: usize,
        /// The value.
        value: f64,
    },
}

impl Limits {
    /// Clamps target velocities (°/s) given the measured angles: each to its limit, and to 0
    /// when it would drive an axis further past its angle limit.
    pub fn clamp_velocities(&self, v: &[f64; NUM_AXES], angle_deg: &[f64; NUM_AXES]) -> Result<[f64; NUM_AXES], Refusal> {
        let mut out = [0.0; NUM_AXES];
        for a in 0..NUM_AXES {
            if !v[a].is_finite() {
                return Err(Refusal::NonFinite { axis: a, value: v[a] });
            }
            let lim = self.velocity_deg_s[a];
            let mut x = v[a].clamp(-lim, lim);
            let (lo, hi) = self.angle_deg[a];
            if (angle_deg[a] >= hi && x > 0.0) || (angle_deg[a] <= lo && x < 0.0) {
                x = 0.0;
            }
            out[a] = x;
        }
        Ok(out)
    }

    /// Clamps accelerations (°/s²) to their limits; they are magnitudes on the SDH.
    pub fn clamp_accelerations(&self, a: &[f64; NUM_AXES]) -> Result<[f64; NUM_AXES], Refusal> {
        let mut out = [0.0; NUM_AXES];
        for i in 0..NUM_AXES {
            if !a[i].is_finite() {
                return Err(Refusal::NonFinite { axis: i, value: a[i] });
            }
            out[i] = a[i].abs().min(self.acceleration_deg_s2[i]);
        }
        Ok(out)
    }

    /// Clamps target angles (degrees) to the joint ranges.
    pub fn clamp_angles(&self, p: &[f64; NUM_AXES]) -> Result<[f64; NUM_AXES], Refusal> {
        let mut out = [0.0; NUM_AXES];
        for i in 0..NUM_AXES {
            if !p[i].is_finite() {
                return Err(Refusal::NonFinite { axis: i, value: p[i] });
            }
            let (lo, hi) = self.angle_deg[i];
            out[i] = p[i].clamp(lo, hi);
        }
        Ok(out)
    }
}

/// What the dead-man timer does to the hand.
pub trait Stopper: Send + 'static {
    /// Command zero velocity on every axis.
    fn stop(&mut self);
    /// Power every axis off.
    fn power_off(&mut self);
}

/// A dead-man timer: the control loop calls [`DeadMan::feed`] with every command; a watcher
/// thread commands zero velocity when it has been silent for `stop_after`, and powers the
/// axes off `power_off_after` later if it is still silent.
pub struct DeadMan {
    shared: Arc<Mutex<DeadManState>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

struct DeadManState {
    last_feed: Instant,
    stopped: bool,
    powered_off: bool,
    quit: bool,
}

impl DeadMan {
    /// Starts the watcher over `stopper`.
    pub fn start(stop_after: Duration, power_off_after: Duration, mut stopper: impl Stopper) -> Self {
        let shared = Arc::new(Mutex::new(DeadManState { last_feed: Instant::now(), stopped: false, powered_off: false, quit: false }));
        let s = shared.clone();
        let poll = (stop_after / 4).clamp(Duration::from_millis(1), Duration::from_millis(20));
        let thread = std::thread::spawn(move || {
            loop {
                std::thread::sleep(poll);
                let (do_stop, do_off) = {
                    let Ok(mut st) = s.lock() else { return };
                    if st.quit {
                        return;
                    }
                    let silent = st.last_feed.elapsed();
                    let stop = silent >= stop_after && !st.stopped;
                    let off = silent >= stop_after + power_off_after && !st.powered_off;
                    st.stopped |= stop;
                    st.powered_off |= off;
                    (stop, off)
                };
                if do_stop {
                    stopper.stop();
                }
                if do_off {
                    stopper.power_off();
                }
            }
        });
        Self { shared, thread: Some(thread) }
    }

    /// The control loop is alive (call with every command). Re-arms after a stop; a hand that
    /// was powered off stays off until powered on explicitly.
    pub fn feed(&self) {
        if let Ok(mut st) = self.shared.lock() {
            st.last_feed = Instant::now();
            st.stopped = false;
        }
    }

    /// True once the timer has powered the hand off.
    pub fn powered_off(&self) -> bool {
        self.shared.lock().map(|s| s.powered_off).unwrap_or(true)
    }
}

impl Drop for DeadMan {
    fn drop(&mut self) {
        if let Ok(mut st) = self.shared.lock() {
            st.quit = true;
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    fn limits() -> Limits {
        Limits { angle_deg: ANGLE_LIMITS_DEG, velocity_deg_s: VELOCITY_LIMITS_DEG_S, acceleration_deg_s2: ACCELERATION_LIMITS_DEG_S2, current_a: 0.5 }
    }

    #[test]
    fn commands_outside_the_limits_are_clamped_and_non_finite_ones_refused() {
        let l = limits();
        let at = [45.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let v = l.clamp_velocities(&[500.0, -500.0, 10.0, 0.0, 0.0, 0.0, 0.0], &at).unwrap();
        assert_eq!(v[..3], [80.0, -100.0, 10.0]);
        // An axis at its limit is not driven further.
        let at_limit = [90.0, -90.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let v = l.clamp_velocities(&[10.0, -10.0, 0.0, 0.0, 0.0, 0.0, 0.0], &at_limit).unwrap();
        assert_eq!(v[..2], [0.0, 0.0]);
        let v = l.clamp_velocities(&[-10.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.0], &at_limit).unwrap();
        assert_eq!(v[..2], [-10.0, 10.0], "moving back inside is allowed");
        assert!(matches!(l.clamp_velocities(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0], &at), Err(Refusal::NonFinite { axis: 1, .. })));
        assert_eq!(l.clamp_angles(&[120.0, -100.0, 5.0, 0.0, 0.0, 0.0, 0.0]).unwrap()[..3], [90.0, -90.0, 5.0]);
        assert!(l.clamp_accelerations(&[f64::INFINITY; 7]).is_err());
        assert_eq!(l.clamp_accelerations(&[-9000.0; 7]).unwrap()[1], 400.0);
    }

    struct Probe(mpsc::Sender<(&'static str, Instant)>);
    impl Stopper for Probe {
        fn stop(&mut self) {
            let _ = self.0.send(("stop", Instant::now()));
        }
        fn power_off(&mut self) {
            let _ = self.0.send(("off", Instant::now()));
        }
    }

    #[test]
    fn a_silent_loop_is_stopped_then_powered_off() {
        let (tx, rx) = mpsc::channel();
        let start = Instant::now();
        let dm = DeadMan::start(Duration::from_millis(40), Duration::from_millis(60), Probe(tx));
        let (what, t) = rx.recv_timeout(Duration::from_secs(5)).unwrap();
        assert_eq!(what, "stop");
        assert!(t - start >= Duration::from_millis(40));
        let (what, t2) = rx.recv_timeout(Duration::from_secs(5)).unwrap();
        assert_eq!(what, "off");
        assert!(t2 - start >= Duration::from_millis(100));
        assert!(dm.powered_off());
    }

    #[test]
    fn a_fed_loop_is_left_alone() {
        let (tx, rx) = mpsc::channel();
        let dm = DeadMan::start(Duration::from_millis(200), Duration::from_millis(200), Probe(tx));
        for _ in 0..10 {
            std::thread::sleep(Duration::from_millis(10));
            dm.feed();
        }
        assert!(rx.try_recv().is_err());
    }
}
