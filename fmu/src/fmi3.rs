//! FMI 3.0 co-simulation entry points (fmi3Functions.h). Model exchange, scheduled execution,
//! event mode, clocks and the non-Float64 types are exported too, as FMI asks of every
//! library, and answer fmi3Error (or null for the other instantiate functions).

use std::ffi::{c_char, c_void};
use std::path::Path;

use plant_model::fmi::FmiUnit;

use crate::common::{self, call, string, Fmi3Log, Logger};
use crate::FmuError;

pub type Fmi3Instance = *mut c_void;
pub type Fmi3Status = i32;

#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi3SetDebugLogging(
    instance: Fmi3Instance,
    _logging_on: bool,
    _n_categories: usize,
    _categories: *const *const c_char,
) -> Fmi3Status {
    // Errors are always logged; there are no debug categories to switch.
    call(instance, "fmi3SetDebugLogging", |_| Ok(()))
}

/// # Safety
/// FMI 3.0: strings are NUL-terminated or null; the callbacks are valid for the instance's life.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    instantiation_token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    event_mode_used: bool,
    early_return_allowed: bool,
    instance_environment: *mut c_void,
    log_message: Option<Fmi3Log>,
    _intermediate_update: *mut c_void,
) -> Fmi3Instance {
    let logger = match log_message {
        Some(log) => Logger::Fmi3 {
            log,
            environment: instance_environment,
        },
        None => Logger::None,
    };
    const F: &str = "fmi3InstantiateCoSimulation";
    common::new_instance(logger, F, || {
        // SAFETY: FMI's contract on the arguments.
        let (name, token, resources) = unsafe {
            (
                string(instance_name, F, "instanceName")?,
                string(instantiation_token, F, "instantiationToken")?,
                string(resource_path, F, "resourcePath")?,
            )
        };
        if event_mode_used {
            return Err(FmuError::Unsupported {
                function: F,
                reason: "event mode (hasEventMode = false)",
            });
        }
        // Never returns early, so either answer is fine.
        let _ = early_return_allowed;
        let unit = common::instantiate(Path::new(resources), token)?;
        Ok((name.to_string(), unit))
    })
}

/// # Safety
/// `instance` is null or an instance of this library, not used after this call.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: Fmi3Instance) {
    // SAFETY: the caller's contract.
    unsafe { common::free_instance(instance) }
}

#[no_mangle]
pub extern "C" fn fmi3EnterInitializationMode(
    instance: Fmi3Instance,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    stop_time_defined: bool,
    stop_time: f64,
) -> Fmi3Status {
    call(instance, "fmi3EnterInitializationMode", |i| {
        let stop = stop_time_defined.then_some(stop_time);
        Ok(i.unit.enter_initialization_mode(start_time, stop)?)
    })
}

#[no_mangle]
pub extern "C" fn fmi3ExitInitializationMode(instance: Fmi3Instance) -> Fmi3Status {
    call(instance, "fmi3ExitInitializationMode", |i| {
        Ok(i.unit.exit_initialization_mode()?)
    })
}

#[no_mangle]
pub extern "C" fn fmi3Terminate(instance: Fmi3Instance) -> Fmi3Status {
    call(instance, "fmi3Terminate", |i| Ok(i.unit.terminate()?))
}

#[no_mangle]
pub extern "C" fn fmi3Reset(instance: Fmi3Instance) -> Fmi3Status {
    call(instance, "fmi3Reset", |i| Ok(i.unit.reset()?))
}

/// # Safety
/// FMI 3.0: the arrays hold their counts of elements.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: Fmi3Instance,
    value_references: *const u32,
    n_value_references: usize,
    values: *mut f64,
    n_values: usize,
) -> Fmi3Status {
    const F: &str = "fmi3GetFloat64";
    call(instance, F, |i| {
        // SAFETY: the caller's contract.
        unsafe { common::get_float64(i, F, value_references, n_value_references, values, n_values) }
    })
}

/// # Safety
/// FMI 3.0: the arrays hold their counts of elements.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: Fmi3Instance,
    value_references: *const u32,
    n_value_references: usize,
    values: *const f64,
    n_values: usize,
) -> Fmi3Status {
    const F: &str = "fmi3SetFloat64";
    call(instance, F, |i| {
        // SAFETY: the caller's contract.
        unsafe { common::set_float64(i, F, value_references, n_value_references, values, n_values) }
    })
}

