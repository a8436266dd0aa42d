//! The scheduler against the mock clock and a recording fake bus: exact frames at exact times,
//! ramps, stop, e-stop, faults, signals, lockstep, no allocation in the tick loop.

use danced::bus::{BusError, ServoBus};
use danced::clock::{FakeClock, LockstepClock, MockTime, MusicClock};
use danced::retarget::Trajectory as Frames;
use danced::robot::{BusSpec, Joint, Protocol, Robot, ServoModel};
use danced::scheduler::{Config, EStopAction, Outcome, Phase, Scheduler, SchedulerHandle};
use proptest::prelude::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

// ---------------------------------------------------------------------------------------------
// Allocation counting, per thread, armed by the test.

struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
}
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if ARMED.try_with(|a| a.get()).unwrap_or(false) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if ARMED.try_with(|a| a.get()).unwrap_or(false) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        System.realloc(p, l, n)
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

// ---------------------------------------------------------------------------------------------
// A robot, a trajectory and a fake bus.

const HZ: f64 = 100.0;

fn model() -> ServoModel {
    ServoModel {
        name: "xm430-w350".into(),
        model_number: 1020,
        ticks_per_rev: 4096,
        center_ticks: 2048,
        min_ticks: 0,
        max_ticks: 4095,
    }
}

fn robot(joints: usize, latency_s: f64) -> Robot {
    Robot {
        name: "test".into(),
        tick_hz: HZ,
        latency_s,
        tracking_lag_s: 0.0,
        buses: vec![BusSpec {
            name: "a".into(),
            protocol: Protocol::Dynamixel2,
            port: "/dev/null".into(),
            baud: 1_000_000,
        }],
        joints: (0..joints)
            .map(|j| Joint {
                name: format!("j{j}"),
                bus: 0,
                id: j as u8 + 1,
                model: model(),
                zero_offset_ticks: 0,
                direction: if j % 2 == 0 { 1 } else { -1 },
                min_rad: -1.5,
                max_rad: 1.5,
                max_speed_rad_s: 6.0,
                rest_rad: -0.2 + 0.1 * j as f64,
            })
            .collect(),
        mapping: Default::default(),
        torque_off_at_end: false,
    }
}

/// A dance of `secs` seconds: joint j follows a slow sine, distinct at every tick.
fn frames(joints: usize, secs: f64) -> Frames {
    let n = (secs * HZ) as usize + 1;
    let mut a = Vec::with_capacity(n * joints);
    for k in 0..n {
        for j in 0..joints {
            a.push(0.8 * ((k as f64 / HZ) * 2.0 + j as f64).sin());
        }
    }
    Frames::from_angles(HZ, joints, a).unwrap()
}

#[derive(Clone, Debug, PartialEq)]
enum Ev {
    Goals { t: f64, goals: Vec<(u8, i32)> },
    Read { t: f64 },
    Torque { t: f64, on: bool, ids: Vec<u8> },
}

type Hook = Box<dyn FnMut(&Ev, usize) -> Option<BusError> + Send>;

/// Servos that reach their goal at once; every call is logged with the music time; a hook may
/// fail a call (its result) or act (stop, e-stop, advance the clock). For reads, the hook's
/// error with an id fails that servo's slot only; a `Port` error fails the whole bus.
struct FakeBus {
    log: Arc<Mutex<Vec<Ev>>>,
    time: MockTime,
    present: HashMap<u8, i32>,
    hook: Hook,
    writes: usize,
}

impl FakeBus {
    fn new(time: &MockTime, present: &[(u8, i32)], hook: Hook) -> (FakeBus, Arc<Mutex<Vec<Ev>>>) {
        let log = Arc::new(Mutex::new(Vec::new()));
        let bus = FakeBus {
            log: log.clone(),
            time: time.clone(),
            present: present.iter().copied().collect(),
            hook,
            writes: 0,
        };
        (bus, log)
    }
}

impl ServoBus for FakeBus {
    fn write_goals(&mut self, goals: &[(u8, i32)]) -> Result<(), BusError> {
        let ev = Ev::Goals {
            t: self.time.now(),
            goals: goals.to_vec(),
        };
        self.writes += 1;
        if let Some(e) = (self.hook)(&ev, self.writes) {
            return Err(e);
        }
        for &(id, g) in goals {
            self.present.insert(id, g);
        }
        self.log.lock().unwrap().push(ev);
        Ok(())
    }
    fn read_positions(
        &mut self,
        ids: &[u8],
        out: &mut [Result<i32, BusError>],
    ) -> Result<(), BusError> {
        let ev = Ev::Read { t: self.time.now() };
        let fail = (self.hook)(&ev, self.writes);
        self.log.lock().unwrap().push(ev);
        if let Some(e @ BusError::Port { .. }) = fail {
            return Err(e);
        }
        for (k, id) in ids.iter().enumerate() {
            out[k] = match &fail {
                Some(
                    e @ (BusError::Timeout { id: i, .. }
                    | BusError::Corrupt { id: i, .. }
                    | BusError::Hardware { id: i, .. }),
                ) if i == id => Err(e.clone()),
                _ => Ok(*self.present.get(id).unwrap_or(&2048)),
            };
        }
        Ok(())
    }
    fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError> {
        let ev = Ev::Torque {
            t: self.time.now(),
            on,
            ids: ids.to_vec(),
        };
        if let Some(e) = (self.hook)(&ev, self.writes) {
            return Err(e);
        }
        self.log.lock().unwrap().push(ev);
        Ok(())
    }
}

fn no_hook() -> Hook {
    Box::new(|_, _| None)
}

fn goals(log: &[Ev]) -> Vec<(f64, Vec<(u8, i32)>)> {
    log.iter()
        .filter_map(|e| match e {
            Ev::Goals { t, goals } => Some((*t, goals.clone())),
            _ => None,
        })
        .collect()
}

fn ticks_of(r: &Robot, pose: &[f64]) -> Vec<(u8, i32)> {
    r.joints
        .iter()
        .zip(pose)
        .map(|(j, &a)| (j.id, j.to_ticks(a)))
        .collect()
}

