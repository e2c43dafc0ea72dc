//! Where an epoch's wall time goes: the simulator's forward (the rollout's environment steps)
//! and reverse (the sweep's step VJPs), the actor (forward and VJP), the critic (target
//! values in the rollout and sweep, and the fit) and the in-run gradient audit. Timing only; it
//! never affects the results.

use std::time::Instant;

/// Wall time (s) per phase, summed over the epochs a trainer ran.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhaseTimes {
    /// Environment steps of the rollouts (control steps with their tapes, observations,
    /// rewards, resets).
    pub sim_forward: f64,
    /// Step VJPs of the reverse sweeps.
    pub sim_vjp: f64,
    /// Actor forward passes and VJPs (and the estimators' per-environment replays).
    pub actor: f64,
    /// Target-critic values and VJPs, and the critic fit.
    pub critic: f64,
    /// The in-run gradient audits (`train::audit`), on the epochs that have one.
    pub audit: f64,
    /// Whole epochs.
    pub total: f64,
}

impl PhaseTimes {
    /// Runs `f`, adding its wall time (s) to `slot`.
    pub fn time<R>(slot: &mut f64, f: impl FnOnce() -> R) -> R {
        let start = Instant::now();
        let r = f();
        *slot += start.elapsed().as_secs_f64();
        r
    }

    /// Adds `other`'s times to these.
    pub fn add(&mut self, other: &PhaseTimes) {
        self.sim_forward += other.sim_forward;
        self.sim_vjp += other.sim_vjp;
        self.actor += other.actor;
        self.critic += other.critic;
        self.audit += other.audit;
        self.total += other.total;
    }

    /// total − the five phases: loss, normaliser, optimiser, bookkeeping.
    pub fn other(&self) -> f64 {
        (self.total - self.sim_forward - self.sim_vjp - self.actor - self.critic - self.audit).max(0.0)
    }

    /// One line: each phase's share of the total, e.g.
    /// `sim forward 19% · sim VJP 54% · actor 10% · critic 8% · audit 0.4% · other 9%`.
    pub fn summary(&self) -> String {
        let pct = |x: f64| 100.0 * x / self.total.max(f64::MIN_POSITIVE);
        format!(
            "sim forward {:.0}% · sim VJP {:.0}% · actor {:.0}% · critic {:.0}% · audit {:.1}% · other {:.0}% of {:.1} s",
            pct(self.sim_forward),
            pct(self.sim_vjp),
            pct(self.actor),
            pct(self.critic),
            pct(self.audit),
            pct(self.other()),
            self.total
        )
    }
}
