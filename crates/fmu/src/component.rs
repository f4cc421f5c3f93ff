//! What both C APIs ([`crate::api`], FMI 2.0, and [`crate::api3`], FMI 3.0) hand the importer
//! as an instance handle, and the checks every call makes on it.
//!
//! * A [`Component`] is one [`Instance`], its name and the importer's logger (FMI 2.0's
//!   variadic `fmi2CallbackLogger` or FMI 3.0's `fmi3LogMessageCallback`).
//! * The live handles are kept in one list: every call checks its handle against it, so a
//!   host that frees an instance twice or calls it after freeing gets an error, never a
//!   dangling pointer (a crash of the host).
//! * [`with`] runs a call on a live component, maps `Err` to the status `Error` (logged with
//!   the instance name and the reason) and a panic to `Fatal`: nothing unwinds into the host.
//!
//! The status codes (OK 0, Warning 1, Discard 2, Error 3, Fatal 4) are the same numbers in
//! both versions.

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
pub type Fmi2Logger = unsafe extern "C" fn(
    env: *mut c_void,
    instance: *const c_char,
    status: Status,
    category: *const c_char,
    message: *const c_char,
    ...
);

/// `fmi3LogMessageCallback`.
pub type Fmi3Logger = unsafe extern "C" fn(
    env: *mut c_void,
    status: Status,
    category: *const c_char,
    message: *const c_char,
);

/// The importer's logger and its environment pointer.
#[derive(Clone, Copy)]
pub enum Logger {
    None,
    Fmi2(Fmi2Logger, *mut c_void),
    Fmi3(Fmi3Logger, *mut c_void),
}

impl Logger {
    /// Sends one message (FMI 3.0 has no instance-name argument: the name leads the text).
    pub fn send(self, name: &CStr, status: Status, msg: &str) {
        let category: &CStr = match status {
            OK => c"logAll",
            WARNING => c"logStatusWarning",
            _ => c"logStatusError",
        };
        let text = |s: String| CString::new(s.replace('\0', " ")).unwrap_or_default();
        match self {
            Logger::None => {}
            // SAFETY: the importer's logger, called with NUL-terminated strings and a "%s"
            // format.
            Logger::Fmi2(log, env) => unsafe {
                log(
                    env,
                    name.as_ptr(),
                    status,
                    category.as_ptr(),
                    c"%s".as_ptr(),
                    text(msg.to_string()).as_ptr(),
                )
            },
            // SAFETY: as above, with the FMI 3.0 signature.
            Logger::Fmi3(log, env) => unsafe {
                let line = text(format!("{}: {msg}", name.to_string_lossy()));
                log(env, status, category.as_ptr(), line.as_ptr())
            },
        }
    }
}

/// What an instance handle points to.
pub struct Component {
    pub instance: Instance,
    name: CString,
    logger: Logger,
    pub logging_on: bool,
}

impl Component {
    fn log(&self, status: Status, msg: &str) {
        if status != OK || self.logging_on {
            self.logger.send(&self.name, status, msg);
        }
    }
}

/// The instances alive now (their addresses).
static LIVE: std::sync::Mutex<Vec<usize>> = std::sync::Mutex::new(Vec::new());

fn live(c: *mut c_void) -> bool {
    LIVE.lock().is_ok_and(|l| l.contains(&(c as usize)))
}