fn at_rest(r: &Robot) -> Vec<(u8, i32)> {
    r.joints
        .iter()
        .map(|j| (j.id, j.to_ticks(j.rest_rad)))
        .collect()
}

fn run_fake(
    r: &Robot,
    f: impl Into<Arc<Frames>>,
    cfg: Config,
    present: &[(u8, i32)],
    hook: Hook,
) -> (danced::scheduler::Report, Vec<Ev>) {
    let (clock, time) = FakeClock::new();
    let (bus, log) = FakeBus::new(&time, present, hook);
    let mut s = Scheduler::new(r, f, vec![bus], clock, cfg).unwrap();
    let rep = s.run();
    let log = log.lock().unwrap().clone();
    (rep, log)
}

fn centred(r: &Robot) -> Vec<(u8, i32)> {
    r.joints.iter().map(|j| (j.id, j.to_ticks(0.0))).collect()
}

// ---------------------------------------------------------------------------------------------

#[test]
fn the_frame_sent_at_music_time_t_is_the_pose_at_t_plus_latency() {
    for latency in [0.03, 0.0125, -0.02] {
        let r = robot(4, latency);
        let f = frames(4, 2.0);
        let (rep, log) = run_fake(&r, f.clone(), Config::default(), &centred(&r), no_hook());
        assert_eq!(rep.outcome, Outcome::Finished, "latency {latency}");
        let mut dance = 0;
        let mut pose = vec![0.0; 4];
        for (t, g) in goals(&log) {
            let p = t + latency;
            if (-1e-9..=f.duration_s() + 1e-9).contains(&p) {
                f.pose_at(p, &mut pose);
                assert_eq!(
                    g,
                    ticks_of(&r, &pose),
                    "latency {latency}: goal at music {t:.4} is not the pose at {p:.4}"
                );
                dance += 1;
            }
        }
        // Every tick of the dance went out once (the mock clock is never late).
        assert_eq!(dance, f.len(), "latency {latency}");
        assert_eq!(rep.stats.late_ticks, 0);
        assert_eq!(rep.stats.jitter_max_ms, 0.0);
    }
}

#[test]
fn a_late_tick_sends_the_pose_for_the_time_it_actually_runs_at() {
    let r = robot(3, 0.0125);
    let f = frames(3, 3.0);
    let (clock, time) = FakeClock::new();
    let t2 = time.clone();
    // Every 7th write takes 13.7 ms: the next tick runs 3.7 ms late, between two frames.
    let hook: Hook = Box::new(move |ev, n| {
        if matches!(ev, Ev::Goals { .. }) && n % 7 == 0 {
            t2.advance(0.0137);
        }
        None
    });
    let (bus, log) = FakeBus::new(&time, &centred(&r), hook);
    let mut s = Scheduler::new(&r, f.clone(), vec![bus], clock, Config::default()).unwrap();
    let rep = s.run();
    assert_eq!(rep.outcome, Outcome::Finished);
    let mut pose = vec![0.0; 3];
    let mut between = 0;
    for (t, g) in goals(&log.lock().unwrap()) {
        let p = t + 0.0125;
        if (0.0..=f.duration_s()).contains(&p) {
            f.pose_at(p, &mut pose);
            assert_eq!(g, ticks_of(&r, &pose), "goal at music {t:.5}");
            let frac = (p * HZ).fract();
            if frac > 0.1 && frac < 0.9 {
                between += 1;
            }
        }
    }
    assert!(
        between > 30,
        "late ticks fall between frames and are interpolated: {between}"
    );
    assert!(
        rep.stats.late_ticks == 0 && (rep.stats.jitter_max_ms - 3.7).abs() < 0.01,
        "{:?}",
        rep.stats
    );
}

#[test]
fn frames_go_out_on_the_tick_grid_of_the_music() {
    let r = robot(2, 0.03);
    let (rep, log) = run_fake(
        &r,
        frames(2, 1.0),
        Config::default(),
        &centred(&r),
        no_hook(),
    );
    let g = goals(&log);
    let t0 = g[0].0;
    assert!(
        (t0 - (-rep.ramp_in_s - 0.03)).abs() < 1e-9,
        "the clock starts a ramp plus the latency before the music: {t0}"
    );
    for (k, (t, _)) in g.iter().enumerate() {
        assert!((t - (t0 + k as f64 / HZ)).abs() < 1e-9, "write {k} at {t}");
    }
    assert_eq!(rep.stats.ticks as usize, g.len());
    assert_eq!(rep.stats.frames_sent as usize, g.len());
}

#[test]
fn ramp_in_starts_at_the_present_pose_and_reaches_the_first_frame_before_the_music() {
    let r = robot(3, 0.0);
    let f = frames(3, 1.0);
    // Present pose away from the first frame.
    let present: Vec<(u8, i32)> = r.joints.iter().map(|j| (j.id, j.to_ticks(-0.6))).collect();
    let (rep, log) = run_fake(&r, f.clone(), Config::default(), &present, no_hook());
    assert!(rep.ramp_in_s >= 1.0);
    let log_goals = goals(&log);
    // Torque on comes before the first goal.
    let first_goal = log
        .iter()
        .position(|e| matches!(e, Ev::Goals { .. }))
        .unwrap();
    assert!(log[..first_goal]
        .iter()
        .any(|e| matches!(e, Ev::Torque { on: true, .. })));
    assert_eq!(
        log_goals[0].1, present,
        "the first goal is the present pose: no jump"
    );
    let ramp: Vec<_> = log_goals.iter().filter(|(t, _)| *t < 0.0).collect();
    let ramp_secs = ramp.len() as f64 / HZ;
    assert!(ramp_secs >= 1.0, "ramp of {ramp_secs} s");
    // Monotone towards the first frame, and the first frame exactly at music time 0.
    let first = ticks_of(&r, f.frame(0));
    for w in ramp.windows(2) {
        for (k, &(_, goal)) in first.iter().enumerate().take(3) {
            let (a, b) = (w[0].1[k].1, w[1].1[k].1);
            assert!(
                (b - goal).abs() <= (a - goal).abs(),
                "joint {k} moves away from the first frame: {a} -> {b} (goal {goal})"
            );
        }
    }
    let at0 = log_goals.iter().find(|(t, _)| t.abs() < 1e-9).unwrap();
    assert_eq!(at0.1, first);
}

