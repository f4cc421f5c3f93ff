//! The FMU's C API as an importer calls it (the same functions fmpy binds): instantiation
//! from a resources folder, the GUID check, parameters, override inputs, sub-stepped
//! communication steps against the simulation run directly, FMU state save/restore, and the
//! refusals (wrong GUID or type, outputs set, unknown references, a parameter the vehicle
//! refuses, a communication point off the model time).

use std::ffi::{c_uint, c_void, CString};

use drivelab_fmu::api::*;
use drivelab_fmu::instance::Instance;
use drivelab_sim::{RunConfig, Simulation};

mod common;
use common::*;

fn instantiate(f: &Fmu, guid: &CString, kind: i32) -> *mut c_void {
    let name = c"bus";
    unsafe {
        fmi2Instantiate(
            name.as_ptr(),
            kind,
            guid.as_ptr(),
            f.url.as_ptr(),
            std::ptr::null(),
            0,
            0,
        )
    }
}

fn component(c: *mut c_void) -> &'static Component {
    unsafe { &*(c as *const Component) }
}

fn get(c: *mut c_void, r: c_uint) -> f64 {
    let mut x = f64::NAN;
    assert_eq!(unsafe { fmi2GetReal(c, &r, 1, &mut x) }, OK);
    x
}

fn init(c: *mut c_void) {
    unsafe {
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(fmi2EnterInitializationMode(c), OK);
        assert_eq!(fmi2ExitInitializationMode(c), OK);
    }
}

#[test]
fn communication_steps_reproduce_the_simulation_bit_for_bit() {
    let f = setup();
    let c = instantiate(&f, &f.guid, 1);
    assert!(!c.is_null());
    init(c);
    let speed = vr(&component(c).instance, "Vehicle_Speed_kmh");
    let params = drivelab_io::vehicle_file::parse_vehicle(&f.vehicle, "v").unwrap();
    let cycle = drivelab_io::cycle_csv::parse_cycle(CYCLE, "c", "c").unwrap();
    let mut sim = Simulation::new(&params, cycle, &RunConfig::default()).unwrap();
    let sid = sim.vehicle.registry.lookup("Vehicle_Speed_kmh").unwrap();
    let mut t = 0.0;
    let mut moved = false;
    // Communication steps of 0.1 s and, from 30 s, 0.25 s: 100 and 250 model steps each.
    for k in 0..400 {
        let dt = if k < 300 { 0.1 } else { 0.25 };
        assert_eq!(unsafe { fmi2DoStep(c, t, dt, 1) }, OK);
        t += dt;
        sim.advance((dt / 1e-3).round() as u64);
        let (a, b) = (get(c, speed), sim.vehicle.bus.get(sid));
        assert_eq!(a, b, "t = {t}");
        moved |= a > 20.0;
    }
    assert!(moved, "the bus drove the cycle");
    unsafe {
        assert_eq!(fmi2Terminate(c), OK);
        fmi2FreeInstance(c);
    }
}

#[test]
fn overrides_hold_a_command_and_hand_it_back() {
    let f = setup();
    let c = instantiate(&f, &f.guid, 1);
    init(c);
    let inst = &component(c).instance;
    let (val, on, gear) = (
        vr(inst, "override.GearboxCmd_Gear_1"),
        vr(inst, "override.GearboxCmd_Gear_1.on"),
        vr(inst, "GearboxCmd_Gear_1"),
    );
    let mut t = 0.0;
    let step = |c, n: usize, t: &mut f64| {
        for _ in 0..n {
            assert_eq!(unsafe { fmi2DoStep(c, *t, 0.1, 1) }, OK);
            *t += 0.1;
        }
    };
    step(c, 60, &mut t); // launching: 1st gear from the bus's own TCU
    assert_eq!(get(c, gear), 1.0);
    unsafe {
        assert_eq!(fmi2SetReal(c, &val, 1, &4.0), OK);
        assert_eq!(fmi2SetBoolean(c, &on, 1, &1), OK);
    }
    step(c, 5, &mut t);
    assert_eq!(get(c, gear), 4.0, "held by the input");
    unsafe { assert_eq!(fmi2SetBoolean(c, &on, 1, &0), OK) };
    step(c, 30, &mut t);
    assert!(get(c, gear) < 4.0, "the TCU writes it again");
    unsafe { fmi2FreeInstance(c) };
}

#[test]
fn parameters_change_the_vehicle_and_bad_ones_are_refused() {
    let f = setup();
    let fuel_after = |mass: Option<f64>| {
        let c = instantiate(&f, &f.guid, 1);
        let inst = &component(c).instance;
        let (m, fuel) = (vr(inst, "chassis.mass_kg"), vr(inst, "Engine_FuelMass_kg"));
        unsafe {
            assert_eq!(fmi2EnterInitializationMode(c), OK);
            if let Some(x) = mass {
                assert_eq!(fmi2SetReal(c, &m, 1, &x), OK);
            }
            assert_eq!(fmi2ExitInitializationMode(c), OK);
            assert_eq!(fmi2DoStep(c, 0.0, 60.0, 1), OK);
            // Fixed after initialisation.
            assert_eq!(fmi2SetReal(c, &m, 1, &1000.0), ERROR);
        }
        let kg = get(c, fuel);
        unsafe { fmi2FreeInstance(c) };
        kg
    };
    let (base, heavy) = (fuel_after(None), fuel_after(Some(25_000.0)));
    assert!(
        heavy > base * 1.05,
        "heavier bus, more fuel: {heavy} vs {base}"
    );
    // A mass the vehicle refuses: initialisation fails and says why.
    let mut inst = Instance::new(&f.vehicle, CYCLE).unwrap();
    inst.enter_initialization().unwrap();
    let m = vr(&inst, "chassis.mass_kg");
    inst.set_real(m, -5.0).unwrap();
    let e = inst.exit_initialization().unwrap_err();
    assert!(e.contains("chassis.mass_kg = -5"), "{e}");
}

