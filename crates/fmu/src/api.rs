//! The FMI 2.0 co-simulation C API over [`crate::instance::Instance`].
//!
//! Every function checks its pointers, catches panics (none should happen; one that did would
//! be reported as `fmi2Fatal`, never unwind into the importer) and reports errors through the
//! importer's logger with the instance name and the reason. Supported beyond the minimum:
//! variable communication steps, `fmi2Get/SetFMUstate` (a copy of the simulation), `fmi2Reset`.
//! Not supported (and declared so in the model description): asynchronous steps, state
//! serialisation, directional derivatives, input/output derivatives.

#![allow(clippy::missing_safety_doc)]

use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::instance::{Instance, Snapshot};

pub type Status = c_int;
pub const OK: Status = 0;
pub const WARNING: Status = 1;
pub const DISCARD: Status = 2;
pub const ERROR: Status = 3;
pub const FATAL: Status = 4;

/// `fmi2CallbackLogger` (C variadic).
pub type Logger = unsafe extern "C" fn(
    env: *mut c_void,
    instance: *const c_char,
    status: Status,
    category: *const c_char,
    message: *const c_char,
    ...
);

/// `fmi2CallbackFunctions`.
#[repr(C)]
pub struct CallbackFunctions {
    pub logger: Option<Logger>,
    pub allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    pub free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    pub step_finished: Option<unsafe extern "C" fn(*mut c_void, Status)>,
    pub component_environment: *mut c_void,
}

/// What `fmi2Component` points to.
pub struct Component {
    pub instance: Instance,
    name: CString,
    logger: Option<Logger>,
    env: *mut c_void,
    logging_on: bool,
}

fn log_to(logger: Option<Logger>, env: *mut c_void, name: &CStr, status: Status, msg: &str) {
    let Some(log) = logger else {
        return;
    };
    let category: &CStr = match status {
        OK => c"logAll",
        WARNING => c"logStatusWarning",
        _ => c"logStatusError",
    };
    let text = CString::new(msg.replace('\0', " ")).unwrap_or_default();
    // SAFETY: the importer's logger, called with NUL-terminated strings and a "%s" format.
    unsafe {
        log(
            env,
            name.as_ptr(),
            status,
            category.as_ptr(),
            c"%s".as_ptr(),
            text.as_ptr(),
        )
    };
}

impl Component {
    fn log(&self, status: Status, msg: &str) {
        if status != OK || self.logging_on {
            log_to(self.logger, self.env, &self.name, status, msg);
        }
    }
}

/// The instances alive now (their addresses): every call checks its handle against them, so
/// a host that frees an instance twice or calls it after freeing gets `fmi2Error`, not a
/// dangling pointer (a crash of the host).
static LIVE: std::sync::Mutex<Vec<usize>> = std::sync::Mutex::new(Vec::new());

fn live(c: *mut c_void) -> bool {
    LIVE.lock().is_ok_and(|l| l.contains(&(c as usize)))
}

/// Runs `f` on the component behind `c`, mapping `Err` to `fmi2Error` (logged) and a panic to
/// `fmi2Fatal`.
unsafe fn with(c: *mut c_void, f: impl FnOnce(&mut Component) -> Result<Status, String>) -> Status {
    if c.is_null() || !live(c) {
        return ERROR;
    }
    // SAFETY: `c` is a live instance made by fmi2Instantiate (checked just above).
    let comp = unsafe { &mut *(c as *mut Component) };
    match catch_unwind(AssertUnwindSafe(|| f(comp))) {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => {
            comp.log(ERROR, &e);
            ERROR
        }
        Err(_) => {
            comp.log(FATAL, "internal error (panic) in the drivelab FMU");
            FATAL
        }
    }
}