#[test]
fn a_long_way_under_a_slow_speed_limit_ramps_longer_than_a_second() {
    let mut r = robot(2, 0.0);
    for j in &mut r.joints {
        j.max_speed_rad_s = 0.5;
    }
    let present: Vec<(u8, i32)> = r.joints.iter().map(|j| (j.id, j.to_ticks(-1.4))).collect();
    let f = Frames::from_angles(HZ, 2, vec![1.4; 2 * 50]).unwrap();
    let (rep, log) = run_fake(&r, f, Config::default(), &present, no_hook());
    assert!(
        rep.ramp_in_s > 6.0,
        "2.8 rad at 0.5 rad/s needs over 5.6 s: {}",
        rep.ramp_in_s
    );
    // No step ever beats the speed limit (in ticks, one tick of rounding allowed).
    let per_tick = 0.5 / HZ * 4096.0 / std::f64::consts::TAU;
    for w in goals(&log).windows(2) {
        for k in 0..2 {
            let d = (w[1].1[k].1 - w[0].1[k].1).abs() as f64;
            assert!(d <= per_tick + 1.0, "step of {d} ticks > {per_tick}");
        }
    }
}

#[test]
fn the_end_ramps_to_rest_then_torque_off_when_configured() {
    let r = robot(3, 0.0);
    let f = frames(3, 1.0);
    let cfg = Config {
        torque_off_at_end: true,
        ..Config::default()
    };
    let (rep, log) = run_fake(&r, f.clone(), cfg, &centred(&r), no_hook());
    assert_eq!(rep.outcome, Outcome::Finished);
    let g = goals(&log);
    let last = g.last().unwrap();
    assert_eq!(last.1, at_rest(&r), "the last goal is the rest pose");
    assert!(
        last.0 >= f.duration_s() + 1.0,
        "a ramp out of at least the configured time: ends at {}",
        last.0
    );
    assert!(
        matches!(log.last().unwrap(), Ev::Torque { on: false, .. }),
        "torque off last: {:?}",
        log.last()
    );
    // Without the setting, the torque stays on.
    let (_, log) = run_fake(&r, f, Config::default(), &centred(&r), no_hook());
    assert!(!log
        .iter()
        .any(|e| matches!(e, Ev::Torque { on: false, .. })));
}

#[test]
fn stop_ramps_to_rest_from_where_the_robot_is() {
    let r = robot(3, 0.0);
    let f = frames(3, 10.0);
    let handle: Arc<Mutex<Option<SchedulerHandle>>> = Arc::default();
    let h2 = handle.clone();
    let (clock, time) = FakeClock::new();
    let t2 = time.clone();
    let hook: Hook = Box::new(move |ev, _| {
        if let Ev::Goals { t, .. } = ev {
            if (*t - 2.0).abs() < 1e-9 {
                h2.lock().unwrap().as_ref().unwrap().stop();
            }
        }
        let _ = t2.now();
        None
    });
    let (bus, log) = FakeBus::new(&time, &centred(&r), hook);
    let mut s = Scheduler::new(&r, f.clone(), vec![bus], clock, Config::default()).unwrap();
    *handle.lock().unwrap() = Some(s.handle());
    let rep = s.run();
    assert_eq!(rep.outcome, Outcome::Stopped);
    assert_eq!(s.handle().status().phase, Phase::Done);
    let g = goals(&log.lock().unwrap());
    let last = g.last().unwrap();
    assert_eq!(last.1, at_rest(&r));
    assert!(
        last.0 < 4.0,
        "stopped at 2 s, the ramp ends well before the song's 10 s: {}",
        last.0
    );
    // No jump at the stop: consecutive goals within the speed limit.
    let per_tick = 6.0 / HZ * 4096.0 / std::f64::consts::TAU;
    for w in g.windows(2) {
        for k in 0..3 {
            assert!(((w[1].1[k].1 - w[0].1[k].1).abs() as f64) <= per_tick + 1.0);
        }
    }
}

fn estop_run(action: EStopAction) -> (Outcome, Vec<Ev>) {
    let r = robot(3, 0.0);
    let handle: Arc<Mutex<Option<SchedulerHandle>>> = Arc::default();
    let h2 = handle.clone();
    let hook: Hook = Box::new(move |ev, _| {
        if let Ev::Goals { t, .. } = ev {
            if (*t - 1.0).abs() < 1e-9 {
                h2.lock().unwrap().as_ref().unwrap().estop();
            }
        }
        None
    });
    let (clock, time) = FakeClock::new();
    let (bus, log) = FakeBus::new(&time, &centred(&r), hook);
    let cfg = Config {
        estop: action,
        read_every: 1,
        ..Config::default()
    };
    let mut s = Scheduler::new(&r, frames(3, 5.0), vec![bus], clock, cfg).unwrap();
    *handle.lock().unwrap() = Some(s.handle());
    let rep = s.run();
    assert_eq!(s.handle().status().phase, Phase::EStopped);
    let log = log.lock().unwrap().clone();
    (rep.outcome, log)
}

#[test]
fn estop_cuts_torque_within_one_tick() {
    let (outcome, log) = estop_run(EStopAction::TorqueOff);
    assert_eq!(
        outcome,
        Outcome::EStopped {
            action: EStopAction::TorqueOff
        }
    );
    let at = log
        .iter()
        .position(|e| matches!(e, Ev::Goals { t, .. } if (*t - 1.0).abs() < 1e-9))
        .unwrap();
    let after: Vec<_> = log[at + 1..]
        .iter()
        .filter(|e| !matches!(e, Ev::Read { .. }))
        .collect();
    assert_eq!(
        after.len(),
        1,
        "only torque off after the e-stop: {after:?}"
    );
    match after[0] {
        Ev::Torque { t, on: false, ids } => {
            assert!(
                *t <= 1.0 + 1.0 / HZ + 1e-9,
                "torque off at {t}, more than a tick after the e-stop"
            );
            assert_eq!(ids, &vec![1, 2, 3]);
        }
        e => panic!("expected torque off, got {e:?}"),
    }
}

