//! From a box of servos to a robot that dances: finding a servo at any id and baud rate and
//! giving it its joint's id, the bus's baud rate and no return delay ([`find_all`], [`plan`],
//! [`apply`]); checking everything a first dance needs ([`doctor`]); and reading the zero offsets
//! of the joints from a held pose ([`calibrate`]), the servos' tracking lag ([`lag`]) and the
//! stance leg's sag of a humanoid ([`sag`]). The procedures talk to the servos only through
//! [`regs::Registers`] and [`regs::Opener`], so they run the same on a serial port and on fake
//! servos; the decisions (what to write, what is wrong, which offset) are pure functions.
//!
//! A write is never left half done: every register written is read back, and when a step fails
//! the steps before it are undone, newest first, so the servo is left as it was found.

pub mod calibrate;
pub mod doctor;
pub mod edit;
pub mod lag;
pub mod regs;
pub mod sag;

use crate::bus::{BusError, PingInfo};
use regs::{Opener, RegisterMap, Registers};
use thiserror::Error;

/// A servo that answered, and at which baud rate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Found {
    pub baud: u32,
    pub id: u8,
    pub model: u16,
}

/// What went wrong setting a servo up.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum SetupError {
    #[error("no servo answered at any of {bauds:?} baud: check the power, the cable and that the servo is on this port")]
    NoServo { bauds: Vec<u32> },
    #[error("{} servos answered ({}): connect only the servo to set up", found.len(), list(found))]
    SeveralServos { found: Vec<Found> },
    #[error("the servo is model {got}, the robot file says {want} ({name}) for joint `{joint}`")]
    WrongModel {
        joint: String,
        name: String,
        want: u16,
        got: u16,
    },
    /// `error` is shown in the message and is not the error's `source()`, so a chain printed
    /// with its causes does not repeat it.
    #[error("{what}: {error}")]
    Bus { what: String, error: BusError },
    #[error("{what}: wrote {want}, the servo reads back {got}")]
    Verify { what: String, want: u32, got: u32 },
    #[error("{what}; the servo was restored to id {id} at {baud} baud")]
    RolledBack { what: String, id: u8, baud: u32 },
    #[error("{what}; restoring the servo failed too ({restore}): it answers at id {id}, {baud} baud, or not at all")]
    RestoreFailed {
        what: String,
        restore: String,
        id: u8,
        baud: u32,
    },
    #[error("baud {baud} is not one of the protocol's rates {bauds:?}")]
    BadBaud { baud: u32, bauds: Vec<u32> },
}

fn list(found: &[Found]) -> String {
    found
        .iter()
        .map(|f| format!("id {} at {} baud", f.id, f.baud))
        .collect::<Vec<_>>()
        .join(", ")
}

fn bus_err(what: impl Into<String>) -> impl FnOnce(BusError) -> SetupError {
    let what = what.into();
    move |error| SetupError::Bus { what, error }
}

/// Every servo that answers a broadcast ping at each of `bauds`, in that order.
pub fn find_all(opener: &mut dyn Opener, bauds: &[u32]) -> Result<Vec<Found>, SetupError> {
    let mut found = Vec::new();
    for &baud in bauds {
        let mut bus = opener
            .open(baud)
            .map_err(bus_err(format!("opening the port at {baud} baud")))?;
        let answered = bus
            .ping_all()
            .map_err(bus_err(format!("pinging at {baud} baud")))?;
        tracing::debug!(baud, n = answered.len(), "searched");
        found.extend(answered.into_iter().map(|p: PingInfo| Found {
            baud,
            id: p.id,
            model: p.model,
        }));
    }
    Ok(found)
}

/// The one servo on the bus: an error when none or more than one answered.
pub fn the_one(found: &[Found], bauds: &[u32]) -> Result<Found, SetupError> {
    match found {
        [] => Err(SetupError::NoServo {
            bauds: bauds.to_vec(),
        }),
        [one] => Ok(*one),
        _ => Err(SetupError::SeveralServos {
            found: found.to_vec(),
        }),
    }
}

/// The settings a joint's servo must have.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Target {
    pub joint: String,
    pub id: u8,
    pub baud: u32,
    /// Return delay register value (2 µs units); 0 for a dance.
    pub return_delay: u8,
    pub model: u16,
    pub model_name: String,
}

/// One register change.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "register")]
pub enum Change {
    ReturnDelay { from: u8, to: u8 },
    Id { from: u8, to: u8 },
    Baud { from: u32, to: u32 },
}

