//! Everything a first dance needs, checked: the port, the USB adapter's latency timer, each
//! joint's servo (present, the right model, baud, return delay, operating mode, its own position
//! limits against the robot file's, voltage, temperature, hardware error status), the bus's cycle
//! time with those return delays, the sound output and the cache. Each [`Finding`] is `ok`, `warn`
//! or `fail` with what to do about it. The checks are pure functions of what was read
//! ([`ServoReport`], file metadata); [`inspect`] does the reading.

use super::regs::{RegisterMap, Registers};
use super::Found;
use crate::bus::wire::{cycle_time, HEADROOM};
use crate::bus::BusError;
use crate::protocol::{dynamixel, feetech};
use crate::robot::{Joint, Protocol, Robot};
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

/// How a check came out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    Ok,
    Warn,
    Fail,
}

/// One check's outcome. `joint` and `id` are set on every finding about one servo.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Finding {
    pub check: String,
    pub joint: Option<String>,
    pub id: Option<u8>,
    pub status: Status,
    pub detail: String,
    /// What to do (`None` when nothing needs doing).
    pub fix: Option<String>,
}

impl Finding {
    fn new(check: &str, status: Status, detail: impl Into<String>, fix: Option<String>) -> Self {
        Finding {
            check: check.into(),
            joint: None,
            id: None,
            status,
            detail: detail.into(),
            fix,
        }
    }

    fn of(mut self, joint: &Joint) -> Self {
        self.joint = Some(joint.name.clone());
        self.id = Some(joint.id);
        self
    }
}

/// The registers of one servo that the checks read.
#[derive(Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct ServoReport {
    pub model: u16,
    pub return_delay: u8,
    pub operating_mode: u8,
    pub min_limit: i32,
    pub max_limit: i32,
    /// 0.1 V units.
    pub voltage: u32,
    pub min_voltage: u32,
    pub max_voltage: u32,
    pub temperature: u32,
    pub temperature_limit: u32,
    pub hardware_error: u8,
}

/// Reads what the checks need from servo `id` (its model from a ping).
pub fn inspect(
    bus: &mut dyn Registers,
    map: &RegisterMap,
    id: u8,
) -> Result<ServoReport, BusError> {
    let model = bus.ping(id)?.model;
    let mut one = |r| -> Result<u32, BusError> { Ok(map.value(&bus.read(id, r)?)) };
    let return_delay = one(map.return_delay)? as u8;
    let operating_mode = one(map.operating_mode)? as u8;
    let voltage = one(map.voltage)?;
    let min_voltage = one(map.min_voltage)?;
    let max_voltage = one(map.max_voltage)?;
    let temperature = one(map.temperature)?;
    let temperature_limit = one(map.temperature_limit)?;
    let hardware_error = one(map.hardware_error)? as u8;
    let min_limit = map.ticks(&bus.read(id, map.min_limit)?);
    let max_limit = map.ticks(&bus.read(id, map.max_limit)?);
    Ok(ServoReport {
        model,
        return_delay,
        operating_mode,
        min_limit,
        max_limit,
        voltage,
        min_voltage,
        max_voltage,
        temperature,
        temperature_limit,
        hardware_error,
    })
}

/// The ticks a joint reaches over its range, without clamping to the servo's tick range.
pub fn joint_ticks(joint: &Joint) -> (i64, i64) {
    let per_rad = joint.model.ticks_per_rev as f64 / TAU;
    let at = |rad: f64| {
        (joint.model.center_ticks as f64
            + joint.zero_offset_ticks as f64
            + joint.direction as f64 * rad * per_rad)
            .round() as i64
    };
    let (a, b) = (at(joint.min_rad), at(joint.max_rad));
    (a.min(b), a.max(b))
}

fn volts(dv: u32) -> String {
    format!("{:.1} V", dv as f64 / 10.0)
}

/// The command that sets a joint's servo up.
fn setup_fix(robot_path: &str, port: &str, joint: &Joint) -> String {
    format!(
        "danced setup --robot {robot_path} --port {port} --joint {} (with that servo alone on the bus)",
        joint.name
    )
}