#[test]
fn estop_hold_sends_nothing_more() {
    let (outcome, log) = estop_run(EStopAction::Hold);
    assert_eq!(
        outcome,
        Outcome::EStopped {
            action: EStopAction::Hold
        }
    );
    let at = log
        .iter()
        .position(|e| matches!(e, Ev::Goals { t, .. } if (*t - 1.0).abs() < 1e-9))
        .unwrap();
    assert!(
        log[at + 1..].iter().all(|e| matches!(e, Ev::Read { .. })),
        "{:?}",
        &log[at + 1..]
    );
}

#[test]
fn one_missed_answer_skips_that_servo_for_one_tick_and_is_counted() {
    let r = robot(3, 0.0);
    let mut fired = false;
    let hook: Hook = Box::new(move |ev, _| match ev {
        Ev::Read { t } if *t >= 0.5 && !fired => {
            fired = true;
            Some(BusError::Timeout {
                id: 2,
                waited_ms: 5,
            })
        }
        _ => None,
    });
    let (rep, log) = run_fake(
        &r,
        frames(3, 1.0),
        Config {
            read_every: 1,
            ..Config::default()
        },
        &centred(&r),
        hook,
    );
    assert_eq!(rep.outcome, Outcome::Finished);
    assert_eq!(rep.stats.bus_errors, 1);
    assert_eq!(rep.stats.skipped_goals, 1);
    let g = goals(&log);
    let short: Vec<_> = g.iter().filter(|(_, g)| g.len() != 3).collect();
    assert_eq!(short.len(), 1, "one write leaves a servo out");
    assert_eq!(
        short[0].1.iter().map(|x| x.0).collect::<Vec<_>>(),
        vec![1, 3]
    );
}

#[test]
fn a_read_that_fails_for_every_servo_at_once_is_one_bus_error_and_skips_nobody() {
    let r = robot(3, 0.0);
    /// Loses the whole reply of the next reads it is told to.
    struct AllSilent<B>(B, Arc<Mutex<u32>>);
    impl<B: ServoBus> ServoBus for AllSilent<B> {
        fn write_goals(&mut self, g: &[(u8, i32)]) -> Result<(), BusError> {
            self.0.write_goals(g)
        }
        fn read_positions(
            &mut self,
            ids: &[u8],
            out: &mut [Result<i32, BusError>],
        ) -> Result<(), BusError> {
            self.0.read_positions(ids, out)?;
            let mut left = self.1.lock().unwrap();
            if *left > 0 {
                *left -= 1;
                for (o, &id) in out.iter_mut().zip(ids) {
                    *o = Err(BusError::Timeout { id, waited_ms: 5 });
                }
            }
            Ok(())
        }
        fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError> {
            self.0.set_torque(ids, on)
        }
    }
    let (clock, time) = FakeClock::new();
    let left = Arc::new(Mutex::new(0));
    let l2 = left.clone();
    let t2 = time.clone();
    let arm: Hook = Box::new(move |ev, _| {
        if let Ev::Goals { t, .. } = ev {
            if (*t - 0.5).abs() < 1e-9 {
                *l2.lock().unwrap() = 2;
            }
        }
        let _ = t2.now();
        None
    });
    let (bus, log) = FakeBus::new(&time, &centred(&r), arm);
    let cfg = Config {
        read_every: 1,
        ..Config::default()
    };
    let mut s = Scheduler::new(&r, frames(3, 1.0), vec![AllSilent(bus, left)], clock, cfg).unwrap();
    let rep = s.run();
    assert_eq!(rep.outcome, Outcome::Finished);
    assert_eq!(rep.stats.bus_errors, 2, "two lost replies, one error each");
    assert_eq!(rep.stats.skipped_goals, 0);
    assert!(
        goals(&log.lock().unwrap())
            .iter()
            .all(|(_, g)| g.len() == 3),
        "every write carries every servo"
    );
}

#[test]
fn a_servo_that_stops_answering_stops_the_run_holding() {
    let r = robot(3, 0.0);
    let hook: Hook = Box::new(move |ev, _| match ev {
        Ev::Read { t } if *t >= 0.5 => Some(BusError::Timeout {
            id: 3,
            waited_ms: 5,
        }),
        _ => None,
    });
    let cfg = Config {
        read_every: 1,
        max_fault_run: 4,
        ..Config::default()
    };
    let (rep, log) = run_fake(&r, frames(3, 2.0), cfg, &centred(&r), hook);
    match &rep.outcome {
        Outcome::Faulted { joint, error, .. } => {
            assert_eq!(joint.as_deref(), Some("j2"));
            assert_eq!(
                *error,
                BusError::Timeout {
                    id: 3,
                    waited_ms: 5
                }
            );
        }
        o => panic!("expected a fault, got {o:?}"),
    }
    assert_eq!(rep.stats.bus_errors, 4);
    // Holding: the last event is the failed read (nothing sent after, no torque off).
    assert!(matches!(log.last().unwrap(), Ev::Read { .. }));
    let last_write = goals(&log).last().unwrap().0;
    assert!(
        last_write < 0.6,
        "stopped within the run of faults, not at the end: {last_write}"
    );
}

#[test]
fn a_bus_that_disappears_stops_the_run_at_once() {
    let r = robot(3, 0.0);
    let hook: Hook = Box::new(move |ev, _| match ev {
        Ev::Goals { t, .. } if *t >= 0.25 => Some(BusError::Port {
            port: "/dev/ttyUSB0".into(),
            detail: "gone".into(),
        }),
        _ => None,
    });
    let (rep, log) = run_fake(&r, frames(3, 2.0), Config::default(), &centred(&r), hook);
    match &rep.outcome {
        Outcome::Faulted {
            joint: None,
            bus: 0,
            error: BusError::Port { .. },
        } => {}
        o => panic!("expected a port fault, got {o:?}"),
    }
    assert!(goals(&log).iter().all(|(t, _)| *t < 0.25));
    assert_eq!(rep.stats.bus_errors, 1);
}

