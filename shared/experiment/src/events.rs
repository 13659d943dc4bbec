//! Changes of the world during a life (beyond the paper): the experiment file schedules them
//! at an iteration, the environment applies them, and nothing else is told.
//!
//! ```toml
//! [[events]]
//! at = 150                 # first iteration that runs in the changed world
//! kind = "lock-leg"        # the leg's two joints seize at their neutral angles (foot down)
//! leg = "L2"
//!
//! [[events]]
//! at = 200
//! kind = "weak-motor"      # the leg's motors give `value` times their torque
//! leg = "R1"
//! value = 0.3
//! until = 250              # optional: the first iteration in which the change is undone
//! ```
//!
//! Kinds: `lock-leg` (leg), `remove-leg` (leg: it no longer touches anything), `weak-motor`
//! (leg, value in (0, 1]), `friction` (value: the friction coefficient of every contact with
//! the ground), `cone-distance` (value, m: where the walk task's cone stands). A change with
//! `until` lasts from `at` to `until - 1`: the leg heals, the friction comes back. Events
//! accumulate: the world of iteration k is the configured world changed by every event with
//! `at <= k < until`, in file order. So the world of any iteration is a pure function of the config,
//! which is what lets a restarted environment resume in the right world.
//!
//! One kind changes the mechanism instead of the world, for experiments on memory:
//! `clear-memory` empties the model evolvers' short-term memories just before pair `at`
//! enters them (their populations, the model memories, stay). Scheduled at the iteration of
//! a change of the world, it is what an ideal detector of that change could do at most.

use serde::{Deserialize, Serialize};

/// The leg names, in the order of every six-valued array in this project.
pub const LEGS: [&str; 6] = ["L1", "L2", "L3", "R1", "R2", "R3"];

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EventKind {
    LockLeg,
    RemoveLeg,
    WeakMotor,
    Friction,
    ConeDistance,
    ClearMemory,
}

impl EventKind {
    pub fn name(self) -> &'static str {
        match self {
            EventKind::LockLeg => "lock-leg",
            EventKind::RemoveLeg => "remove-leg",
            EventKind::WeakMotor => "weak-motor",
            EventKind::Friction => "friction",
            EventKind::ConeDistance => "cone-distance",
            EventKind::ClearMemory => "clear-memory",
        }
    }
    /// False for the kinds that change the mechanism, not the robot or its world.
    pub fn changes_world(self) -> bool {
        self != EventKind::ClearMemory
    }
    fn needs_leg(self) -> bool {
        matches!(self, EventKind::LockLeg | EventKind::RemoveLeg | EventKind::WeakMotor)
    }
    fn needs_value(self) -> bool {
        matches!(self, EventKind::WeakMotor | EventKind::Friction | EventKind::ConeDistance)
    }
    /// What `value` may be, inclusive.
    fn value_range(self) -> (f32, f32) {
        match self {
            EventKind::WeakMotor => (0.01, 1.0),
            EventKind::Friction => (0.01, 10.0),
            _ => (0.05, 100.0),
        }
    }
}

/// One scheduled change.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Event {
    /// The first iteration that runs in the changed world (1-based, as the records).
    pub at: u64,
    pub kind: EventKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub leg: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f32>,
    /// The first iteration in which the change is undone (the leg heals); none: it stays.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub until: Option<u64>,
}

impl Event {
    /// A short label for figures and logs, e.g. `lock-leg L2` or `friction 0.3`.
    pub fn label(&self) -> String {
        let mut s = self.kind.name().to_string();
        if let Some(l) = &self.leg {
            s.push(' ');
            s.push_str(l);
        }
        if let Some(v) = self.value {
            s.push_str(&format!(" {v}"));
        }
        s
    }

    /// Whether the change holds in iteration `k`.
    pub fn holds_at(&self, k: u64) -> bool {
        self.at <= k && self.until.is_none_or(|u| k < u)
    }