/// The findings for one joint's servo: `report` as read at the bus's baud, `None` when it did not
/// answer (then `elsewhere` is where a servo with its id answered, if anywhere). The fixes name
/// `robot_path` and `port`, the robot file and the port the checks ran with.
pub fn servo_findings(
    robot: &Robot,
    joint: &Joint,
    report: Option<&ServoReport>,
    elsewhere: Option<&Found>,
    robot_path: &str,
    port: &str,
) -> Vec<Finding> {
    let bus = &robot.buses[joint.bus];
    let map = RegisterMap::of(bus.protocol);
    let setup = setup_fix(robot_path, port, joint);
    let mut v = Vec::new();
    let Some(r) = report else {
        let (detail, fix) = match elsewhere {
            Some(f) => (
                format!(
                    "id {} does not answer at the bus's {} baud, but a servo with that id answers at {} baud",
                    joint.id, bus.baud, f.baud
                ),
                setup,
            ),
            None => (
                format!(
                    "id {} does not answer at {} baud (nor at any other rate)",
                    joint.id, bus.baud
                ),
                format!("check its power and cable; a new servo answers as id 1: {setup}"),
            ),
        };
        v.push(Finding::new("present", Status::Fail, detail, Some(fix)).of(joint));
        return v;
    };
    v.push(
        Finding::new(
            "present",
            Status::Ok,
            format!("answers at {} baud", bus.baud),
            None,
        )
        .of(joint),
    );
    if r.model != joint.model.model_number {
        v.push(
            Finding::new(
                "model",
                Status::Fail,
                format!(
                    "another model: {} where the robot file says {} ({})",
                    r.model, joint.model.name, joint.model.model_number
                ),
                Some("fit the servo the robot file names, or change the joint's `model`".into()),
            )
            .of(joint),
        );
        // The other checks read addresses of the expected model: meaningless here.
        return v;
    }
    v.push(
        Finding::new(
            "model",
            Status::Ok,
            format!("{} ({})", joint.model.name, r.model),
            None,
        )
        .of(joint),
    );
    v.push(if r.return_delay == 0 {
        Finding::new("return_delay", Status::Ok, "0 µs", None).of(joint)
    } else {
        Finding::new(
            "return_delay",
            Status::Warn,
            format!(
                "{} µs: every reply from this servo waits that long",
                2 * r.return_delay as u32
            ),
            Some(setup.clone()),
        )
        .of(joint)
    });
    let mode_ok = r.operating_mode == map.position_mode;
    let extended = bus.protocol == Protocol::Dynamixel2 && r.operating_mode == 4;
    v.push(if mode_ok {
        Finding::new("operating_mode", Status::Ok, "position control", None).of(joint)
    } else {
        Finding::new(
            "operating_mode",
            if extended { Status::Warn } else { Status::Fail },
            format!(
                "operating mode {} (position control is {}){}",
                r.operating_mode,
                map.position_mode,
                if extended {
                    ": extended position, the servo's own position limits do not apply"
                } else {
                    ": goal positions are not followed"
                }
            ),
            Some(format!(
                "with torque off, write {} to register {} (operating mode)",
                map.position_mode, map.operating_mode.address
            )),
        )
        .of(joint)
    });
    let (lo, hi) = joint_ticks(joint);
    let inside = r.min_limit as i64 <= lo && hi <= r.max_limit as i64;
    v.push(if inside || extended {
        Finding::new(
            "position_limits",
            Status::Ok,
            format!(
                "the servo's limits {}..{} cover the joint's {lo}..{hi} ticks",
                r.min_limit, r.max_limit
            ),
            None,
        )
        .of(joint)
    } else {
        Finding::new(
            "position_limits",
            Status::Fail,
            format!(
                "the servo's own limits {}..{} ticks stop the joint short of the robot file's range {lo}..{hi} ticks",
                r.min_limit, r.max_limit
            ),
            Some(format!(
                "widen the servo's limits (registers {} and {}) to cover {lo}..{hi}, or narrow min_rad/max_rad in the robot file",
                map.min_limit.address, map.max_limit.address
            )),
        )
        .of(joint)
    });
    let (vmin, vmax) = (r.min_voltage, r.max_voltage);
    v.push(if vmax > 0 && (r.voltage < vmin || r.voltage > vmax) {
        Finding::new(
            "voltage",
            Status::Fail,
            format!(
                "{} is outside the servo's {}..{}",
                volts(r.voltage),
                volts(vmin),
                volts(vmax)
            ),
            Some(
                "check the power supply and its cable (the servo shuts down outside its range)"
                    .into(),
            ),
        )
        .of(joint)
    } else if vmax > 0 && (r.voltage as f64) < vmin as f64 * 1.05 {
        Finding::new(
            "voltage",
            Status::Warn,
            format!(
                "{} is close to the servo's minimum {}",
                volts(r.voltage),
                volts(vmin)
            ),
            Some(
                "charge the battery or use a stronger supply: under load it will dip below".into(),
            ),
        )
        .of(joint)
    } else {
        Finding::new("voltage", Status::Ok, volts(r.voltage), None).of(joint)
    });
    let t = r.temperature;
    let tl = r.temperature_limit;
    v.push(if tl > 0 && t >= tl {
        Finding::new(
            "temperature",
            Status::Fail,
            format!("{t} °C, at the servo's limit {tl} °C"),
            Some("let it cool down and lighten its load".into()),
        )
        .of(joint)
    } else if tl > 0 && t + 10 >= tl {
        Finding::new(
            "temperature",
            Status::Warn,
            format!("{t} °C, within 10 °C of the servo's limit {tl} °C"),
            Some("let it cool before dancing".into()),
        )
        .of(joint)
    } else {
        Finding::new("temperature", Status::Ok, format!("{t} °C"), None).of(joint)
    });
    v.push(if r.hardware_error != 0 {
        let what = match bus.protocol {
            Protocol::Dynamixel2 => dynamixel::xm430::hardware::describe(r.hardware_error),
            _ => feetech::error::describe(r.hardware_error),
        };
        Finding::new(
            "hardware_error",
            Status::Fail,
            format!("hardware error: {what}"),
            Some("remove the cause (load, heat, supply), then power-cycle the servo".into()),
        )
        .of(joint)
    } else {
        Finding::new("hardware_error", Status::Ok, "none", None).of(joint)
    });
    v
}