unsafe fn slices<'a, T>(
    vr: *const c_uint,
    n: usize,
    values: *const T,
) -> Result<(&'a [c_uint], *const T), String> {
    if n == 0 {
        return Ok((&[], values));
    }
    if vr.is_null() || values.is_null() {
        return Err("null value-reference or value array".into());
    }
    // SAFETY: the importer passes arrays of n elements.
    Ok((unsafe { std::slice::from_raw_parts(vr, n) }, values))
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
    let text = |p: *const c_char| {
        if p.is_null() {
            String::new()
        } else {
            // SAFETY: NUL-terminated strings from the importer.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    let name = CString::new(text(instance_name)).unwrap_or_default();
    let (logger, env) = if functions.is_null() {
        (None, std::ptr::null_mut())
    } else {
        // SAFETY: a valid fmi2CallbackFunctions from the importer.
        let f = unsafe { &*functions };
        (f.logger, f.component_environment)
    };
    let made = catch_unwind(AssertUnwindSafe(|| -> Result<Instance, String> {
        if fmu_type != 1 {
            return Err(format!(
                "fmuType {fmu_type}: this FMU is for co-simulation (fmi2CoSimulation = 1) only"
            ));
        }
        let dir = resources_dir(&text(resource_location))?;
        let want = std::fs::read_to_string(dir.join("guid"))
            .map_err(|e| format!("{}: {e}", dir.join("guid").display()))?;
        if want.trim() != text(guid) {
            return Err(format!(
                "GUID {} does not match this FMU's {}",
                text(guid),
                want.trim()
            ));
        }
        Instance::from_resources(&dir)
    }));
    match made {
        Ok(Ok(instance)) => {
            let c = Box::into_raw(Box::new(Component {
                instance,
                name,
                logger,
                env,
                logging_on: logging_on != 0,
            })) as *mut c_void;
            if let Ok(mut l) = LIVE.lock() {
                l.push(c as usize);
            }
            c
        }
        Ok(Err(e)) => {
            log_to(logger, env, &name, ERROR, &e);
            std::ptr::null_mut()
        }
        Err(_) => {
            log_to(
                logger,
                env,
                &name,
                FATAL,
                "internal error (panic) while instantiating",
            );
            std::ptr::null_mut()
        }
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: *mut c_void) {
    let was_live = LIVE.lock().is_ok_and(|mut l| {
        let k = l.iter().position(|&x| x == c as usize);
        k.map(|k| l.swap_remove(k)).is_some()
    });
    if was_live {
        // SAFETY: made by Box::into_raw in fmi2Instantiate and still live (removed from LIVE
        // just now, so freed once).
        drop(unsafe { Box::from_raw(c as *mut Component) });
    }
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

/// `fmi2Get…`: each value reference read by `get` into `out`.
unsafe fn get_each<T: Copy>(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    out: *mut T,
    get: impl Fn(&Instance, c_uint) -> Result<T, String>,
) -> Status {
    unsafe {
        with(c, |comp| {
            let (vr, out) = slices(vr, n, out as *const T)?;
            for (k, r) in vr.iter().enumerate() {
                // SAFETY: n writable elements.
                *(out as *mut T).add(k) = get(&comp.instance, *r)?;
            }
            Ok(OK)
        })
    }
}

/// `fmi2Set…`: each value of `vals` written by `set` to its value reference.
unsafe fn set_each<T: Copy>(
    c: *mut c_void,
    vr: *const c_uint,
    n: usize,
    vals: *const T,
    set: impl Fn(&mut Instance, c_uint, T) -> Result<(), String>,
) -> Status {
    unsafe {
        with(c, |comp| {
            let (vr, vals) = slices(vr, n, vals)?;
            for (k, r) in vr.iter().enumerate() {
                set(&mut comp.instance, *r, *vals.add(k))?;
            }
            Ok(OK)
        })
    }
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
    unsafe { no_strings(c, n) }
}

/// String variables: there are none, so only an empty request succeeds.
unsafe fn no_strings(c: *mut c_void, n: usize) -> Status {
    unsafe {
        with(c, |_| match n {
            0 => Ok(OK),
            _ => Err(format!(
                "{n} String value(s) asked for: this FMU has no String variables"
            )),
        })
    }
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
    unsafe { no_strings(c, n) }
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
    unsafe {
        with(c, |comp| {
            if state.is_null() {
                return Err("null FMU state pointer".into());
            }
            let snap = comp.instance.snapshot();
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(snap)) as *mut c_void;
            } else {
                *(*state as *mut Snapshot) = snap;
            }
            Ok(OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: *mut c_void, state: *mut c_void) -> Status {
    unsafe {
        with(c, |comp| {
            if state.is_null() {
                return Err("null FMU state".into());
            }
            comp.instance.restore(&*(state as *const Snapshot));
            Ok(OK)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: *mut c_void, state: *mut *mut c_void) -> Status {
    unsafe {
        with(c, |_| {
            if !state.is_null() && !(*state).is_null() {
                drop(Box::from_raw(*state as *mut Snapshot));
                *state = std::ptr::null_mut();
            }
            Ok(OK)
        })
    }
}

macro_rules! unsupported {
    ($($name:ident ( $($arg:ident : $ty:ty),* ) $why:literal;)*) => {$(
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: *mut c_void, $($arg: $ty),*) -> Status {
            $(let _ = $arg;)*
            unsafe { with(c, |_| Err(concat!(stringify!($name), ": ", $why).into())) }
        }
    )*};
}

unsupported! {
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