#[test]
fn states_are_saved_and_restored() {
    let f = setup();
    let c = instantiate(&f, &f.guid, 1);
    init(c);
    let speed = vr(&component(c).instance, "Vehicle_Speed_kmh");
    unsafe {
        assert_eq!(fmi2DoStep(c, 0.0, 10.0, 1), OK);
        let mut s: *mut c_void = std::ptr::null_mut();
        assert_eq!(fmi2GetFMUstate(c, &mut s), OK);
        assert_eq!(fmi2DoStep(c, 10.0, 10.0, 1), OK);
        let first = get(c, speed);
        assert_eq!(fmi2SetFMUstate(c, s), OK);
        assert_eq!(fmi2DoStep(c, 10.0, 10.0, 1), OK);
        assert_eq!(get(c, speed), first);
        assert_eq!(fmi2FreeFMUstate(c, &mut s), OK);
        assert!(s.is_null());
        fmi2FreeInstance(c);
    }
}

#[test]
fn misuse_is_refused_never_a_crash() {
    let f = setup();
    let wrong = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    assert!(instantiate(&f, &wrong, 1).is_null(), "wrong GUID");
    assert!(instantiate(&f, &f.guid, 0).is_null(), "model exchange");
    let c = instantiate(&f, &f.guid, 1);
    let inst = &component(c).instance;
    let out = vr(inst, "Vehicle_Speed_kmh");
    let step = vr(inst, "fmu.step_s");
    let n = inst.vars.len() as c_uint;
    unsafe {
        assert_eq!(fmi2SetReal(c, &out, 1, &1.0), ERROR, "an output");
        assert_eq!(fmi2SetReal(c, &n, 1, &1.0), ERROR, "no such reference");
        assert_eq!(fmi2SetReal(c, &step, 1, &f64::NAN), ERROR);
        assert_eq!(fmi2SetReal(c, &step, 1, &2.0), ERROR, "step above 0.1 s");
        assert_eq!(fmi2SetBoolean(c, &out, 1, &1), ERROR, "not a Boolean");
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 5.0, 0, 0.0), ERROR);
        assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), ERROR, "before initialisation");
        init(c);
        assert_eq!(fmi2DoStep(c, 3.0, 0.1, 1), ERROR, "off the model time");
        assert_eq!(fmi2GetReal(std::ptr::null_mut(), &out, 1, &mut 0.0), ERROR);
        assert_eq!(fmi2Reset(c), OK);
        init(c);
        assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), OK, "after a reset");
        fmi2FreeInstance(c);
    }
}

/// A host that frees an instance twice, or calls it after freeing it, once crashed itself
/// (SIGSEGV on a dangling pointer): every call checks its handle, so these get `fmi2Error`
/// and the host goes on; a live instance beside them is untouched.
#[test]
fn a_freed_instance_is_refused_not_a_crash() {
    let f = setup();
    let c = instantiate(&f, &f.guid, 1);
    let other = instantiate(&f, &f.guid, 1);
    assert!(!c.is_null() && !other.is_null());
    unsafe {
        for x in [c, other] {
            assert_eq!(fmi2SetupExperiment(x, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!(fmi2EnterInitializationMode(x), OK);
            assert_eq!(fmi2ExitInitializationMode(x), OK);
        }
        fmi2FreeInstance(c);
        fmi2FreeInstance(c); // the second free does nothing
        assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), ERROR);
        assert_eq!(fmi2Terminate(c), ERROR);
        let mut v = 0.0;
        assert_eq!(fmi2GetReal(c, &0, 1, &mut v), ERROR);
        assert_eq!(
            fmi2DoStep(other, 0.0, 0.1, 1),
            OK,
            "the other instance runs on"
        );
        // A NaN communication point, and a step past the cycle's end (70 s; it once ran on
        // for ever, growing), are refused.
        assert_eq!(fmi2DoStep(other, f64::NAN, 0.1, 1), ERROR);
        assert_eq!(fmi2DoStep(other, 0.1, 1e9, 1), ERROR);
        assert_eq!(fmi2DoStep(other, 0.1, 69.9, 1), OK, "to the end exactly");
        fmi2FreeInstance(other);
        let nan_start = instantiate(&f, &f.guid, 1);
        assert_eq!(
            fmi2SetupExperiment(nan_start, 0, 0.0, f64::NAN, 0, 0.0),
            ERROR
        );
        fmi2FreeInstance(nan_start);
        // A handle that never was an instance.
        let mut junk = [0u8; 64];
        assert_eq!(
            fmi2DoStep(junk.as_mut_ptr() as *mut c_void, 0.0, 0.1, 1),
            ERROR
        );
    }
}