/// Whether a bus's control cycle, with the servos' return delays, fits in a tick.
pub fn bus_timing(robot: &Robot, bus: usize, return_delays_us: &[u32]) -> Finding {
    let spec = &robot.buses[bus];
    let n = robot.joints.iter().filter(|j| j.bus == bus).count();
    let wire = cycle_time(spec.protocol, spec.baud, n).as_secs_f64();
    let delays: f64 = return_delays_us.iter().map(|&u| u as f64 * 1e-6).sum();
    let budget = HEADROOM / robot.tick_hz;
    let total = wire + delays;
    let detail = format!(
        "bus `{}`: {n} servos at {} baud, a cycle takes {:.2} ms on the wire plus {:.2} ms of return delays, {:.0}% of a {:.0} Hz tick",
        spec.name,
        spec.baud,
        wire * 1e3,
        delays * 1e3,
        total * robot.tick_hz * 100.0,
        robot.tick_hz
    );
    if total > budget {
        Finding::new(
            "bus_cycle",
            Status::Fail,
            detail,
            Some("set every servo's return delay to 0 (danced setup), raise the baud or lower tick_hz".into()),
        )
    } else {
        Finding::new("bus_cycle", Status::Ok, detail, None)
    }
}

/// The port: it exists, and this user may read and write it.
pub fn port_finding(port: &Path) -> Finding {
    let meta = match std::fs::metadata(port) {
        Ok(m) => m,
        Err(e) => {
            return Finding::new(
                "port",
                Status::Fail,
                format!("{}: {e}", port.display()),
                Some("plug in the adapter and find it with `ls /dev/ttyUSB* /dev/ttyACM* /dev/serial/by-id/`; pass --port or set the bus's `port` in the robot file".into()),
            )
        }
    };
    let c = std::ffi::CString::new(port.as_os_str().as_encoded_bytes()).unwrap_or_default();
    // SAFETY: a NUL-terminated path.
    let rw = unsafe { libc::access(c.as_ptr(), libc::R_OK | libc::W_OK) } == 0;
    if rw {
        return Finding::new(
            "port",
            Status::Ok,
            format!("{} is readable and writable", port.display()),
            None,
        );
    }
    use std::os::unix::fs::MetadataExt;
    let group = group_name(meta.gid()).unwrap_or_else(|| format!("gid {}", meta.gid()));
    Finding::new(
        "port",
        Status::Fail,
        format!(
            "{} belongs to group `{group}` and this user may not write it",
            port.display()
        ),
        Some(format!(
            "sudo usermod -aG {group} $USER, then log out and back in"
        )),
    )
}

fn group_name(gid: u32) -> Option<String> {
    // SAFETY: getgrgid returns a pointer to static storage or null; we copy the name at once.
    unsafe {
        let g = libc::getgrgid(gid);
        if g.is_null() || (*g).gr_name.is_null() {
            return None;
        }
        Some(
            std::ffi::CStr::from_ptr((*g).gr_name)
                .to_string_lossy()
                .into_owned(),
        )
    }
}

