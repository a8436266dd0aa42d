use super::regs::{FakeOpener, Opener, Reg, RegisterMap, Registers};
use super::*;
use crate::bus::fake::{FakeServoSet, ServoConfig};
use crate::robot::Protocol;

fn target(protocol: Protocol, id: u8, baud: u32) -> Target {
    let model = match protocol {
        Protocol::Dynamixel2 => 1020,
        _ => 777,
    };
    Target {
        joint: "r_el".into(),
        id,
        baud,
        return_delay: 0,
        model,
        model_name: "m".into(),
    }
}

/// Finds the one servo, plans and applies the changes; returns what was found.
fn set_up(opener: &mut dyn Opener, map: RegisterMap, t: &Target) -> Result<Applied, SetupError> {
    let bauds = map.search_order(t.baud);
    let found = find_all(opener, &bauds)?;
    let one = the_one(&found, &bauds)?;
    let mut bus = opener.open(one.baud).unwrap();
    let rd = map.value(&bus.read(one.id, map.return_delay).unwrap()) as u8;
    drop(bus);
    let changes = plan(&one, rd, t)?;
    apply(opener, map, &one, &changes)
}

#[test]
fn a_factory_fresh_servo_becomes_the_joint_on_both_protocols() {
    for protocol in [Protocol::Dynamixel2, Protocol::FeetechSts] {
        let set = FakeServoSet::with_servos(protocol, [ServoConfig::factory(protocol)]);
        let map = RegisterMap::of(protocol);
        let mut opener = FakeOpener::new(set.clone());
        let applied = set_up(&mut opener, map, &target(protocol, 4, 1_000_000)).unwrap();
        assert_eq!(
            (applied.id, applied.baud, applied.return_delay),
            (4, 1_000_000, 0)
        );
        assert_eq!(applied.changes.len(), 3, "{:?}", applied.changes);
        // It keeps them across a power cycle (Feetech: the EEPROM was unlocked to write them).
        set.power_cycle();
        assert_eq!(set.ids(), vec![4], "{protocol:?}");
        assert_eq!(set.baud(4), Some(1_000_000));
        assert_eq!(set.register(4, map.return_delay.address as usize), Some(0));
        let mut bus = opener.open(1_000_000).unwrap();
        assert_eq!(bus.ping(4).unwrap().model, target(protocol, 4, 0).model);
        // A second run finds nothing to change.
        drop(bus);
        let again = set_up(&mut opener, map, &target(protocol, 4, 1_000_000)).unwrap();
        assert!(again.changes.is_empty());
    }
}

#[test]
fn torque_on_does_not_stop_it_the_eeprom_is_unlocked_first() {
    let p = Protocol::Dynamixel2;
    let set = FakeServoSet::with_servos(p, [ServoConfig::factory(p)]);
    set.set_register(1, 64, &[1]);
    let mut opener = FakeOpener::new(set.clone());
    let a = set_up(&mut opener, RegisterMap::of(p), &target(p, 9, 57_600)).unwrap();
    assert_eq!((a.id, a.baud), (9, 57_600));
    assert_eq!(set.torque(9), Some(false));
}

#[test]
fn refuses_when_more_than_one_servo_answers_and_writes_nothing() {
    let p = Protocol::Dynamixel2;
    let mut other = ServoConfig::standard(p, 7);
    other.baud = 57_600;
    let set = FakeServoSet::with_servos(p, [ServoConfig::factory(p), other]);
    let before: Vec<_> = [1u8, 7]
        .iter()
        .map(|&id| set.registers(id, 0, 64).unwrap())
        .collect();
    let mut opener = FakeOpener::new(set.clone());
    let e = set_up(&mut opener, RegisterMap::of(p), &target(p, 4, 1_000_000)).unwrap_err();
    assert!(
        matches!(e, SetupError::SeveralServos { ref found } if found.len() == 2),
        "{e}"
    );
    assert!(e.to_string().contains("connect only the servo"), "{e}");
    for (k, &id) in [1u8, 7].iter().enumerate() {
        assert_eq!(set.registers(id, 0, 64).unwrap(), before[k]);
    }
    // Servos at different rates are found too.
    let mut b = ServoConfig::standard(p, 7);
    b.baud = 115_200;
    let set = FakeServoSet::with_servos(p, [ServoConfig::factory(p), b]);
    let mut opener = FakeOpener::new(set);
    let e = set_up(&mut opener, RegisterMap::of(p), &target(p, 4, 1_000_000)).unwrap_err();
    assert!(matches!(e, SetupError::SeveralServos { .. }), "{e}");
}

