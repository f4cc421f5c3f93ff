//! The FMI 3.0 C API as an importer calls it (the functions fmpy binds for an FMI 3.0
//! co-simulation FMU), in the same binary as the FMI 2.0 one: instantiation from a resources
//! path with the instantiation token, communication steps against the simulation run
//! directly (bit for bit, and against the FMI 2.0 API), `fmi3DoStep`'s flags, the
//! independent variable, Boolean and Float64 inputs, parameters, FMU state, and the
//! refusals.

use std::ffi::{c_uint, c_void, CString};

use drivelab_fmu::api3::*;
use drivelab_fmu::component::{Component, ERROR, OK};
use drivelab_fmu::instance::Instance;
use drivelab_sim::{RunConfig, Simulation};

mod common;
use common::*;

fn instantiate(f: &Fmu, token: &CString, event_mode: bool) -> *mut c_void {
    unsafe {
        fmi3InstantiateCoSimulation(
            c"bus".as_ptr(),
            token.as_ptr(),
            f.path.as_ptr(),
            false,
            false,
            event_mode,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            None,
            None,
        )
    }
}

fn instance(c: *mut c_void) -> &'static Instance {
    unsafe { &(*(c as *const Component)).instance }
}

fn get(c: *mut c_void, r: c_uint) -> f64 {
    let mut x = f64::NAN;
    assert_eq!(unsafe { fmi3GetFloat64(c, &r, 1, &mut x, 1) }, OK);
    x
}

fn init(c: *mut c_void) {
    unsafe {
        assert_eq!(
            fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0),
            OK
        );
        assert_eq!(fmi3ExitInitializationMode(c), OK);
    }
}

/// One communication step; returns (terminateSimulation, lastSuccessfulTime).
fn step(c: *mut c_void, t: f64, dt: f64) -> (bool, f64) {
    let (mut event, mut stop, mut early, mut last) = (true, true, true, f64::NAN);
    assert_eq!(
        unsafe { fmi3DoStep(c, t, dt, true, &mut event, &mut stop, &mut early, &mut last) },
        OK
    );
    assert!(!event && !early, "no events, never early");
    (stop, last)
}

#[test]
fn communication_steps_reproduce_the_simulation_and_the_fmi2_api() {
    let f = setup();
    let c = instantiate(&f, &f.guid, false);
    assert!(!c.is_null());
    init(c);
    let speed = vr(instance(c), "Vehicle_Speed_kmh");
    let time = time_reference(instance(c));
    // The same FMU through its FMI 2.0 functions, beside it.
    let c2 = unsafe {
        drivelab_fmu::api::fmi2Instantiate(
            c"bus2".as_ptr(),
            1,
            f.guid.as_ptr(),
            f.url.as_ptr(),
            std::ptr::null(),
            0,
            0,
        )
    };
    unsafe {
        assert_eq!(
            drivelab_fmu::api::fmi2SetupExperiment(c2, 0, 0.0, 0.0, 0, 0.0),
            OK
        );
        assert_eq!(drivelab_fmu::api::fmi2EnterInitializationMode(c2), OK);
        assert_eq!(drivelab_fmu::api::fmi2ExitInitializationMode(c2), OK);
    }
    let params = drivelab_io::vehicle_file::parse_vehicle(&f.vehicle, "v").unwrap();
    let cycle = drivelab_io::cycle_csv::parse_cycle(CYCLE, "c", "c").unwrap();
    let mut sim = Simulation::new(&params, cycle, &RunConfig::default()).unwrap();
    let sid = sim.vehicle.registry.lookup("Vehicle_Speed_kmh").unwrap();
    let mut t = 0.0;
    let mut moved = false;
    // 0.1 s steps, then 0.25 s from 30 s: to 67.5 s, short of the cycle's 70 s end.
    for k in 0..375 {
        let dt = if k < 300 { 0.1 } else { 0.25 };
        let (stop, last) = step(c, t, dt);
        assert_eq!(unsafe { drivelab_fmu::api::fmi2DoStep(c2, t, dt, 1) }, OK);
        t += dt;
        sim.advance((dt / 1e-3).round() as u64);
        assert!(!stop, "the cycle goes on at {t} s");
        assert!(
            (last - t).abs() < 1e-9,
            "last successful time {last} at {t}"
        );
        assert!((get(c, time) - t).abs() < 1e-9, "time reads the model time");
        let (a, b) = (get(c, speed), sim.vehicle.bus.get(sid));
        assert_eq!(a, b, "t = {t}");
        let mut v2 = f64::NAN;
        unsafe { drivelab_fmu::api::fmi2GetReal(c2, &speed, 1, &mut v2) };
        assert_eq!(a, v2, "FMI 3.0 and FMI 2.0 agree at t = {t}");
        moved |= a > 20.0;
    }
    assert!(moved, "the bus drove the cycle");
    let (stop, _) = step(c, t, 70.0 - t);
    assert!(stop, "the end of the cycle asks the importer to stop");
    unsafe {
        assert_eq!(fmi3Terminate(c), OK);
        fmi3FreeInstance(c);
        drivelab_fmu::api::fmi2FreeInstance(c2);
    }
}