impl std::fmt::Display for Change {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Change::ReturnDelay { from, to } => write!(
                f,
                "return delay {} µs -> {} µs",
                2 * *from as u32,
                2 * *to as u32
            ),
            Change::Id { from, to } => write!(f, "id {from} -> {to}"),
            Change::Baud { from, to } => write!(f, "baud {from} -> {to}"),
        }
    }
}

/// The changes that make `found` (whose return delay register reads `return_delay`) into
/// `target`, in the order they are made: the return delay, then the id, the baud rate last (after
/// it the servo answers only at the new rate). Empty when the servo is already set up.
pub fn plan(found: &Found, return_delay: u8, target: &Target) -> Result<Vec<Change>, SetupError> {
    if found.model != target.model {
        return Err(SetupError::WrongModel {
            joint: target.joint.clone(),
            name: target.model_name.clone(),
            want: target.model,
            got: found.model,
        });
    }
    let mut v = Vec::new();
    if return_delay != target.return_delay {
        v.push(Change::ReturnDelay {
            from: return_delay,
            to: target.return_delay,
        });
    }
    if found.id != target.id {
        v.push(Change::Id {
            from: found.id,
            to: target.id,
        });
    }
    if found.baud != target.baud {
        v.push(Change::Baud {
            from: found.baud,
            to: target.baud,
        });
    }
    Ok(v)
}

/// Where the servo answers now, during [`apply`].
struct Session<'a> {
    opener: &'a mut dyn Opener,
    map: RegisterMap,
    bus: Box<dyn Registers>,
    id: u8,
    baud: u32,
}

impl Session<'_> {
    fn reopen(&mut self, baud: u32) -> Result<(), BusError> {
        // Close the port first: a serial port is opened exclusively.
        self.bus = Box::new(Closed);
        self.bus = self.opener.open(baud)?;
        self.baud = baud;
        Ok(())
    }

    fn read(&mut self, reg: regs::Reg) -> Result<u32, BusError> {
        let b = self.bus.read(self.id, reg)?;
        Ok(self.map.value(&b))
    }

    /// Writes a one-byte register and reads it back.
    fn write_checked(&mut self, what: &str, reg: regs::Reg, value: u8) -> Result<(), SetupError> {
        self.bus
            .write(self.id, reg, &[value])
            .map_err(bus_err(format!("writing the {what}")))?;
        let got = self
            .read(reg)
            .map_err(bus_err(format!("reading the {what} back")))?;
        if got != value as u32 {
            return Err(SetupError::Verify {
                what: format!("the {what}"),
                want: value as u32,
                got,
            });
        }
        Ok(())
    }

    fn unlock(&mut self, on: bool) -> Result<(), SetupError> {
        if let Some(lock) = self.map.lock {
            let what = if on { "EEPROM lock" } else { "EEPROM unlock" };
            self.write_checked(what, lock, on as u8)?;
        }
        Ok(())
    }

    /// Makes one change; on an error the servo is where `self` says (the change not made).
    fn make(&mut self, change: Change) -> Result<(), SetupError> {
        match change {
            Change::ReturnDelay { to, .. } => {
                self.write_checked("return delay", self.map.return_delay, to)
            }
            Change::Id { from, to } => {
                // The status comes from the old id; a servo that answers from the new one makes
                // this a timeout, so the ping at the new id decides.
                let wrote = self.bus.write(from, self.map.id, &[to]);
                match self.bus.ping(to) {
                    Ok(_) => {
                        self.id = to;
                        Ok(())
                    }
                    Err(e) => Err(match wrote {
                        Err(w) => SetupError::Bus {
                            what: format!("writing id {to}"),
                            error: w,
                        },
                        Ok(()) => SetupError::Bus {
                            what: format!("pinging the new id {to}"),
                            error: e,
                        },
                    }),
                }
            }
            Change::Baud { from, to } => {
                let code = self.map.baud_code(to).ok_or_else(|| SetupError::BadBaud {
                    baud: to,
                    bauds: self.map.bauds.to_vec(),
                })?;
                let wrote = self.bus.write(self.id, self.map.baud, &[code]);
                self.reopen(to)
                    .map_err(bus_err(format!("opening the port at {to} baud")))?;
                let at_new = self.bus.ping(self.id);
                if at_new.is_ok() {
                    return Ok(());
                }
                self.reopen(from)
                    .map_err(bus_err(format!("opening the port at {from} baud")))?;
                let what = match (wrote, at_new) {
                    (Err(w), _) => SetupError::Bus {
                        what: format!("writing baud {to}"),
                        error: w,
                    },
                    (Ok(()), Err(e)) => SetupError::Bus {
                        what: format!("pinging at the new baud {to}"),
                        error: e,
                    },
                    (Ok(()), Ok(_)) => unreachable!("handled above"),
                };
                Err(what)
            }
        }
    }

    /// Undoes a change made before.
    fn undo(&mut self, change: Change) -> Result<(), SetupError> {
        let back = match change {
            Change::ReturnDelay { from, to } => Change::ReturnDelay { from: to, to: from },
            Change::Id { from, to } => Change::Id { from: to, to: from },
            Change::Baud { from, to } => Change::Baud { from: to, to: from },
        };
        self.make(back)
    }
}