#[test]
fn a_hardware_error_stops_at_once() {
    let r = robot(2, 0.0);
    let hook: Hook = Box::new(move |ev, _| match ev {
        Ev::Read { t } if *t >= 0.3 => Some(BusError::Hardware {
            id: 1,
            detail: "overload".into(),
        }),
        _ => None,
    });
    let (rep, _) = run_fake(
        &r,
        frames(2, 2.0),
        Config {
            read_every: 1,
            ..Config::default()
        },
        &centred(&r),
        hook,
    );
    assert!(
        matches!(&rep.outcome, Outcome::Faulted { joint: Some(j), .. } if j == "j0"),
        "{:?}",
        rep.outcome
    );
    assert_eq!(rep.stats.bus_errors, 1);
}

#[test]
fn a_servo_silent_at_the_start_refuses_to_start() {
    let r = robot(2, 0.0);
    let hook: Hook = Box::new(move |ev, _| match ev {
        Ev::Read { .. } => Some(BusError::Timeout {
            id: 2,
            waited_ms: 5,
        }),
        _ => None,
    });
    let (rep, log) = run_fake(&r, frames(2, 1.0), Config::default(), &centred(&r), hook);
    assert!(
        matches!(&rep.outcome, Outcome::Faulted { joint: Some(j), .. } if j == "j1"),
        "{:?}",
        rep.outcome
    );
    assert!(goals(&log).is_empty(), "no goal without a present pose");
}

#[test]
fn sigterm_in_the_middle_of_a_song_ends_at_rest_with_torque_off() {
    let r = robot(3, 0.0);
    let hook: Hook = Box::new(move |ev, _| {
        if let Ev::Goals { t, .. } = ev {
            if (*t - 3.0).abs() < 1e-9 {
                // SAFETY: raising a signal on this thread; the handler only stores an atomic.
                unsafe { libc::raise(libc::SIGTERM) };
            }
        }
        None
    });
    let (clock, time) = FakeClock::new();
    let (bus, log) = FakeBus::new(&time, &centred(&r), hook);
    let cfg = Config {
        torque_off_at_end: true,
        ..Config::default()
    };
    let mut s = Scheduler::new(&r, frames(3, 30.0), vec![bus], clock, cfg).unwrap();
    s.handle().stop_on_signals().unwrap();
    let rep = s.run();
    assert_eq!(rep.outcome, Outcome::Stopped);
    let log = log.lock().unwrap();
    let g = goals(&log);
    assert_eq!(g.last().unwrap().1, at_rest(&r));
    assert!(g.last().unwrap().0 < 6.0);
    assert!(matches!(log.last().unwrap(), Ev::Torque { on: false, .. }));
}

#[test]
fn late_ticks_and_jitter_are_measured_on_the_clock() {
    let r = robot(2, 0.0);
    let (clock, time) = FakeClock::new();
    let t2 = time.clone();
    // Ten writes take 17 ms: each makes the next tick 7 ms late.
    let hook: Hook = Box::new(move |ev, n| {
        if matches!(ev, Ev::Goals { .. }) && n % 50 == 0 && n <= 500 {
            t2.advance(0.017);
        }
        None
    });
    let (bus, _) = FakeBus::new(&time, &centred(&r), hook);
    let mut s = Scheduler::new(&r, frames(2, 5.0), vec![bus], clock, Config::default()).unwrap();
    let rep = s.run();
    assert_eq!(rep.stats.late_ticks, 10);
    assert!(
        (rep.stats.jitter_max_ms - 7.0).abs() < 0.01,
        "{}",
        rep.stats.jitter_max_ms
    );
    assert_eq!(rep.stats.jitter_p50_ms, 0.0);
    let st = s.handle().status();
    assert_eq!(
        (st.late_ticks, st.jitter_max_ms, st.jitter_p99_ms),
        (10, rep.stats.jitter_max_ms, rep.stats.jitter_p99_ms),
        "the status has the same figures as the report"
    );
    // The late ticks send the pose for the time they actually ran at.
    assert_eq!(rep.outcome, Outcome::Finished);
}

#[test]
fn a_clock_jump_skips_ticks_and_the_goals_stay_within_the_speed_guard() {
    let r = robot(2, 0.0);
    let (clock, time) = FakeClock::new();
    let t2 = time.clone();
    let mut jumped = false;
    let hook: Hook = Box::new(move |ev, _| {
        if let Ev::Goals { t, .. } = ev {
            if *t >= 1.0 && !jumped {
                jumped = true;
                t2.advance(0.5);
            }
        }
        None
    });
    let (bus, log) = FakeBus::new(&time, &centred(&r), hook);
    let mut s = Scheduler::new(&r, frames(2, 3.0), vec![bus], clock, Config::default()).unwrap();
    let rep = s.run();
    assert_eq!(
        rep.stats.skipped_ticks, 49,
        "half a second of ticks passed over"
    );
    assert_eq!(
        rep.stats.late_ticks, 0,
        "the tick after the jump runs on the new grid"
    );
    let guard = 6.0 * 1.5 * 0.5 * 4096.0 / std::f64::consts::TAU;
    for w in goals(&log.lock().unwrap()).windows(2) {
        for k in 0..2 {
            assert!(((w[1].1[k].1 - w[0].1[k].1).abs() as f64) <= guard + 1.0);
        }
    }
}

#[test]
fn lockstep_writes_then_reads_and_advances_one_tick_per_cycle() {
    let r = robot(2, 0.0);
    let (_, time) = FakeClock::new(); // only for the log's timestamps (stays at 0)
    let (bus, log) = FakeBus::new(&time, &centred(&r), no_hook());
    let cfg = Config {
        read_every: 1,
        ..Config::default()
    };
    let f = frames(2, 1.0);
    let mut s = Scheduler::new(&r, f.clone(), vec![bus], LockstepClock::new(HZ), cfg).unwrap();
    let rep = s.run();
    assert_eq!(rep.outcome, Outcome::Finished);
    let log = log.lock().unwrap();
    let io: Vec<_> = log
        .iter()
        .filter(|e| !matches!(e, Ev::Torque { .. }))
        .collect();
    // The start reads the present pose once; then strictly write, read, write, read...
    assert!(matches!(io[0], Ev::Read { .. }));
    for (k, e) in io[1..].iter().enumerate() {
        assert_eq!(
            matches!(e, Ev::Goals { .. }),
            k % 2 == 0,
            "event {k}: {e:?}"
        );
    }
    let cycles = (io.len() - 1) / 2;
    assert_eq!(cycles as u64, rep.stats.ticks);
    let (clock, _) = s.into_parts();
    let expect = -rep.ramp_in_s + cycles as f64 / HZ;
    let mut c = clock;
    assert!(
        (c.now() - expect).abs() < 1e-9,
        "music at {} after {cycles} cycles, expected {expect}",
        c.now()
    );
    assert_eq!(rep.stats.late_ticks, 0);
    assert_eq!(rep.stats.skipped_ticks, 0);
}