#[test]
fn boolean_and_float_inputs_parameters_and_states() {
    let f = setup();
    let c = instantiate(&f, &f.guid, false);
    let inst = instance(c);
    let (val, on, gear, mass, fuel) = (
        vr(inst, "override.GearboxCmd_Gear_1"),
        vr(inst, "override.GearboxCmd_Gear_1.on"),
        vr(inst, "GearboxCmd_Gear_1"),
        vr(inst, "chassis.mass_kg"),
        vr(inst, "Engine_FuelMass_kg"),
    );
    unsafe {
        assert_eq!(
            fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0),
            OK
        );
        assert_eq!(fmi3SetFloat64(c, &mass, 1, &25_000.0, 1), OK);
        let mut b = true;
        assert_eq!(fmi3GetBoolean(c, &on, 1, &mut b, 1), OK);
        assert!(!b, "override off at the start");
        assert_eq!(fmi3ExitInitializationMode(c), OK);
        assert_eq!(
            fmi3SetFloat64(c, &mass, 1, &1000.0, 1),
            ERROR,
            "fixed after initialisation"
        );
    }
    let mut t = 0.0;
    let steps = |n: usize, t: &mut f64| {
        for _ in 0..n {
            step(c, *t, 0.1);
            *t += 0.1;
        }
    };
    steps(60, &mut t);
    assert_eq!(get(c, gear), 1.0, "launching in 1st from the bus's own TCU");
    let mut saved: *mut c_void = std::ptr::null_mut();
    unsafe {
        assert_eq!(fmi3GetFMUState(c, &mut saved), OK);
        assert_eq!(fmi3SetFloat64(c, &val, 1, &4.0, 1), OK);
        // A host's `true` byte that is not 1 is still true.
        assert_eq!(fmi3SetBoolean(c, &on, 1, &2u8, 1), OK);
    }
    steps(5, &mut t);
    assert_eq!(get(c, gear), 4.0, "held by the input");
    unsafe { assert_eq!(fmi3SetBoolean(c, &on, 1, &0u8, 1), OK) };
    steps(30, &mut t);
    assert!(get(c, gear) < 4.0, "the TCU writes it again");
    let later = get(c, fuel);
    unsafe {
        assert_eq!(fmi3SetFMUState(c, saved), OK);
        assert_eq!(fmi3FreeFMUState(c, &mut saved), OK);
    }
    assert!(saved.is_null());
    assert!(get(c, fuel) < later, "back at 6 s");
    // The mass parameter: the heavier bus burns more over 60 s than the file's.
    let fuel_at_60 = |c: *mut c_void| {
        for k in 60..600 {
            step(c, k as f64 * 0.1, 0.1);
        }
        get(c, fuel)
    };
    unsafe { assert_eq!(fmi3SetBoolean(c, &on, 1, &0u8, 1), OK) };
    let heavy = fuel_at_60(c);
    let d = instantiate(&f, &f.guid, false);
    init(d);
    step(d, 0.0, 6.0);
    let base = fuel_at_60(d);
    assert!(
        heavy > base * 1.05,
        "heavier bus, more fuel: {heavy} vs {base}"
    );
    unsafe {
        fmi3FreeInstance(c);
        fmi3FreeInstance(d);
    }
}

