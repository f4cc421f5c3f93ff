//! The FMI 2.0 co-simulation C API over [`crate::instance::Instance`].
//!
//! Every function checks its pointers, catches panics (none should happen; one that did would
//! be reported as `fmi2Fatal`, never unwind into the importer) and reports errors through the
//! importer's logger with the instance name and the reason. Supported beyond the minimum:
//! variable communication steps, `fmi2Get/SetFMUstate` (a copy of the simulation), `fmi2Reset`.
//! Not supported (and declared so in the model description): asynchronous steps, state
//! serialisation, directional derivatives, input/output derivatives.

#![allow(clippy::missing_safety_doc)]

use std::ffi::{c_char, c_int, c_uint, c_void};

use crate::component::{self, get_each, set_each, with, Fmi2Logger, Logger};
pub use crate::component::{Component, Status, DISCARD, ERROR, FATAL, OK, WARNING};

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct CallbackFunctions {
    pub logger: Option<Fmi2Logger>,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    pub component_environment: *mut c_void,
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

fn resources_dir(location: &str) -> Result<std::path::PathBuf, String> {
    let url =
        url::Url::parse(location).map_err(|e| format!("resource location \"{location}\": {e}"))?;
    url.to_file_path()
        .map_err(|()| format!("resource location \"{location}\": expected a file:// URI"))
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    resource_location: *const c_char,
    functions: *const CallbackFunctions,
    _visible: c_int,
    logging_on: c_int,
) -> *mut c_void {
    let logger = if functions.is_null() {
        Logger::None
    } else {
        // SAFETY: a valid fmi2CallbackFunctions from the importer.
        let f = unsafe { &*functions };
        f.logger
            .map_or(Logger::None, |l| Logger::Fmi2(l, f.component_environment))
    };
    unsafe {
        component::instantiate(instance_name, logger, logging_on != 0, || {
            if fmu_type != 1 {
                return Err(format!(
                    "fmuType {fmu_type}: this FMU is for co-simulation (fmi2CoSimulation = 1) only"
                ));
            }
            let dir = resources_dir(&component::text(resource_location))?;
            component::from_resources(&dir, &component::text(guid))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: *mut c_void) {
    unsafe { component::free(c) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: *mut c_void,
    logging_on: c_int,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    unsafe {
        with(c, |comp| {
            comp.logging_on = logging_on != 0;
            Ok(OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: *mut c_void,
    _tolerance_defined: c_int,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: c_int,
    _stop_time: f64,
) -> Status {
    unsafe { with(c, |comp| comp.instance.setup(start_time).map(|()| OK)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> Status {
    unsafe { with(c, |comp| comp.instance.enter_initialization().map(|()| OK)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> Status {
    unsafe { with(c, |comp| comp.instance.exit_initialization().map(|()| OK)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: *mut c_void) -> Status {
    unsafe {
        with(c, |comp| {
            comp.instance.terminate();
            Ok(OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: *mut c_void) -> Status {
    unsafe { with(c, |comp| comp.instance.reset().map(|()| OK)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut f64,
) -> Status {
    unsafe { get_each(c, vr, n, value, |i, r| i.get_real(r)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut c_int,
) -> Status {
    unsafe {
        get_each(c, vr, n, value, |i, r| {
            let x = i.get_integer(r)?;
            c_int::try_from(x)
                .map_err(|_| format!("value reference {r}: {x} does not fit fmi2Integer"))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *mut c_int,
) -> Status {
    unsafe { get_each(c, vr, n, value, |i, r| i.get_boolean(r).map(c_int::from)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    _value: *mut *const c_char,
) -> Status {
    let _ = vr;
    unsafe { component::no_strings(c, n) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const f64,
) -> Status {
    unsafe { set_each(c, vr, n, value, |i, r, x| i.set_real(r, x)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const c_int,
) -> Status {
    unsafe { set_each(c, vr, n, value, |i, r, x| i.set_integer(r, i64::from(x))) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    value: *const c_int,
) -> Status {
    unsafe { set_each(c, vr, n, value, |i, r, x| i.set_boolean(r, x != 0)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: *mut c_void,
    _vr: *const c_uint,
    n: usize,
    _value: *const *const c_char,
) -> Status {
    unsafe { component::no_strings(c, n) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: *mut c_void,
    current: f64,
    step: f64,
    _no_set_prior_state: c_int,
) -> Status {
    unsafe { with(c, |comp| comp.instance.do_step(current, step).map(|()| OK)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: *mut c_void) -> Status {
    unsafe {
        with(c, |_| {
            Err("steps are synchronous; there is nothing to cancel".into())
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: *mut c_void, state: *mut *mut c_void) -> Status {
    unsafe { component::get_state(c, state) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: *mut c_void, state: *mut c_void) -> Status {
    unsafe { component::set_state(c, state) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: *mut c_void, state: *mut *mut c_void) -> Status {
    unsafe { component::free_state(c, state) }
}

crate::unsupported! {
    fmi2SerializedFMUstateSize(_s: *mut c_void, _size: *mut usize) "state serialisation is not supported (canSerializeFMUstate = false)";
    fmi2SerializeFMUstate(_s: *mut c_void, _b: *mut c_char, _n: usize) "state serialisation is not supported (canSerializeFMUstate = false)";
    fmi2DeSerializeFMUstate(_b: *const c_char, _n: usize, _s: *mut *mut c_void) "state serialisation is not supported (canSerializeFMUstate = false)";
    fmi2GetDirectionalDerivative(_u: *const c_uint, _nu: usize, _k: *const c_uint, _nk: usize, _dv: *const f64, _df: *mut f64) "directional derivatives are not provided";
    fmi2SetRealInputDerivatives(_vr: *const c_uint, _n: usize, _o: *const c_int, _v: *const f64) "input derivatives are not used (canInterpolateInputs = false)";
    fmi2GetRealOutputDerivatives(_vr: *const c_uint, _n: usize, _o: *const c_int, _v: *mut f64) "output derivatives are not provided (maxOutputDerivativeOrder = 0)";
    fmi2GetStatus(_k: c_int, _v: *mut c_int) "steps are synchronous; no pending status";
    fmi2GetIntegerStatus(_k: c_int, _v: *mut c_int) "steps are synchronous; no pending status";
    fmi2GetStringStatus(_k: c_int, _v: *mut *const c_char) "steps are synchronous; no pending status";
}

/// `fmi2LastSuccessfulTime` (2) is the model time; other kinds are not provided.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(c: *mut c_void, kind: c_int, value: *mut f64) -> Status {
    unsafe {
        with(c, |comp| {
            if kind != 2 || value.is_null() {
                return Ok(DISCARD);
            }
            *value = comp.instance.simulation().time();
            Ok(OK)
        })
    }
}

/// `fmi2Terminated` (3): whether the cycle has been driven to its end.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: *mut c_void,
    kind: c_int,
    value: *mut c_int,
) -> Status {
    unsafe {
        with(c, |comp| {
            if kind != 3 || value.is_null() {
                return Ok(DISCARD);
            }
            *value = c_int::from(comp.instance.simulation().finished());
            Ok(OK)
        })
    }
}
