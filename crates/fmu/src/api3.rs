//! The FMI 3.0 co-simulation C API over [`crate::instance::Instance`], beside the FMI 2.0 one
//! in the same binary (the functions' names differ, so one `drivelab_fmu.so` serves both).
//!
//! * **Types.** Outputs, inputs and real parameters are `Float64`; integer parameters are
//!   `Int64`; the override switches and flags are `Boolean` (C `bool`). The independent
//!   variable `time` has the value reference after the last variable; reading it gives the
//!   model time. Every other FMI 3.0 type has no variables: an empty request succeeds, any
//!   other is an error naming the type.
//! * **Life cycle.** `fmi3InstantiateCoSimulation` (resource path: the FMU's `resources/`
//!   folder, instantiation token: the export's GUID) → `fmi3EnterInitializationMode` (the
//!   start time must be 0 s, the start of the cycle) → `fmi3ExitInitializationMode` →
//!   `fmi3DoStep`s → `fmi3Terminate`. `fmi3Reset` and FMU state get/set/free are supported.
//! * **`fmi3DoStep`** never returns early and needs no event handling; it reports the model
//!   time as the last successful time and asks the importer to stop once the cycle has been
//!   driven to its end.
//! * **Not supported** (declared so in the model description, each call an error naming the
//!   reason): model exchange and scheduled execution, event mode, clocks, configuration
//!   mode, state serialisation, derivatives, intermediate updates.
//!
//! Every function checks its handle (see [`crate::component`]), catches panics and reports
//! errors through the importer's `logMessage` callback.

#![allow(clippy::missing_safety_doc)]

use std::ffi::{c_char, c_uint, c_void};

use crate::component::{self, get_each, set_each, with, Fmi3Logger, Logger, Status, OK};
use crate::instance::Instance;

#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    c: *mut c_void,
    logging_on: bool,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    unsafe {
        with(c, |comp| {
            comp.logging_on = logging_on;
            Ok(OK)
        })
    }
}

fn logger(log: Option<Fmi3Logger>, env: *mut c_void) -> Logger {
    log.map_or(Logger::None, |l| Logger::Fmi3(l, env))
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    instantiation_token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required_intermediate: *const c_uint,
    n_required_intermediate: usize,
    env: *mut c_void,
    log: Option<Fmi3Logger>,
    _intermediate_update: Option<unsafe extern "C" fn()>,
) -> *mut c_void {
    unsafe {
        component::instantiate(instance_name, logger(log, env), logging_on, || {
            if event_mode_used {
                return Err(
                    "eventModeUsed: this FMU has no event mode (hasEventMode = false)".into(),
                );
            }
            if n_required_intermediate > 0 {
                return Err(format!(
                    "{n_required_intermediate} required intermediate variable(s): this FMU \
                 provides no intermediate updates (providesIntermediateUpdate = false)"
                ));
            }
            if resource_path.is_null() {
                return Err(
                    "no resource path: this FMU reads its vehicle and cycle from its \
                        resources/ folder"
                        .into(),
                );
            }
            let dir = std::path::PathBuf::from(component::text(resource_path));
            component::from_resources(&dir, &component::text(instantiation_token))
        })
    }
}