/// The udev rule that sets every USB serial adapter's latency timer to 1 ms when it is plugged in
/// (shipped as `config/99-danced-serial.rules`).
pub const LATENCY_RULE: &str =
    r#"ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", ATTR{latency_timer}="1""#;

/// The sysfs file of the latency timer of the adapter behind `port` (following symlinks such as
/// `/dev/serial/by-id/...`), under `sysfs` (normally `/sys`).
pub fn latency_timer_path(port: &Path, sysfs: &Path) -> PathBuf {
    let real = std::fs::canonicalize(port).unwrap_or_else(|_| port.to_path_buf());
    let name = real
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    sysfs
        .join("bus/usb-serial/devices")
        .join(name)
        .join("latency_timer")
}

/// The adapter's latency timer: 1 ms is right; more holds every reply that long.
pub fn latency_finding(port: &Path, sysfs: &Path) -> Finding {
    let path = latency_timer_path(port, sysfs);
    let Ok(text) = std::fs::read_to_string(&path) else {
        return Finding::new(
            "latency_timer",
            Status::Ok,
            format!(
                "{} is not a USB serial adapter with a latency timer ({} absent)",
                port.display(),
                path.display()
            ),
            None,
        );
    };
    match text.trim().parse::<u32>() {
        Ok(1) | Ok(0) => Finding::new(
            "latency_timer",
            Status::Ok,
            format!("{} ms ({})", text.trim(), path.display()),
            None,
        ),
        Ok(ms) => Finding::new(
            "latency_timer",
            Status::Warn,
            format!(
                "{ms} ms ({}): the adapter holds every reply up to {ms} ms, so reads arrive a tick or two late",
                path.display()
            ),
            Some(format!(
                "echo 1 | sudo tee {}; to keep it: sudo cp config/99-danced-serial.rules /etc/udev/rules.d/ && sudo udevadm control --reload && sudo udevadm trigger (the rule: {LATENCY_RULE})",
                path.display()
            )),
        ),
        Err(_) => Finding::new(
            "latency_timer",
            Status::Warn,
            format!("{} reads `{}`", path.display(), text.trim()),
            None,
        ),
    }
}

/// The cache directory: where it is and whether it can be written.
pub fn cache_finding(dir: Option<&Path>) -> Finding {
    let Some(dir) = dir else {
        return Finding::new(
            "cache",
            Status::Warn,
            "no cache directory ($DANCED_CACHE_DIR, $XDG_CACHE_HOME and $HOME unset): every start plans the dance anew",
            Some("set DANCED_CACHE_DIR".into()),
        );
    };
    let probe = dir.join(format!(".doctor-{}", std::process::id()));
    let ok = std::fs::create_dir_all(dir).is_ok() && std::fs::write(&probe, b"").is_ok();
    let _ = std::fs::remove_file(&probe);
    if !ok {
        return Finding::new(
            "cache",
            Status::Warn,
            format!(
                "{} cannot be written: every start plans the dance anew",
                dir.display()
            ),
            Some(format!(
                "make {} writable, or set DANCED_CACHE_DIR",
                dir.display()
            )),
        );
    }
    let (files, bytes) = dir_size(dir);
    Finding::new(
        "cache",
        Status::Ok,
        format!(
            "{} ({files} files, {:.1} MB)",
            dir.display(),
            bytes as f64 / 1e6
        ),
        None,
    )
}

fn dir_size(dir: &Path) -> (u64, u64) {
    let mut n = (0, 0);
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            match e.metadata() {
                Ok(m) if m.is_dir() => {
                    let (a, b) = dir_size(&e.path());
                    n.0 += a;
                    n.1 += b;
                }
                Ok(m) => {
                    n.0 += 1;
                    n.1 += m.len();
                }
                Err(_) => {}
            }
        }
    }
    n
}