/// # Safety
/// FMI 3.0: the out-pointers are null or writable.
#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    instance: Fmi3Instance,
    current_communication_point: f64,
    communication_step_size: f64,
    _no_set_fmu_state_prior_to_current_point: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Fmi3Status {
    call(instance, "fmi3DoStep", |i| {
        let result = i
            .unit
            .do_step(current_communication_point, communication_step_size);
        // SAFETY: each out-pointer is checked for null before it is written.
        unsafe {
            for flag in [event_handling_needed, terminate_simulation, early_return] {
                if !flag.is_null() {
                    *flag = false;
                }
            }
            if !last_successful_time.is_null() {
                *last_successful_time = i.unit.time();
            }
        }
        Ok(result?)
    })
}

/// # Safety
/// FMI 3.0: `state` points to an FMU state pointer (or to null).
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(
    instance: Fmi3Instance,
    state: *mut *mut c_void,
) -> Fmi3Status {
    const F: &str = "fmi3GetFMUState";
    // SAFETY: the caller's contract.
    call(instance, F, |i| unsafe { common::get_state(i, F, state) })
}

/// # Safety
/// FMI 3.0: `state` is a state of this library.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFMUState(instance: Fmi3Instance, state: *mut c_void) -> Fmi3Status {
    const F: &str = "fmi3SetFMUState";
    call(instance, F, |i| {
        // SAFETY: the caller's contract.
        let s = unsafe { common::state_ref(state, F)? };
        Ok(i.unit.set_state(s)?)
    })
}

/// # Safety
/// FMI 3.0: `state` points to an FMU state pointer (or to null).
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(
    instance: Fmi3Instance,
    state: *mut *mut c_void,
) -> Fmi3Status {
    const F: &str = "fmi3FreeFMUState";
    // SAFETY: the caller's contract.
    call(instance, F, |_| unsafe { common::free_state(F, state) })
}

/// # Safety
/// FMI 3.0: `state` is a state of this library; `size` is writable.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    instance: Fmi3Instance,
    state: *mut c_void,
    size: *mut usize,
) -> Fmi3Status {
    const F: &str = "fmi3SerializedFMUStateSize";
    // SAFETY: the caller's contract.
    call(instance, F, |_| unsafe {
        common::serialized_size(F, state, size)
    })
}

/// # Safety
/// FMI 3.0: `bytes` holds `size` writable bytes.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    instance: Fmi3Instance,
    state: *mut c_void,
    bytes: *mut u8,
    size: usize,
) -> Fmi3Status {
    const F: &str = "fmi3SerializeFMUState";
    // SAFETY: the caller's contract.
    call(instance, F, |_| unsafe {
        common::serialize(F, state, bytes, size)
    })
}

/// # Safety
/// FMI 3.0: `bytes` holds `size` bytes; `state` points to a state pointer.
#[no_mangle]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    instance: Fmi3Instance,
    bytes: *const u8,
    size: usize,
    state: *mut *mut c_void,
) -> Fmi3Status {
    const F: &str = "fmi3DeserializeFMUState";
    // SAFETY: the caller's contract.
    call(instance, F, |_| unsafe {
        common::deserialize(F, bytes, size, state)
    })
}

/// Model exchange and scheduled execution are not offered.
#[no_mangle]
pub extern "C" fn fmi3InstantiateModelExchange(
    _name: *const c_char,
    _token: *const c_char,
    _resources: *const c_char,
    _visible: bool,
    _logging_on: bool,
    _environment: *mut c_void,
    _log: *mut c_void,
) -> Fmi3Instance {
    std::ptr::null_mut()
}

#[no_mangle]
pub extern "C" fn fmi3InstantiateScheduledExecution(
    _name: *const c_char,
    _token: *const c_char,
    _resources: *const c_char,
    _visible: bool,
    _logging_on: bool,
    _environment: *mut c_void,
    _log: *mut c_void,
    _clock_update: *mut c_void,
    _lock_preemption: *mut c_void,
    _unlock_preemption: *mut c_void,
) -> Fmi3Instance {
    std::ptr::null_mut()
}

/// Typed getters and setters of types the model has none of: `(instance, vrs, nvr, …)`.
macro_rules! no_such_type {
    ($($name:ident($($arg:ident: $ty:ty),*);)*) => {$(
        #[no_mangle]
        pub extern "C" fn $name(
            instance: Fmi3Instance,
            _value_references: *const u32,
            n_value_references: usize,
            $($arg: $ty),*
        ) -> Fmi3Status {
            $(let _ = $arg;)*
            call(instance, stringify!($name), |_| {
                common::no_such_type(stringify!($name), n_value_references)
            })
        }
    )*};
}