    /// Checks the event against a life of `iterations` for `task`; the error says what is
    /// wrong with which field of `events[index]`.
    pub fn check(&self, index: usize, iterations: u64, walk: bool) -> Result<(), (String, String, String)> {
        let field = |f: &str| format!("events[{index}].{f}");
        if self.at < 1 || self.at > iterations {
            return Err((field("at"), self.at.to_string(), format!("1..={iterations} (an iteration of the life)")));
        }
        let kind = self.kind.name();
        match (&self.leg, self.kind.needs_leg()) {
            (None, true) => {
                return Err((field("leg"), String::new(), format!("kind {kind} needs a leg: one of {LEGS:?}")))
            }
            (Some(l), true) if !LEGS.contains(&l.as_str()) => {
                return Err((field("leg"), format!("\"{l}\""), format!("one of {LEGS:?}")))
            }
            (Some(l), false) => return Err((field("leg"), format!("\"{l}\""), format!("no leg for kind {kind}"))),
            _ => {}
        }
        match (self.value, self.kind.needs_value()) {
            (None, true) => return Err((field("value"), String::new(), format!("kind {kind} needs a value"))),
            (Some(v), true) => {
                let (lo, hi) = self.kind.value_range();
                if !v.is_finite() || v < lo || v > hi {
                    return Err((field("value"), v.to_string(), format!("{lo}..={hi} for kind {kind}")));
                }
            }
            (Some(v), false) => return Err((field("value"), v.to_string(), format!("no value for kind {kind}"))),
            (None, false) => {}
        }
        match self.until {
            Some(u) if !self.kind.changes_world() => {
                return Err((field("until"), u.to_string(), format!("no until for kind {kind}: it is not a change")))
            }
            Some(u) if u <= self.at || u > iterations => {
                return Err((field("until"), u.to_string(), format!("{}..={iterations} (after at)", self.at + 1)))
            }
            _ => {}
        }
        if self.kind == EventKind::ConeDistance && !walk {
            return Err((field("kind"), format!("\"{kind}\""), "cone-distance is an event of the walk task".into()));
        }
        Ok(())
    }

    fn leg_index(&self) -> Option<usize> {
        self.leg.as_deref().and_then(|l| LEGS.iter().position(|n| *n == l))
    }
}

/// What one leg suffers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegCondition {
    pub locked: bool,
    pub removed: bool,
    /// Fraction of the motors' torque left.
    pub torque: f32,
}

impl Default for LegCondition {
    fn default() -> Self {
        Self { locked: false, removed: false, torque: 1.0 }
    }
}

/// The world of one iteration, as changed by the events so far.
#[derive(Debug, Clone, PartialEq)]
pub struct Conditions {
    pub legs: [LegCondition; 6],
    /// Friction of the ground contacts, when an event changed it.
    pub friction: Option<f32>,
    /// Where the walk task's cone stands, when an event moved it.
    pub cone_distance: Option<f32>,
}

impl Conditions {
    /// The world of iteration `k`: every event that holds at `k` applied in order.
    pub fn at(events: &[Event], k: u64) -> Self {
        let mut c = Self { legs: [LegCondition::default(); 6], friction: None, cone_distance: None };
        for e in events.iter().filter(|e| e.holds_at(k)) {
            let leg = e.leg_index();
            match (e.kind, leg) {
                (EventKind::LockLeg, Some(i)) => c.legs[i].locked = true,
                (EventKind::RemoveLeg, Some(i)) => c.legs[i].removed = true,
                (EventKind::WeakMotor, Some(i)) => c.legs[i].torque = e.value.unwrap_or(1.0),
                (EventKind::Friction, _) => c.friction = e.value,
                (EventKind::ConeDistance, _) => c.cone_distance = e.value,
                _ => {}
            }
        }
        c
    }

