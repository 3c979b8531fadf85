//! FMI 2.0 co-simulation entry points (fmi2Functions.h), the common and the co-simulation
//! functions; those this FMU cannot serve answer fmi2Error.

use std::ffi::{c_char, c_int, c_void};
use std::path::PathBuf;

use plant_model::fmi::FmiUnit;

use crate::common::{self, call, string, Fmi2Log, Logger};
use crate::FmuError;

pub type Fmi2Component = *mut c_void;
pub type Fmi2Status = c_int;
pub type Fmi2Boolean = c_int;

/// fmi2CallbackFunctions.
#[repr(C)]
pub struct Fmi2CallbackFunctions {
    pub logger: Option<Fmi2Log>,
    pub allocate_memory: *mut c_void,
    pub free_memory: *mut c_void,
    pub step_finished: *mut c_void,
    pub component_environment: *mut c_void,
}

const FMI2_COSIMULATION: c_int = 1;
/// fmi2StatusKind values.
const LAST_SUCCESSFUL_TIME: c_int = 2;
const TERMINATED: c_int = 3;

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2SetDebugLogging(
    c: Fmi2Component,
    _logging_on: Fmi2Boolean,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Fmi2Status {
    call(c, "fmi2SetDebugLogging", |_| Ok(()))
}

/// The folder of an FMI 2.0 resource location: a `file:` URI (`file:///p`, `file:/p`,
/// `file://localhost/p`), percent-decoded.
pub fn resource_folder(uri: &str) -> Option<PathBuf> {
    let rest = uri.strip_prefix("file:")?;
    let path = if let Some(after) = rest.strip_prefix("//") {
        // An authority: empty or localhost.
        after.strip_prefix("localhost").unwrap_or(after)
    } else {
        rest
    };
    if !path.starts_with('/') {
        return None;
    }
    let bytes = path.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = std::str::from_utf8(bytes.get(i + 1..i + 3)?).ok()?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    Some(PathBuf::from(String::from_utf8(out).ok()?))
}

/// # Safety
/// FMI 2.0: strings are NUL-terminated or null; `functions` is null or valid for the
/// instance's life.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: c_int,
    fmu_guid: *const c_char,
    fmu_resource_location: *const c_char,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    _logging_on: Fmi2Boolean,
) -> Fmi2Component {
    // SAFETY: FMI's contract on `functions`.
    let logger = match unsafe { functions.as_ref() } {
        Some(Fmi2CallbackFunctions {
            logger: Some(log),
            component_environment,
            ..
        }) => Logger::Fmi2 {
            log: *log,
            environment: *component_environment,
        },
        _ => Logger::None,
    };
    const F: &str = "fmi2Instantiate";
    common::new_instance(logger, F, || {
        // SAFETY: FMI's contract on the strings.
        let (name, guid, location) = unsafe {
            (
                string(instance_name, F, "instanceName")?,
                string(fmu_guid, F, "fmuGUID")?,
                string(fmu_resource_location, F, "fmuResourceLocation")?,
            )
        };
        if fmu_type != FMI2_COSIMULATION {
            return Err(FmuError::Unsupported {
                function: F,
                reason: "co-simulation only, no model exchange",
            });
        }
        let folder = resource_folder(location).ok_or_else(|| FmuError::Resource {
            path: location.to_string(),
            message: "not a file: URI".into(),
        })?;
        Ok((name.to_string(), common::instantiate(&folder, guid)?))
    })
}

/// # Safety
/// `c` is null or an instance of this library, not used after this call.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
    // SAFETY: the caller's contract.
    unsafe { common::free_instance(c) }
}

#[no_mangle]
pub extern "C" fn fmi2SetupExperiment(
    c: Fmi2Component,
    _tolerance_defined: Fmi2Boolean,
    _tolerance: f64,
    start_time: f64,
    stop_time_defined: Fmi2Boolean,
    stop_time: f64,
) -> Fmi2Status {
    call(c, "fmi2SetupExperiment", |i| {
        let stop = (stop_time_defined != 0).then_some(stop_time);
        Ok(i.unit.setup_experiment(start_time, stop)?)
    })
}

#[no_mangle]
pub extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
    call(c, "fmi2EnterInitializationMode", |i| {
        Ok(i.unit.enter_initialization()?)
    })
}

#[no_mangle]
pub extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
    call(c, "fmi2ExitInitializationMode", |i| {
        Ok(i.unit.exit_initialization_mode()?)
    })
}

#[no_mangle]
pub extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
    call(c, "fmi2Terminate", |i| Ok(i.unit.terminate()?))
}

#[no_mangle]
pub extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
    call(c, "fmi2Reset", |i| Ok(i.unit.reset()?))
}

/// # Safety
/// FMI 2.0: `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: Fmi2Component,
    vr: *const u32,
    nvr: usize,
    value: *mut f64,
) -> Fmi2Status {
    const F: &str = "fmi2GetReal";
    // SAFETY: the caller's contract.
    call(c, F, |i| unsafe {
        common::get_float64(i, F, vr, nvr, value, nvr)
    })
}

/// # Safety
/// FMI 2.0: `vr` and `value` hold `nvr` elements.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: Fmi2Component,
    vr: *const u32,
    nvr: usize,
    value: *const f64,
) -> Fmi2Status {
    const F: &str = "fmi2SetReal";
    // SAFETY: the caller's contract.
    call(c, F, |i| unsafe {
        common::set_float64(i, F, vr, nvr, value, nvr)
    })
}