#[test]
fn another_model_is_refused_before_anything_is_written() {
    let p = Protocol::Dynamixel2;
    let mut c = ServoConfig::factory(p);
    c.model = 1060;
    let set = FakeServoSet::with_servos(p, [c]);
    let mut opener = FakeOpener::new(set.clone());
    let e = set_up(&mut opener, RegisterMap::of(p), &target(p, 4, 1_000_000)).unwrap_err();
    assert!(matches!(e, SetupError::WrongModel { got: 1060, .. }), "{e}");
    assert_eq!(set.ids(), vec![1]);
}

#[test]
fn no_servo_is_an_error_naming_the_rates_tried() {
    let set = FakeServoSet::with_servos(Protocol::FeetechSts, []);
    let mut opener = FakeOpener::new(set);
    let e = set_up(
        &mut opener,
        RegisterMap::of(Protocol::FeetechSts),
        &target(Protocol::FeetechSts, 4, 1_000_000),
    )
    .unwrap_err();
    assert!(e.to_string().contains("57600"), "{e}");
}

/// Passes everything through but refuses writes to one register.
struct Refusing {
    inner: Box<dyn Registers>,
    address: u16,
}

impl Registers for Refusing {
    fn ping(&mut self, id: u8) -> Result<crate::bus::PingInfo, BusError> {
        self.inner.ping(id)
    }
    fn ping_all(&mut self) -> Result<Vec<crate::bus::PingInfo>, BusError> {
        self.inner.ping_all()
    }
    fn read(&mut self, id: u8, reg: Reg) -> Result<Vec<u8>, BusError> {
        self.inner.read(id, reg)
    }
    fn write(&mut self, id: u8, reg: Reg, data: &[u8]) -> Result<(), BusError> {
        if reg.address == self.address {
            return Err(BusError::Rejected {
                id,
                detail: "refused by the test".into(),
            });
        }
        self.inner.write(id, reg, data)
    }
}

struct RefusingOpener {
    inner: FakeOpener,
    address: u16,
}

impl Opener for RefusingOpener {
    fn open(&mut self, baud: u32) -> Result<Box<dyn Registers>, BusError> {
        Ok(Box::new(Refusing {
            inner: self.inner.open(baud)?,
            address: self.address,
        }))
    }
}

#[test]
fn a_failed_write_leaves_the_servo_as_it_was() {
    for protocol in [Protocol::Dynamixel2, Protocol::FeetechSts] {
        let map = RegisterMap::of(protocol);
        let set = FakeServoSet::with_servos(protocol, [ServoConfig::factory(protocol)]);
        let before = set.registers(1, 0, map.torque.address as usize).unwrap();
        let mut opener = RefusingOpener {
            inner: FakeOpener::new(set.clone()),
            address: map.baud.address,
        };
        let e = set_up(&mut opener, map, &target(protocol, 4, 1_000_000)).unwrap_err();
        assert!(
            matches!(
                e,
                SetupError::RolledBack {
                    id: 1,
                    baud: 57_600,
                    ..
                }
            ),
            "{protocol:?}: {e}"
        );
        set.power_cycle();
        assert_eq!(set.ids(), vec![1]);
        assert_eq!(
            set.registers(1, 0, map.torque.address as usize).unwrap(),
            before,
            "{protocol:?}: the EEPROM changed"
        );
    }
}