#[test]
fn misuse_is_refused_never_a_crash() {
    let f = setup();
    let wrong = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    assert!(instantiate(&f, &wrong, false).is_null(), "wrong token");
    assert!(instantiate(&f, &f.guid, true).is_null(), "event mode");
    let no_path = unsafe {
        fmi3InstantiateCoSimulation(
            c"bus".as_ptr(),
            f.guid.as_ptr(),
            std::ptr::null(),
            false,
            false,
            false,
            false,
            std::ptr::null(),
            0,
            std::ptr::null_mut(),
            None,
            None,
        )
    };
    assert!(no_path.is_null(), "no resource path");
    let me = unsafe {
        fmi3InstantiateModelExchange(
            c"bus".as_ptr(),
            f.guid.as_ptr(),
            f.path.as_ptr(),
            false,
            false,
            std::ptr::null_mut(),
            None,
        )
    };
    assert!(me.is_null(), "model exchange");
    let c = instantiate(&f, &f.guid, false);
    let inst = instance(c);
    let out = vr(inst, "Vehicle_Speed_kmh");
    let time = time_reference(inst);
    let n = inst.vars.len() as c_uint + 1;
    let mut x = [0.0f64; 2];
    unsafe {
        assert_eq!(fmi3SetFloat64(c, &out, 1, &1.0, 1), ERROR, "an output");
        assert_eq!(fmi3SetFloat64(c, &time, 1, &1.0, 1), ERROR, "the time");
        assert_eq!(
            fmi3SetFloat64(c, &n, 1, &1.0, 1),
            ERROR,
            "no such reference"
        );
        assert_eq!(
            fmi3GetFloat64(c, &out, 1, x.as_mut_ptr(), 2),
            ERROR,
            "two values for one scalar"
        );
        let mut f32v = 0.0f32;
        assert_eq!(
            fmi3GetFloat32(c, &out, 1, &mut f32v, 1),
            ERROR,
            "no Float32"
        );
        assert_eq!(
            fmi3GetFloat32(c, std::ptr::null(), 0, &mut f32v, 0),
            OK,
            "an empty request"
        );
        assert_eq!(fmi3EnterEventMode(c), ERROR);
        assert_eq!(fmi3SetTime(c, 1.0), ERROR, "a model-exchange call");
        assert_eq!(
            fmi3EnterInitializationMode(c, false, 0.0, 5.0, false, 0.0),
            ERROR,
            "the cycle starts at 0 s"
        );
        let (mut a, mut b, mut e, mut l) = (false, false, false, 0.0);
        assert_eq!(
            fmi3DoStep(c, 0.0, 0.1, true, &mut a, &mut b, &mut e, &mut l),
            ERROR,
            "before initialisation"
        );
        init(c);
        assert_eq!(
            fmi3DoStep(c, 3.0, 0.1, true, &mut a, &mut b, &mut e, &mut l),
            ERROR,
            "off the model time"
        );
        assert_eq!(fmi3Reset(c), OK);
        init(c);
        step(c, 0.0, 0.1);
        fmi3FreeInstance(c);
        fmi3FreeInstance(c); // a second free does nothing
        assert_eq!(
            fmi3DoStep(c, 0.1, 0.1, true, &mut a, &mut b, &mut e, &mut l),
            ERROR,
            "a freed instance"
        );
        assert_eq!(fmi3GetFloat64(c, &out, 1, x.as_mut_ptr(), 1), ERROR);
    }
}