/// Exit status 1 when any finding failed.
pub fn failed(findings: &[Finding]) -> bool {
    findings.iter().any(|f| f.status == Status::Fail)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> Robot {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        crate::robot::load(root.join("robots/humanoid.toml")).unwrap()
    }

    fn good() -> ServoReport {
        ServoReport {
            model: 1020,
            return_delay: 0,
            operating_mode: 3,
            min_limit: 0,
            max_limit: 4095,
            voltage: 120,
            min_voltage: 95,
            max_voltage: 160,
            temperature: 35,
            temperature_limit: 80,
            hardware_error: 0,
        }
    }

    fn bad_checks(f: &[Finding]) -> Vec<&str> {
        f.iter()
            .filter(|f| f.status != Status::Ok)
            .map(|f| f.check.as_str())
            .collect()
    }

    #[test]
    fn a_good_servo_is_all_ok_and_every_finding_names_it() {
        let r = robot();
        let f = servo_findings(
            &r,
            &r.joints[3],
            Some(&good()),
            None,
            "robots/humanoid.toml",
            "/dev/ttyUSB0",
        );
        assert!(bad_checks(&f).is_empty(), "{f:?}");
        assert!(f.iter().all(|f| f.id == Some(r.joints[3].id)
            && f.joint.as_deref() == Some(r.joints[3].name.as_str())));
        assert_eq!(f.len(), 8);
    }

    #[test]
    fn each_fault_is_named_with_a_fix() {
        let r = robot();
        let j = &r.joints[0];
        let cases: Vec<(ServoReport, &str, Status)> = vec![
            (
                ServoReport {
                    return_delay: 250,
                    ..good()
                },
                "return_delay",
                Status::Warn,
            ),
            (
                ServoReport {
                    model: 1060,
                    ..good()
                },
                "model",
                Status::Fail,
            ),
            (
                ServoReport {
                    operating_mode: 16,
                    ..good()
                },
                "operating_mode",
                Status::Fail,
            ),
            (
                ServoReport {
                    min_limit: 1500,
                    ..good()
                },
                "position_limits",
                Status::Fail,
            ),
            (
                ServoReport {
                    voltage: 90,
                    ..good()
                },
                "voltage",
                Status::Fail,
            ),
            (
                ServoReport {
                    voltage: 97,
                    ..good()
                },
                "voltage",
                Status::Warn,
            ),
            (
                ServoReport {
                    temperature: 80,
                    ..good()
                },
                "temperature",
                Status::Fail,
            ),
            (
                ServoReport {
                    hardware_error: 0x20,
                    ..good()
                },
                "hardware_error",
                Status::Fail,
            ),
        ];
        for (rep, check, status) in cases {
            let f = servo_findings(&r, j, Some(&rep), None, "R", "P");
            let bad: Vec<&Finding> = f.iter().filter(|f| f.status != Status::Ok).collect();
            assert_eq!(bad.len(), 1, "{check}: {f:?}");
            assert_eq!((bad[0].check.as_str(), bad[0].status), (check, status));
            assert!(bad[0].fix.is_some(), "{check} has no fix");
        }
        let missing = servo_findings(&r, j, None, None, "R", "/dev/ttyACM3");
        assert_eq!((missing.len(), missing[0].status), (1, Status::Fail));
        let fix = missing[0].fix.as_ref().unwrap();
        assert!(
            fix.contains("danced setup --robot R --port /dev/ttyACM3 "),
            "{fix}"
        );
    }

    #[test]
    fn return_delays_that_overflow_the_tick_fail_the_bus() {
        let r = robot();
        assert_eq!(bus_timing(&r, 0, &[0; 20]).status, Status::Ok);
        assert_eq!(bus_timing(&r, 0, &[500; 20]).status, Status::Fail);
    }

    #[test]
    fn the_latency_timer_is_read_from_sysfs() {
        let dir = tempfile::tempdir().unwrap();
        let dev = dir.path().join("dev");
        std::fs::create_dir_all(&dev).unwrap();
        let port = dev.join("ttyUSB0");
        std::fs::write(&port, b"").unwrap();
        let sys = dir.path().join("sys");
        let t = sys.join("bus/usb-serial/devices/ttyUSB0");
        std::fs::create_dir_all(&t).unwrap();
        std::fs::write(t.join("latency_timer"), "16\n").unwrap();
        let f = latency_finding(&port, &sys);
        assert_eq!(f.status, Status::Warn);
        assert!(f.fix.unwrap().contains("echo 1 | sudo tee"));
        std::fs::write(t.join("latency_timer"), "1\n").unwrap();
        assert_eq!(latency_finding(&port, &sys).status, Status::Ok);
        assert_eq!(
            latency_finding(&dev.join("ttyACM0"), &sys).status,
            Status::Ok
        );
        assert_eq!(port_finding(&dev.join("nope")).status, Status::Fail);
    }
}