/// A bus that neither logs nor allocates.
struct QuietBus {
    ticks: u64,
    present: [i32; 32],
}
impl ServoBus for QuietBus {
    fn write_goals(&mut self, goals: &[(u8, i32)]) -> Result<(), BusError> {
        self.ticks += 1;
        if self.ticks == 200 {
            ARMED.with(|a| a.set(true));
        }
        if self.ticks == 600 {
            ARMED.with(|a| a.set(false));
        }
        for &(id, g) in goals {
            self.present[id as usize] = g;
        }
        Ok(())
    }
    fn read_positions(
        &mut self,
        ids: &[u8],
        out: &mut [Result<i32, BusError>],
    ) -> Result<(), BusError> {
        for (o, &id) in out.iter_mut().zip(ids) {
            *o = Ok(self.present[id as usize]);
        }
        Ok(())
    }
    fn set_torque(&mut self, _ids: &[u8], _on: bool) -> Result<(), BusError> {
        Ok(())
    }
}

#[test]
fn the_tick_loop_does_not_allocate() {
    let r = robot(20, 0.02);
    let (clock, _) = FakeClock::new();
    let bus = QuietBus {
        ticks: 0,
        present: [2048; 32],
    };
    let cfg = Config {
        read_every: 3,
        ..Config::default()
    };
    let mut s = Scheduler::new(&r, frames(20, 8.0), vec![bus], clock, cfg).unwrap();
    let rep = s.run();
    ARMED.with(|a| a.set(false));
    assert_eq!(rep.outcome, Outcome::Finished);
    assert!(s.buses()[0].ticks > 600);
    assert_eq!(
        ALLOCS.load(Ordering::SeqCst),
        0,
        "allocations in 400 ticks (ramp in, dance, reads)"
    );
}

#[test]
fn spawned_on_its_own_thread_it_reports_status_and_stops_on_request() {
    let r = robot(2, 0.0);
    struct SlowBus;
    impl ServoBus for SlowBus {
        fn write_goals(&mut self, _: &[(u8, i32)]) -> Result<(), BusError> {
            std::thread::sleep(std::time::Duration::from_micros(300));
            Ok(())
        }
        fn read_positions(
            &mut self,
            _: &[u8],
            out: &mut [Result<i32, BusError>],
        ) -> Result<(), BusError> {
            out.iter_mut().for_each(|o| *o = Ok(2048));
            Ok(())
        }
        fn set_torque(&mut self, _: &[u8], _: bool) -> Result<(), BusError> {
            Ok(())
        }
    }
    let s = Scheduler::new(
        &r,
        frames(2, 600.0),
        vec![SlowBus],
        LockstepClock::new(HZ),
        Config::default(),
    )
    .unwrap();
    let (h, join) = s.spawn().unwrap();
    while h.status().phase != Phase::Dancing {
        std::thread::yield_now();
    }
    let st = h.status();
    assert!(
        st.music_s >= -1.0 / HZ - 1e-9 && st.tick > 0 && (st.duration_s - 600.0).abs() < 1e-9,
        "{st:?}"
    );
    h.stop();
    let (rep, _) = join.join().unwrap();
    assert_eq!(rep.outcome, Outcome::Stopped);
    assert_eq!(h.status().phase, Phase::Done);
    assert!(
        rep.stats.last_s < 300.0,
        "stopped long before the end: {}",
        rep.stats.last_s
    );
}