/// A NUL-terminated string from the importer, or "" for a null pointer.
///
/// # Safety
/// `p` is null or a NUL-terminated string.
pub unsafe fn text(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        // SAFETY: NUL-terminated strings from the importer.
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// The instance of an FMU unpacked at `dir` (its `resources/`), after checking the importer's
/// GUID or instantiation token against the one the export wrote.
pub fn from_resources(dir: &std::path::Path, token: &str) -> Result<Instance, String> {
    let want = std::fs::read_to_string(dir.join("guid"))
        .map_err(|e| format!("{}: {e}", dir.join("guid").display()))?;
    if want.trim() != token {
        return Err(format!(
            "GUID {token} does not match this FMU's {}",
            want.trim()
        ));
    }
    Instance::from_resources(dir)
}

/// Makes an instance by `make` and returns its handle, or null after logging why not.
///
/// # Safety
/// `name` is null or a NUL-terminated string.
pub unsafe fn instantiate(
    name: *const c_char,
    logger: Logger,
    logging_on: bool,
    make: impl FnOnce() -> Result<Instance, String>,
) -> *mut c_void {
    let name = CString::new(unsafe { text(name) }).unwrap_or_default();
    match catch_unwind(AssertUnwindSafe(make)) {
        Ok(Ok(instance)) => {
            let c = Box::into_raw(Box::new(Component {
                instance,
                name,
                logger,
                logging_on,
            })) as *mut c_void;
            if let Ok(mut l) = LIVE.lock() {
                l.push(c as usize);
            }
            c
        }
        Ok(Err(e)) => {
            logger.send(&name, ERROR, &e);
            std::ptr::null_mut()
        }
        Err(_) => {
            logger.send(&name, FATAL, "internal error (panic) while instantiating");
            std::ptr::null_mut()
        }
    }
}

/// Frees a live instance; a handle that is not one (freed already, never made) is ignored.
///
/// # Safety
/// `c` is a handle from [`instantiate`] or any other pointer (checked against the live list).
pub unsafe fn free(c: *mut c_void) {
    let was_live = LIVE.lock().is_ok_and(|mut l| {
        let k = l.iter().position(|&x| x == c as usize);
        k.map(|k| l.swap_remove(k)).is_some()
    });
    if was_live {
        // SAFETY: made by Box::into_raw in `instantiate` and still live (removed from LIVE
        // just now, so freed once).
        drop(unsafe { Box::from_raw(c as *mut Component) });
    }
}

/// Runs `f` on the component behind `c`, mapping `Err` to `Error` (logged) and a panic to
/// `Fatal`.
///
/// # Safety
/// `c` is any pointer; only a live handle is dereferenced.
pub unsafe fn with(
    c: *mut c_void,
    f: impl FnOnce(&mut Component) -> Result<Status, String>,
) -> Status {
    if c.is_null() || !live(c) {
        return ERROR;
    }
    // SAFETY: `c` is a live instance made by `instantiate` (checked just above).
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

/// The value references of a call, checked for null pointers.
///
/// # Safety
/// `vr` and `values` point to `n` elements (or `n` is 0).
pub unsafe fn slices<'a, T>(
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

/// A getter: each value reference read by `get` into `out`.
///
/// # Safety
/// As [`slices`], with `out` writable.
pub unsafe fn get_each<T: Copy>(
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

/// A setter: each value of `vals` written by `set` to its value reference.
///
/// # Safety
/// As [`slices`].
pub unsafe fn set_each<T: Copy>(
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

/// String variables: there are none, so only an empty request succeeds.
///
/// # Safety
/// `c` is any pointer.
pub unsafe fn no_strings(c: *mut c_void, n: usize) -> Status {
    unsafe {
        with(c, |_| match n {
            0 => Ok(OK),
            _ => Err(format!(
                "{n} String value(s) asked for: this FMU has no String variables"
            )),
        })
    }
}

/// `fmi2GetFMUstate` / `fmi3GetFMUState`: a copy of the simulation, in a new state or in the
/// one `*state` points to.
///
/// # Safety
/// `*state` is null or a state made by this function.
pub unsafe fn get_state(c: *mut c_void, state: *mut *mut c_void) -> Status {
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

/// `fmi2SetFMUstate` / `fmi3SetFMUState`.
///
/// # Safety
/// `state` is null or a state made by [`get_state`].
pub unsafe fn set_state(c: *mut c_void, state: *mut c_void) -> Status {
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

/// `fmi2FreeFMUstate` / `fmi3FreeFMUState`.
///
/// # Safety
/// `*state` is null or a state made by [`get_state`].
pub unsafe fn free_state(c: *mut c_void, state: *mut *mut c_void) -> Status {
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

/// Exports C functions that refuse with a reason (logged): what the model description
/// declares unsupported.
#[macro_export]
macro_rules! unsupported {
    ($($name:ident ( $($arg:ident : $ty:ty),* ) $why:literal;)*) => {$(
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: *mut c_void, $($arg: $ty),*) -> Status {
            $(let _ = $arg;)*
            unsafe { $crate::component::with(c, |_| Err(concat!(stringify!($name), ": ", $why).into())) }
        }
    )*};
}