    /// True when nothing has changed.
    pub fn intact(&self) -> bool {
        self.legs.iter().all(|l| *l == LegCondition::default())
            && self.friction.is_none()
            && self.cone_distance.is_none()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(at: u64, kind: EventKind, leg: Option<&str>, value: Option<f32>) -> Event {
        Event { at, kind, leg: leg.map(str::to_string), value, until: None }
    }

    #[test]
    fn events_fire_at_their_iteration_and_accumulate() {
        let events = [
            ev(150, EventKind::LockLeg, Some("L2"), None),
            ev(200, EventKind::WeakMotor, Some("R1"), Some(0.3)),
            ev(200, EventKind::Friction, None, Some(0.4)),
        ];
        assert!(Conditions::at(&events, 1).intact());
        assert!(Conditions::at(&events, 149).intact(), "not before its iteration");
        let c = Conditions::at(&events, 150);
        assert!(c.legs[1].locked && !c.intact());
        assert_eq!((c.legs[3].torque, c.friction), (1.0, None));
        let c = Conditions::at(&events, 250);
        assert!(c.legs[1].locked, "a lock stays");
        assert_eq!((c.legs[3].torque, c.friction), (0.3, Some(0.4)));
    }

    #[test]
    fn a_change_with_until_is_undone_there() {
        let heals = [Event { until: Some(225), ..ev(150, EventKind::LockLeg, Some("L2"), None) }];
        assert!(Conditions::at(&heals, 149).intact());
        assert!(Conditions::at(&heals, 150).legs[1].locked && Conditions::at(&heals, 224).legs[1].locked);
        assert!(Conditions::at(&heals, 225).intact() && Conditions::at(&heals, 300).intact(), "healed");
        assert!(heals[0].check(0, 300, true).is_ok());
        for (until, why) in [(150, "151..=300"), (301, "151..=300")] {
            let e = Event { until: Some(until), ..heals[0].clone() }.check(0, 300, true).unwrap_err();
            assert!(e.0 == "events[0].until" && e.2.contains(why), "{e:?}");
        }
        let e = Event { until: Some(200), ..ev(150, EventKind::ClearMemory, None, None) }.check(1, 300, true);
        assert!(e.unwrap_err().0 == "events[1].until");
    }

    #[test]
    fn bad_events_are_named() {
        let e = ev(0, EventKind::LockLeg, Some("L2"), None).check(0, 300, true).unwrap_err();
        assert_eq!(e.0, "events[0].at");
        let e = ev(301, EventKind::LockLeg, Some("L2"), None).check(2, 300, true).unwrap_err();
        assert!(e.0 == "events[2].at" && e.2.contains("1..=300"), "{e:?}");
        let e = ev(10, EventKind::LockLeg, None, None).check(0, 300, true).unwrap_err();
        assert!(e.0 == "events[0].leg" && e.2.contains("needs a leg"), "{e:?}");
        let e = ev(10, EventKind::LockLeg, Some("L4"), None).check(0, 300, true).unwrap_err();
        assert!(e.1.contains("L4"), "{e:?}");
        let e = ev(10, EventKind::WeakMotor, Some("L1"), Some(1.5)).check(0, 300, true).unwrap_err();
        assert!(e.0 == "events[0].value" && e.2.contains("0.01..=1"), "{e:?}");
        let e = ev(10, EventKind::WeakMotor, Some("L1"), None).check(0, 300, true).unwrap_err();
        assert!(e.2.contains("needs a value"), "{e:?}");
        let e = ev(10, EventKind::Friction, Some("L1"), Some(0.5)).check(0, 300, true).unwrap_err();
        assert!(e.2.contains("no leg"), "{e:?}");
        let e = ev(10, EventKind::Friction, None, Some(f32::NAN)).check(0, 300, true).unwrap_err();
        assert_eq!(e.0, "events[0].value");
        let e = ev(10, EventKind::ConeDistance, None, Some(1.5)).check(0, 300, false).unwrap_err();
        assert!(e.2.contains("walk"), "{e:?}");
        assert!(ev(10, EventKind::ConeDistance, None, Some(1.5)).check(0, 300, true).is_ok());
        let e = ev(10, EventKind::ClearMemory, Some("L1"), None).check(0, 300, true).unwrap_err();
        assert!(e.2.contains("no leg"), "{e:?}");
        assert!(ev(10, EventKind::ClearMemory, None, None).check(0, 300, false).is_ok());
        assert!(Conditions::at(&[ev(1, EventKind::ClearMemory, None, None)], 5).intact(), "not a change of the world");
    }
}