#[test]
fn mismatched_inputs_are_refused() {
    let r = robot(3, 0.0);
    let (clock, time) = FakeClock::new();
    let (bus, _) = FakeBus::new(&time, &[], no_hook());
    let e = Scheduler::new(
        &r,
        frames(2, 1.0),
        vec![bus],
        clock.clone(),
        Config::default(),
    )
    .err()
    .unwrap();
    assert!(
        e.to_string().contains("2 joints") && e.to_string().contains("has 3"),
        "{e}"
    );
    assert_eq!(e.buses.len(), 1, "a refused start hands the buses back");
    let e = Scheduler::<_, FakeBus>::new(&r, frames(3, 1.0), vec![], clock, Config::default())
        .err()
        .unwrap();
    assert!(e.to_string().contains("1 buses, 0 were given"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    /// Whatever the trajectory and the present pose (even outside the limits), no goal leaves
    /// the joint limits, and no step is faster than the guard allows.
    #[test]
    fn goals_stay_within_limits_and_the_speed_guard(
        angles in proptest::collection::vec(-3.0f64..3.0, 2 * 30),
        present in proptest::collection::vec(0i32..4096, 2),
        latency in -0.05f64..0.05,
    ) {
        let r = robot(2, latency);
        let f = Frames::from_angles(HZ / 5.0, 2, angles).unwrap(); // 5 ticks per frame
        let p: Vec<(u8, i32)> = r.joints.iter().zip(&present).map(|(j, &t)| (j.id, t)).collect();
        let (rep, log) = run_fake(&r, f, Config::default(), &p, no_hook());
        prop_assert_eq!(rep.outcome, Outcome::Finished);
        let g = goals(&log);
        let step = 6.0 * 1.5 / HZ * 4096.0 / std::f64::consts::TAU + 1.0;
        for (k, j) in r.joints.iter().enumerate() {
            let (lo, hi) = (j.to_ticks(j.min_rad).min(j.to_ticks(j.max_rad)), j.to_ticks(j.min_rad).max(j.to_ticks(j.max_rad)));
            for (_, goal) in &g {
                prop_assert!(goal[k].1 >= lo && goal[k].1 <= hi, "goal {} outside [{lo}, {hi}]", goal[k].1);
            }
            for w in g.windows(2) {
                prop_assert!(((w[1].1[k].1 - w[0].1[k].1).abs() as f64) <= step);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The same faults through the real Dynamixel bus and the protocol-speaking fake servos.

mod over_fake_servos {
    use super::*;
    use danced::bus::dynamixel::DynamixelBus;
    use danced::bus::fake::{FakeServoSet, Fault};
    use danced::bus::transport::{MemoryCloser, MemoryTransport};

    /// A Dynamixel bus to fake servos in memory; `at_write` runs before write number n.
    struct Hooked {
        bus: DynamixelBus<MemoryTransport>,
        writes: usize,
        at_write: Box<dyn FnMut(usize) + Send>,
    }
    impl ServoBus for Hooked {
        fn write_goals(&mut self, g: &[(u8, i32)]) -> Result<(), BusError> {
            self.writes += 1;
            (self.at_write)(self.writes);
            self.bus.write_goals(g)
        }
        fn read_positions(
            &mut self,
            ids: &[u8],
            out: &mut [Result<i32, BusError>],
        ) -> Result<(), BusError> {
            self.bus.read_positions(ids, out)
        }
        fn set_torque(&mut self, ids: &[u8], on: bool) -> Result<(), BusError> {
            self.bus.set_torque(ids, on)
        }
    }

    fn setup(
        at_write: impl FnMut(usize, &FakeServoSet, &MemoryCloser) + Send + 'static,
    ) -> (Robot, Hooked, FakeServoSet, impl Drop) {
        let r = robot(3, 0.0);
        let set = FakeServoSet::new(Protocol::Dynamixel2, [1, 2, 3]);
        set.set_time_constant(std::time::Duration::ZERO);
        set.set_recording(false);
        let (host, server) = set.connect();
        let closer = host.closer();
        let (s2, mut f) = (set.clone(), at_write);
        let bus = DynamixelBus::new(host, "memory", 1_000_000);
        let hooked = Hooked {
            bus,
            writes: 0,
            at_write: Box::new(move |n| f(n, &s2, &closer)),
        };
        (r, hooked, set, server)
    }

    #[test]
    fn a_fake_servo_that_stops_answering_stops_the_run_holding() {
        let (r, bus, set, _server) = setup(|n, set, _| {
            if n == 150 {
                set.set_fault(2, Fault::Silent);
            }
        });
        let (clock, _) = FakeClock::new();
        let cfg = Config {
            read_every: 1,
            max_fault_run: 3,
            ..Config::default()
        };
        let mut s = Scheduler::new(&r, frames(3, 3.0), vec![bus], clock, cfg).unwrap();
        let rep = s.run();
        match &rep.outcome {
            Outcome::Faulted {
                joint: Some(j),
                error: BusError::Timeout { id: 2, .. },
                ..
            } => assert_eq!(j, "j1"),
            o => panic!("expected servo 2 to fault, got {o:?}"),
        }
        assert_eq!(rep.stats.bus_errors, 3);
        assert!(
            rep.stats.ticks < 160,
            "stopped within a few ticks of the silence: {}",
            rep.stats.ticks
        );
        assert_eq!(set.torque(1), Some(true), "holding: torque stays on");
    }

    #[test]
    fn a_bus_that_disappears_stops_the_run() {
        let (r, bus, _set, _server) = setup(|n, _, closer| {
            if n == 120 {
                closer.close();
            }
        });
        let (clock, _) = FakeClock::new();
        let mut s =
            Scheduler::new(&r, frames(3, 3.0), vec![bus], clock, Config::default()).unwrap();
        let rep = s.run();
        assert!(
            matches!(
                &rep.outcome,
                Outcome::Faulted {
                    joint: None,
                    error: BusError::Port { .. },
                    ..
                }
            ),
            "{:?}",
            rep.outcome
        );
        assert_eq!(rep.stats.frames_sent, 119);
    }

    #[test]
    fn a_whole_dance_reaches_the_fake_servos_and_ends_at_rest_with_torque_off() {
        let (r, bus, set, _server) = setup(|_, _, _| {});
        let (clock, _) = FakeClock::new();
        let cfg = Config {
            torque_off_at_end: true,
            read_every: 1,
            ..Config::default()
        };
        let mut s = Scheduler::new(&r, frames(3, 2.0), vec![bus], clock, cfg).unwrap();
        let rep = s.run();
        assert_eq!(rep.outcome, Outcome::Finished);
        assert_eq!(rep.stats.bus_errors, 0);
        // A round trip, so that the fake servos have applied the last (unanswered) writes.
        let mut out: Vec<Result<i32, BusError>> = vec![Ok(0); 3];
        s.buses_mut()[0]
            .read_positions(&[1, 2, 3], &mut out)
            .unwrap();
        for j in &r.joints {
            assert_eq!(
                set.goal(j.id),
                Some(j.to_ticks(j.rest_rad)),
                "{} at rest",
                j.name
            );
            assert_eq!(set.torque(j.id), Some(false), "{} torque off", j.name);
        }
        // With a zero time constant the servos follow exactly: no tracking error.
        assert!(
            rep.stats
                .tracking
                .iter()
                .all(|t| t.max_rad < 2e-3 && t.samples > 100),
            "{:?}",
            rep.stats.tracking
        );
    }
}

#[test]
fn each_bus_gets_one_sync_write_per_tick_with_its_own_servos() {
    let mut r = robot(4, 0.0);
    r.buses.push(BusSpec {
        name: "b".into(),
        protocol: Protocol::FeetechSts,
        port: "/dev/null".into(),
        baud: 1_000_000,
    });
    r.buses.push(BusSpec {
        name: "empty".into(),
        protocol: Protocol::FeetechSts,
        port: "/dev/null".into(),
        baud: 1_000_000,
    });
    r.joints[2].bus = 1;
    r.joints[3].bus = 1;
    let (clock, time) = FakeClock::new();
    let (a, log_a) = FakeBus::new(&time, &centred(&r), no_hook());
    let (b, log_b) = FakeBus::new(&time, &centred(&r), no_hook());
    let (c, log_c) = FakeBus::new(&time, &[], no_hook());
    let f = frames(4, 1.0);
    let mut s = Scheduler::new(&r, f.clone(), vec![a, b, c], clock, Config::default()).unwrap();
    let rep = s.run();
    assert_eq!(rep.outcome, Outcome::Finished);
    let (ga, gb) = (goals(&log_a.lock().unwrap()), goals(&log_b.lock().unwrap()));
    assert_eq!(ga.len() as u64, rep.stats.ticks);
    assert_eq!(gb.len() as u64, rep.stats.ticks);
    assert_eq!(
        rep.stats.frames_sent,
        2 * rep.stats.ticks,
        "one write per bus with servos per tick"
    );
    assert!(ga
        .iter()
        .all(|(_, g)| g.iter().map(|x| x.0).collect::<Vec<_>>() == vec![1, 2]));
    assert!(gb
        .iter()
        .all(|(_, g)| g.iter().map(|x| x.0).collect::<Vec<_>>() == vec![3, 4]));
    assert!(
        log_c.lock().unwrap().is_empty(),
        "nothing is sent to a bus without servos"
    );
    // Same music time on both buses at every tick.
    assert!(ga.iter().zip(&gb).all(|(x, y)| x.0 == y.0));
}

/// A clock that stands still for its first `stand` waits (an audio device that has not begun to
/// play: its waits return early), then follows the mock time; an e-stop at wait `estop_at`.
struct StillClock {
    inner: FakeClock,
    stand: usize,
    waits: Arc<AtomicU64>,
    estop_at: usize,
    handle: Arc<Mutex<Option<SchedulerHandle>>>,
}

impl MusicClock for StillClock {
    fn start(&mut self, at_s: f64) {
        self.inner.start(at_s)
    }
    fn now(&mut self) -> f64 {
        self.inner.now()
    }
    fn wait_until(&mut self, t_s: f64) {
        let n = self.waits.fetch_add(1, Ordering::SeqCst) as usize + 1;
        if n == self.estop_at {
            self.handle.lock().unwrap().as_ref().unwrap().estop();
        }
        if n > self.stand {
            self.inner.wait_until(t_s);
        }
    }
}

fn still_run(stand: usize, estop_at: usize) -> (Outcome, u64, Vec<Ev>) {
    let r = robot(3, 0.0);
    let (inner, time) = FakeClock::new();
    let (bus, log) = FakeBus::new(&time, &centred(&r), no_hook());
    let waits = Arc::new(AtomicU64::new(0));
    let handle: Arc<Mutex<Option<SchedulerHandle>>> = Arc::default();
    let clock = StillClock {
        inner,
        stand,
        waits: waits.clone(),
        estop_at,
        handle: handle.clone(),
    };
    let mut s = Scheduler::new(&r, frames(3, 2.0), vec![bus], clock, Config::default()).unwrap();
    *handle.lock().unwrap() = Some(s.handle());
    let rep = s.run();
    let log = log.lock().unwrap().clone();
    (rep.outcome, waits.load(Ordering::SeqCst), log)
}

#[test]
fn an_estop_is_seen_within_one_wait_while_the_clock_stands_still() {
    // The clock stands still for 50 waits (half a second of an audio device's 10 ms waits); the
    // e-stop comes at the 20th: the run ends there, with no goal after the first tick's.
    let (outcome, waits, log) = still_run(50, 20);
    assert_eq!(
        outcome,
        Outcome::EStopped {
            action: EStopAction::Hold
        }
    );
    assert_eq!(waits, 20, "waited on after the e-stop");
    let goals = log.iter().filter(|e| matches!(e, Ev::Goals { .. })).count();
    assert_eq!(goals, 1, "only the first tick's goals: {log:?}");
}

#[test]
fn a_clock_that_stands_still_does_not_hang_the_run() {
    // 250 waits without moving: after 100 the tick goes anyway; then the clock moves and the
    // dance finishes.
    let (outcome, _, log) = still_run(250, usize::MAX);
    assert_eq!(outcome, Outcome::Finished);
    assert!(log.iter().filter(|e| matches!(e, Ev::Goals { .. })).count() > 300);
}

#[test]
fn the_frames_exported_are_the_frames_streamed() {
    // One dance, default flags: `danced export` writes it, the scheduler streams the dance that
    // `danced::dance::prepare` makes for the same spec.
    let tmp = tempfile::tempdir().unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let beats = tmp.path().join("song.beats");
    let text: String = (0..8)
        .map(|k| format!("{}\n", 0.5 + 0.5 * k as f64))
        .collect();
    std::fs::write(&beats, text).unwrap();
    let robot_path = format!("{root}/robots/humanoid.toml");
    let library = format!("{root}/config/library");
    let out = tmp.path().join("dance.json");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_danced"))
        .current_dir(root)
        .env("DANCED_CACHE_DIR", tmp.path().join("cache"))
        .args(["export", "--robot", &robot_path, "--beats"])
        .arg(&beats)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let exported: Vec<f64> = v["frames"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|f| {
            f.as_array().unwrap()[1..]
                .iter()
                .map(|x| x.as_f64().unwrap())
        })
        .collect();
    let r = danced::robot::load(&robot_path).unwrap();
    let n = r.joints.len();
    let exported = Frames::from_angles(r.tick_hz, n, exported).unwrap();

    let spec = danced::dance::RawDanceSpec {
        beats: Some(beats.clone()),
        robot: Some(robot_path.clone().into()),
        library: Some(library.into()),
        ..Default::default()
    }
    .validate()
    .unwrap();
    let d = danced::dance::prepare(&spec, None).unwrap();
    let f = d.trajectory.unwrap();
    let rest = at_rest(&r);
    let (rep, log) = run_fake(&r, f, Config::default(), &rest, no_hook());
    assert_eq!(rep.outcome, Outcome::Finished);
    let mut pose = vec![0.0; n];
    let mut dance = 0;
    for (t, g) in goals(&log) {
        let p = t + r.latency_s;
        if (-1e-9..=exported.duration_s() + 1e-9).contains(&p) {
            exported.pose_at(p, &mut pose);
            assert_eq!(
                g,
                ticks_of(&r, &pose),
                "the goal at music {t:.3} s is not the exported frame"
            );
            dance += 1;
        }
    }
    assert_eq!(dance, exported.len(), "every exported frame went out once");
}