/// Getters and setters of types the model has none of.
macro_rules! no_such_type {
    ($($name:ident($value:ty);)*) => {$(
        #[no_mangle]
        pub extern "C" fn $name(c: Fmi2Component, _vr: *const u32, nvr: usize, _value: $value)
            -> Fmi2Status {
            call(c, stringify!($name), |_| common::no_such_type(stringify!($name), nvr))
        }
    )*};
}

no_such_type! {
    fmi2GetInteger(*mut c_int);
    fmi2GetBoolean(*mut c_int);
    fmi2GetString(*mut *const c_char);
    fmi2SetInteger(*const c_int);
    fmi2SetBoolean(*const c_int);
    fmi2SetString(*const *const c_char);
}

#[no_mangle]
pub extern "C" fn fmi2DoStep(
    c: Fmi2Component,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior: Fmi2Boolean,
) -> Fmi2Status {
    call(c, "fmi2DoStep", |i| {
        Ok(i.unit
            .do_step(current_communication_point, communication_step_size)?)
    })
}

/// # Safety
/// FMI 2.0: `state` points to an FMU state pointer (or to null).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(c: Fmi2Component, state: *mut *mut c_void) -> Fmi2Status {
    const F: &str = "fmi2GetFMUstate";
    // SAFETY: the caller's contract.
    call(c, F, |i| unsafe { common::get_state(i, F, state) })
}

/// # Safety
/// FMI 2.0: `state` is a state of this library.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: Fmi2Component, state: *mut c_void) -> Fmi2Status {
    const F: &str = "fmi2SetFMUstate";
    call(c, F, |i| {
        // SAFETY: the caller's contract.
        let s = unsafe { common::state_ref(state, F)? };
        Ok(i.unit.set_state(s)?)
    })
}

/// # Safety
/// FMI 2.0: `state` points to an FMU state pointer (or to null).
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(c: Fmi2Component, state: *mut *mut c_void) -> Fmi2Status {
    const F: &str = "fmi2FreeFMUstate";
    // SAFETY: the caller's contract.
    call(c, F, |_| unsafe { common::free_state(F, state) })
}

/// # Safety
/// FMI 2.0: `state` is a state of this library; `size` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: Fmi2Component,
    state: *mut c_void,
    size: *mut usize,
) -> Fmi2Status {
    const F: &str = "fmi2SerializedFMUstateSize";
    // SAFETY: the caller's contract.
    call(c, F, |_| unsafe { common::serialized_size(F, state, size) })
}

/// # Safety
/// FMI 2.0: `bytes` holds `size` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: Fmi2Component,
    state: *mut c_void,
    bytes: *mut u8,
    size: usize,
) -> Fmi2Status {
    const F: &str = "fmi2SerializeFMUstate";
    // SAFETY: the caller's contract.
    call(c, F, |_| unsafe {
        common::serialize(F, state, bytes, size)
    })
}

/// # Safety
/// FMI 2.0: `bytes` holds `size` bytes; `state` points to a state pointer.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: Fmi2Component,
    bytes: *const u8,
    size: usize,
    state: *mut *mut c_void,
) -> Fmi2Status {
    const F: &str = "fmi2DeSerializeFMUstate";
    // SAFETY: the caller's contract.
    call(c, F, |_| unsafe {
        common::deserialize(F, bytes, size, state)
    })
}

/// # Safety
/// FMI 2.0: `value` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: Fmi2Component,
    kind: c_int,
    value: *mut f64,
) -> Fmi2Status {
    const F: &str = "fmi2GetRealStatus";
    call(c, F, |i| {
        if kind != LAST_SUCCESSFUL_TIME {
            return Err(FmuError::Unsupported {
                function: F,
                reason: "only fmi2LastSuccessfulTime",
            });
        }
        if value.is_null() {
            return Err(FmuError::Null {
                function: F,
                argument: "value",
            });
        }
        // SAFETY: checked non-null.
        unsafe { *value = i.unit.time() };
        Ok(())
    })
}

/// # Safety
/// FMI 2.0: `value` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: Fmi2Component,
    kind: c_int,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    const F: &str = "fmi2GetBooleanStatus";
    call(c, F, |_| {
        if kind != TERMINATED {
            return Err(FmuError::Unsupported {
                function: F,
                reason: "only fmi2Terminated",
            });
        }
        if value.is_null() {
            return Err(FmuError::Null {
                function: F,
                argument: "value",
            });
        }
        // The plant never asks to end the simulation. SAFETY: checked non-null.
        unsafe { *value = 0 };
        Ok(())
    })
}

/// Functions this FMU does not offer: always fmi2Error.
macro_rules! unsupported {
    ($reason:literal: $($name:ident($($arg:ident: $ty:ty),*);)*) => {$(
        #[no_mangle]
        pub extern "C" fn $name(c: Fmi2Component, $($arg: $ty),*) -> Fmi2Status {
            $(let _ = $arg;)*
            call(c, stringify!($name), |_| Err(FmuError::Unsupported {
                function: stringify!($name),
                reason: $reason,
            }))
        }
    )*};
}

unsupported! { "no derivatives, steps are never asynchronous":
    fmi2GetDirectionalDerivative(a: *const u32, b: usize, d: *const u32, e: usize,
        f: *const f64, g: *mut f64);
    fmi2SetRealInputDerivatives(vr: *const u32, n: usize, order: *const c_int, v: *const f64);
    fmi2GetRealOutputDerivatives(vr: *const u32, n: usize, order: *const c_int, v: *mut f64);
    fmi2CancelStep();
    fmi2GetStatus(kind: c_int, value: *mut c_int);
    fmi2GetIntegerStatus(kind: c_int, value: *mut c_int);
    fmi2GetStringStatus(kind: c_int, value: *mut *const c_char);
}