no_such_type! {
    fmi3GetFloat32(values: *mut f32, n_values: usize);
    fmi3GetInt8(values: *mut i8, n_values: usize);
    fmi3GetUInt8(values: *mut u8, n_values: usize);
    fmi3GetInt16(values: *mut i16, n_values: usize);
    fmi3GetUInt16(values: *mut u16, n_values: usize);
    fmi3GetInt32(values: *mut i32, n_values: usize);
    fmi3GetUInt32(values: *mut u32, n_values: usize);
    fmi3GetInt64(values: *mut i64, n_values: usize);
    fmi3GetUInt64(values: *mut u64, n_values: usize);
    fmi3GetBoolean(values: *mut bool, n_values: usize);
    fmi3GetString(values: *mut *const c_char, n_values: usize);
    fmi3GetBinary(sizes: *mut usize, values: *mut *const u8, n_values: usize);
    fmi3GetClock(values: *mut bool);
    fmi3SetFloat32(values: *const f32, n_values: usize);
    fmi3SetInt8(values: *const i8, n_values: usize);
    fmi3SetUInt8(values: *const u8, n_values: usize);
    fmi3SetInt16(values: *const i16, n_values: usize);
    fmi3SetUInt16(values: *const u16, n_values: usize);
    fmi3SetInt32(values: *const i32, n_values: usize);
    fmi3SetUInt32(values: *const u32, n_values: usize);
    fmi3SetInt64(values: *const i64, n_values: usize);
    fmi3SetUInt64(values: *const u64, n_values: usize);
    fmi3SetBoolean(values: *const bool, n_values: usize);
    fmi3SetString(values: *const *const c_char, n_values: usize);
    fmi3SetBinary(sizes: *const usize, values: *const *const u8, n_values: usize);
    fmi3SetClock(values: *const bool);
    fmi3GetIntervalDecimal(intervals: *mut f64, qualifiers: *mut i32);
    fmi3GetIntervalFraction(counters: *mut u64, resolutions: *mut u64, qualifiers: *mut i32);
    fmi3GetShiftDecimal(shifts: *mut f64);
    fmi3GetShiftFraction(counters: *mut u64, resolutions: *mut u64);
    fmi3SetIntervalDecimal(intervals: *const f64);
    fmi3SetIntervalFraction(counters: *const u64, resolutions: *const u64);
    fmi3SetShiftDecimal(shifts: *const f64);
    fmi3SetShiftFraction(counters: *const u64, resolutions: *const u64);
    fmi3GetOutputDerivatives(orders: *const i32, values: *mut f64, n_values: usize);
}

/// Functions of interfaces or capabilities this FMU does not have: always fmi3Error.
macro_rules! unsupported {
    ($reason:literal: $($name:ident($($arg:ident: $ty:ty),*);)*) => {$(
        #[no_mangle]
        pub extern "C" fn $name(instance: Fmi3Instance, $($arg: $ty),*) -> Fmi3Status {
            $(let _ = $arg;)*
            call(instance, stringify!($name), |_| Err(FmuError::Unsupported {
                function: stringify!($name),
                reason: $reason,
            }))
        }
    )*};
}

unsupported! { "no event mode, clocks or model partitions":
    fmi3EnterEventMode();
    fmi3EvaluateDiscreteStates();
    fmi3UpdateDiscreteStates(a: *mut bool, b: *mut bool, c: *mut bool, d: *mut bool,
        e: *mut bool, f: *mut f64);
    fmi3EnterStepMode();
    fmi3ActivateModelPartition(clock: u32, time: f64);
}

unsupported! { "no configuration mode (no structural parameters)":
    fmi3EnterConfigurationMode();
    fmi3ExitConfigurationMode();
}

unsupported! { "no dependency information or derivatives":
    fmi3GetNumberOfVariableDependencies(vr: u32, n: *mut usize);
    fmi3GetVariableDependencies(dependent: u32, a: *mut usize, b: *mut u32, c: *mut usize,
        d: *mut i32, n: usize);
    fmi3GetDirectionalDerivative(a: *const u32, b: usize, c: *const u32, d: usize,
        e: *const f64, f: usize, g: *mut f64, h: usize);
    fmi3GetAdjointDerivative(a: *const u32, b: usize, c: *const u32, d: usize,
        e: *const f64, f: usize, g: *mut f64, h: usize);
}

unsupported! { "co-simulation only, no model exchange":
    fmi3EnterContinuousTimeMode();
    fmi3CompletedIntegratorStep(a: bool, b: *mut bool, c: *mut bool);
    fmi3SetTime(time: f64);
    fmi3SetContinuousStates(x: *const f64, n: usize);
    fmi3GetContinuousStateDerivatives(x: *mut f64, n: usize);
    fmi3GetEventIndicators(x: *mut f64, n: usize);
    fmi3GetContinuousStates(x: *mut f64, n: usize);
    fmi3GetNominalsOfContinuousStates(x: *mut f64, n: usize);
    fmi3GetNumberOfEventIndicators(n: *mut usize);
    fmi3GetNumberOfContinuousStates(n: *mut usize);
}