/// A bus while its port is closed.
struct Closed;

impl Registers for Closed {
    fn ping(&mut self, id: u8) -> Result<PingInfo, BusError> {
        Err(closed(id))
    }
    fn ping_all(&mut self) -> Result<Vec<PingInfo>, BusError> {
        Err(closed(0))
    }
    fn read(&mut self, id: u8, _: regs::Reg) -> Result<Vec<u8>, BusError> {
        Err(closed(id))
    }
    fn write(&mut self, id: u8, _: regs::Reg, _: &[u8]) -> Result<(), BusError> {
        Err(closed(id))
    }
}

fn closed(_id: u8) -> BusError {
    BusError::Port {
        port: "(closed)".into(),
        detail: "the port is closed while it is reopened at another baud".into(),
    }
}

/// What [`apply`] did.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Applied {
    pub changes: Vec<Change>,
    /// The settings read back at the new id and baud rate.
    pub id: u8,
    pub baud: u32,
    pub return_delay: u8,
}

/// Makes `changes` on the servo `found` (torque off first: the EEPROM is locked while torque is
/// on), each one read back or pinged at its new setting, and checks the result at the new id and
/// baud. On any failure the changes already made are undone and the error says so.
pub fn apply(
    opener: &mut dyn Opener,
    map: RegisterMap,
    found: &Found,
    changes: &[Change],
) -> Result<Applied, SetupError> {
    let bus = opener
        .open(found.baud)
        .map_err(bus_err(format!("opening the port at {} baud", found.baud)))?;
    let mut s = Session {
        opener,
        map,
        bus,
        id: found.id,
        baud: found.baud,
    };
    s.write_checked("torque enable", map.torque, 0)?;
    s.unlock(false)?;
    let mut done: Vec<Change> = Vec::new();
    let mut failure = None;
    for &c in changes {
        match s.make(c) {
            Ok(()) => done.push(c),
            Err(e) => {
                failure = Some(format!("{c} failed: {e}"));
                break;
            }
        }
    }
    let check = |s: &mut Session<'_>| -> Result<Applied, SetupError> {
        s.unlock(true)?;
        let id = s.read(map.id).map_err(bus_err("reading the id back"))? as u8;
        let baud_code = s.read(map.baud).map_err(bus_err("reading the baud back"))?;
        let return_delay = s
            .read(map.return_delay)
            .map_err(bus_err("reading the return delay back"))? as u8;
        let baud = map
            .bauds
            .get(baud_code as usize)
            .copied()
            .unwrap_or_default();
        Ok(Applied {
            changes: done.clone(),
            id,
            baud,
            return_delay,
        })
    };
    if failure.is_none() {
        match check(&mut s) {
            Ok(a) if a.id == s.id && a.baud == s.baud => return Ok(a),
            Ok(a) => {
                failure = Some(format!(
                    "the servo reads back id {} at {} baud, expected id {} at {} baud",
                    a.id, a.baud, s.id, s.baud
                ))
            }
            Err(e) => failure = Some(e.to_string()),
        }
    }
    let what = failure.unwrap_or_default();
    for &c in done.iter().rev() {
        if let Err(e) = s.undo(c) {
            return Err(SetupError::RestoreFailed {
                what,
                restore: format!("undoing {c}: {e}"),
                id: s.id,
                baud: s.baud,
            });
        }
    }
    let _ = s.unlock(true);
    Err(SetupError::RolledBack {
        what,
        id: s.id,
        baud: s.baud,
    })
}

#[cfg(test)]
mod tests;