/// Model exchange and scheduled execution are not offered: null, with the reason logged.
unsafe fn refused(
    name: *const c_char,
    log: Option<Fmi3Logger>,
    env: *mut c_void,
    what: &str,
) -> *mut c_void {
    unsafe {
        component::instantiate(name, logger(log, env), false, || {
            Err(format!("{what}: this FMU is for co-simulation only"))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    env: *mut c_void,
    log: Option<Fmi3Logger>,
) -> *mut c_void {
    unsafe { refused(instance_name, log, env, "model exchange") }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    instance_name: *const c_char,
    _instantiation_token: *const c_char,
    _resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    env: *mut c_void,
    log: Option<Fmi3Logger>,
    _clock_update: Option<unsafe extern "C" fn()>,
    _lock_preemption: Option<unsafe extern "C" fn()>,
    _unlock_preemption: Option<unsafe extern "C" fn()>,
) -> *mut c_void {
    unsafe { refused(instance_name, log, env, "scheduled execution") }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(c: *mut c_void) {
    unsafe { component::free(c) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    c: *mut c_void,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> Status {
    unsafe {
        with(c, |comp| {
            comp.instance.setup(start_time)?;
            comp.instance.enter_initialization().map(|()| OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(c: *mut c_void) -> Status {
    unsafe { with(c, |comp| comp.instance.exit_initialization().map(|()| OK)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(c: *mut c_void) -> Status {
    unsafe {
        with(c, |comp| {
            comp.instance.terminate();
            Ok(OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(c: *mut c_void) -> Status {
    unsafe { with(c, |comp| comp.instance.reset().map(|()| OK)) }
}

/// FMI 3.0 passes the values' count beside the references' (arrays would make them differ;
/// this FMU has only scalars).
fn scalars(n_vr: usize, n_values: usize) -> Result<(), String> {
    if n_vr == n_values {
        Ok(())
    } else {
        Err(format!(
            "{n_vr} value reference(s) but {n_values} value(s): this FMU has only scalar variables"
        ))
    }
}

/// The value reference of the independent variable `time`.
pub fn time_reference(inst: &Instance) -> c_uint {
    inst.vars.len() as c_uint
}

/// A getter of FMI 3.0: the values' count checked against the references', then each read.
unsafe fn get3<T: Copy>(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    out: *mut T,
    n_values: usize,
    get: impl Fn(&Instance, c_uint) -> Result<T, String>,
) -> Status {
    match scalars(n, n_values) {
        Ok(()) => unsafe { get_each(c, vr, n, out, get) },
        Err(e) => unsafe { with(c, |_| Err(e)) },
    }
}

/// A setter of FMI 3.0: the values' count checked against the references', then each set.
unsafe fn set3<T: Copy>(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    vals: *const T,
    n_values: usize,
    set: impl Fn(&mut Instance, c_uint, T) -> Result<(), String>,
) -> Status {
    match scalars(n, n_values) {
        Ok(()) => unsafe { set_each(c, vr, n, vals, set) },
        Err(e) => unsafe { with(c, |_| Err(e)) },
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    values: *mut f64,
    n_values: usize,
) -> Status {
    unsafe {
        get3(c, vr, n, values, n_values, |i, r| {
            if r == time_reference(i) {
                Ok(i.simulation().time())
            } else {
                i.get_real(r)
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetInt64(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    values: *mut i64,
    n_values: usize,
) -> Status {
    unsafe { get3(c, vr, n, values, n_values, |i, r| i.get_integer(r)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    values: *mut bool,
    n_values: usize,
) -> Status {
    unsafe { get3(c, vr, n, values, n_values, |i, r| i.get_boolean(r)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    values: *const f64,
    n_values: usize,
) -> Status {
    unsafe {
        set3(c, vr, n, values, n_values, |i, r, x| {
            if r == time_reference(i) {
                return Err("time is the independent variable; it cannot be set".into());
            }
            i.set_real(r, x)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetInt64(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    values: *const i64,
    n_values: usize,
) -> Status {
    unsafe { set3(c, vr, n, values, n_values, |i, r, x| i.set_integer(r, x)) }
}

/// `fmi3Boolean` is C `bool`; read as a byte so that a host's non-0/1 byte is "true", not
/// undefined behaviour.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetBoolean(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    values: *const u8,
    n_values: usize,
) -> Status {
    unsafe {
        set3(c, vr, n, values, n_values, |i, r, x| {
            i.set_boolean(r, x != 0)
        })
    }
}

/// Getters and setters of the types this FMU has no variables of: an empty request
/// succeeds, any other is an error naming the type.
macro_rules! absent_type {
    ($($name:ident ( $ptr:ty ) $ty:literal;)*) => {$(
        #[no_mangle]
        pub unsafe extern "C" fn $name(
            c: *mut c_void,
            _vr: *const c_uint,
            n: usize,
            _values: $ptr,
            _n_values: usize,
        ) -> Status {
            unsafe {
                with(c, |_| match n {
                    0 => Ok(OK),
                    _ => Err(format!(concat!(stringify!($name), ": {} value(s) asked for; this FMU has no ", $ty, " variables"), n)),
                })
            }
        }
    )*};
}

absent_type! {
    fmi3GetFloat32(*mut f32) "Float32";
    fmi3GetInt8(*mut i8) "Int8";
    fmi3GetUInt8(*mut u8) "UInt8";
    fmi3GetInt16(*mut i16) "Int16";
    fmi3GetUInt16(*mut u16) "UInt16";
    fmi3GetInt32(*mut i32) "Int32";
    fmi3GetUInt32(*mut u32) "UInt32";
    fmi3GetUInt64(*mut u64) "UInt64";
    fmi3GetString(*mut *const c_char) "String";
    fmi3SetFloat32(*const f32) "Float32";
    fmi3SetInt8(*const i8) "Int8";
    fmi3SetUInt8(*const u8) "UInt8";
    fmi3SetInt16(*const i16) "Int16";
    fmi3SetUInt16(*const u16) "UInt16";
    fmi3SetInt32(*const i32) "Int32";
    fmi3SetUInt32(*const u32) "UInt32";
    fmi3SetUInt64(*const u64) "UInt64";
    fmi3SetString(*const *const c_char) "String";
}

#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    c: *mut c_void,
    current: f64,
    step: f64,
    _no_set_prior_state: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    unsafe {
        with(c, |comp| {
            comp.instance.do_step(current, step)?;
            let sim = comp.instance.simulation();
            for (p, v) in [
                (event_handling_needed, false),
                (early_return, false),
                (terminate_simulation, sim.finished()),
            ] {
                if !p.is_null() {
                    *p = v;
                }
            }
            if !last_successful_time.is_null() {
                *last_successful_time = sim.time();
            }
            Ok(OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(c: *mut c_void, state: *mut *mut c_void) -> Status {
    unsafe { component::get_state(c, state) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetFMUState(c: *mut c_void, state: *mut c_void) -> Status {
    unsafe { component::set_state(c, state) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(c: *mut c_void, state: *mut *mut c_void) -> Status {
    unsafe { component::free_state(c, state) }
}

crate::unsupported! {
    fmi3EnterEventMode() "this FMU has no event mode (hasEventMode = false)";
    fmi3EnterStepMode() "this FMU has no event mode (hasEventMode = false)";
    fmi3EnterConfigurationMode() "this FMU has no structural parameters";
    fmi3ExitConfigurationMode() "this FMU has no structural parameters";
    fmi3GetBinary(_vr: *const c_uint, _n: usize, _s: *mut usize, _v: *mut *const u8, _nv: usize) "this FMU has no Binary variables";
    fmi3SetBinary(_vr: *const c_uint, _n: usize, _s: *const usize, _v: *const *const u8, _nv: usize) "this FMU has no Binary variables";
    fmi3GetClock(_vr: *const c_uint, _n: usize, _v: *mut bool) "this FMU has no clocks";
    fmi3SetClock(_vr: *const c_uint, _n: usize, _v: *const bool) "this FMU has no clocks";
    fmi3GetNumberOfVariableDependencies(_vr: c_uint, _n: *mut usize) "dependencies are not declared (every output may depend on every input)";
    fmi3GetVariableDependencies(_d: c_uint, _e: *mut usize, _i: *mut c_uint, _ei: *mut usize, _k: *mut i32, _n: usize) "dependencies are not declared (every output may depend on every input)";
    fmi3SerializedFMUStateSize(_s: *mut c_void, _size: *mut usize) "state serialisation is not supported (canSerializeFMUState = false)";
    fmi3SerializeFMUState(_s: *mut c_void, _b: *mut u8, _n: usize) "state serialisation is not supported (canSerializeFMUState = false)";
    fmi3DeserializeFMUState(_b: *const u8, _n: usize, _s: *mut *mut c_void) "state serialisation is not supported (canSerializeFMUState = false)";
    fmi3GetDirectionalDerivative(_u: *const c_uint, _nu: usize, _k: *const c_uint, _nk: usize, _s: *const f64, _ns: usize, _v: *mut f64, _nv: usize) "directional derivatives are not provided";
    fmi3GetAdjointDerivative(_u: *const c_uint, _nu: usize, _k: *const c_uint, _nk: usize, _s: *const f64, _ns: usize, _v: *mut f64, _nv: usize) "adjoint derivatives are not provided";
    fmi3GetOutputDerivatives(_vr: *const c_uint, _n: usize, _o: *const i32, _v: *mut f64, _nv: usize) "output derivatives are not provided (maxOutputDerivativeOrder = 0)";
    fmi3GetIntervalDecimal(_vr: *const c_uint, _n: usize, _i: *mut f64, _q: *mut i32) "this FMU has no clocks";
    fmi3GetIntervalFraction(_vr: *const c_uint, _n: usize, _cnt: *mut u64, _r: *mut u64, _q: *mut i32) "this FMU has no clocks";
    fmi3GetShiftDecimal(_vr: *const c_uint, _n: usize, _s: *mut f64) "this FMU has no clocks";
    fmi3GetShiftFraction(_vr: *const c_uint, _n: usize, _cnt: *mut u64, _r: *mut u64) "this FMU has no clocks";
    fmi3SetIntervalDecimal(_vr: *const c_uint, _n: usize, _i: *const f64) "this FMU has no clocks";
    fmi3SetIntervalFraction(_vr: *const c_uint, _n: usize, _cnt: *const u64, _r: *const u64) "this FMU has no clocks";
    fmi3SetShiftDecimal(_vr: *const c_uint, _n: usize, _s: *const f64) "this FMU has no clocks";
    fmi3SetShiftFraction(_vr: *const c_uint, _n: usize, _cnt: *const u64, _r: *const u64) "this FMU has no clocks";
    fmi3EvaluateDiscreteStates() "this FMU has no clocks";
    fmi3UpdateDiscreteStates(_a: *mut bool, _b: *mut bool, _cc: *mut bool, _d: *mut bool, _e: *mut bool, _t: *mut f64) "this FMU has no event mode (hasEventMode = false)";
    fmi3EnterContinuousTimeMode() "a model-exchange function; this FMU is for co-simulation only";
    fmi3CompletedIntegratorStep(_n: bool, _e: *mut bool, _t: *mut bool) "a model-exchange function; this FMU is for co-simulation only";
    fmi3SetTime(_t: f64) "a model-exchange function; this FMU is for co-simulation only";
    fmi3SetContinuousStates(_x: *const f64, _n: usize) "a model-exchange function; this FMU is for co-simulation only";
    fmi3GetContinuousStateDerivatives(_x: *mut f64, _n: usize) "a model-exchange function; this FMU is for co-simulation only";
    fmi3GetEventIndicators(_x: *mut f64, _n: usize) "a model-exchange function; this FMU is for co-simulation only";
    fmi3GetContinuousStates(_x: *mut f64, _n: usize) "a model-exchange function; this FMU is for co-simulation only";
    fmi3GetNominalsOfContinuousStates(_x: *mut f64, _n: usize) "a model-exchange function; this FMU is for co-simulation only";
    fmi3GetNumberOfEventIndicators(_n: *mut usize) "a model-exchange function; this FMU is for co-simulation only";
    fmi3GetNumberOfContinuousStates(_n: *mut usize) "a model-exchange function; this FMU is for co-simulation only";
    fmi3ActivateModelPartition(_clock: c_uint, _t: f64) "a scheduled-execution function; this FMU is for co-simulation only";
}
