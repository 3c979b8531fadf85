//! What the FMI 2.0 and 3.0 entry points share: the instance behind the opaque pointer, the
//! importer's logger, the checked call wrapper, pointer-to-slice checks and FMU states.

use std::ffi::{c_char, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use plant_model::fmi::{FmiUnit, PlantUnit, Status, UnitState};

use crate::FmuError;

/// FMI 3.0 fmi3LogMessageCallback.
pub type Fmi3Log = unsafe extern "C" fn(*mut c_void, i32, *const c_char, *const c_char);
/// FMI 2.0 fmi2CallbackLogger (variadic: the message is a printf format).
pub type Fmi2Log =
    unsafe extern "C" fn(*mut c_void, *const c_char, i32, *const c_char, *const c_char, ...);

#[derive(Clone, Copy)]
pub enum Logger {
    None,
    Fmi2 {
        log: Fmi2Log,
        environment: *mut c_void,
    },
    Fmi3 {
        log: Fmi3Log,
        environment: *mut c_void,
    },
}

impl Logger {
    pub fn log(&self, instance: &str, status: Status, message: &str) {
        let category = if status >= Status::Error {
            c"logStatusError"
        } else {
            c"logStatusWarning"
        };
        let name = CString::new(instance).unwrap_or_default();
        let text = CString::new(message.replace('\0', " ")).unwrap_or_default();
        // SAFETY: the importer gave these callbacks for this instance; the strings are valid
        // NUL-terminated C strings for the duration of the call. FMI 2.0 messages are formats:
        // ours goes in as the argument of "%s" so a '%' in it is printed, not interpreted.
        unsafe {
            match *self {
                Logger::None => {}
                Logger::Fmi2 { log, environment } => log(
                    environment,
                    name.as_ptr(),
                    status as i32,
                    category.as_ptr(),
                    c"%s".as_ptr(),
                    text.as_ptr(),
                ),
                Logger::Fmi3 { log, environment } => {
                    log(environment, status as i32, category.as_ptr(), text.as_ptr())
                }
            }
        }
    }
}

/// What an `fmi2Component` / `fmi3Instance` points to.
pub struct Instance {
    pub unit: PlantUnit,
    pub name: String,
    pub logger: Logger,
    /// Set after a panic: the unit may be half-updated, so only freeing is allowed.
    pub fatal: bool,
}

/// Runs `body` on the instance behind `pointer`: null is Error, a fatal instance stays Fatal,
/// a panic makes it fatal; errors are logged and returned as their status.
pub fn call(
    pointer: *mut c_void,
    function: &'static str,
    body: impl FnOnce(&mut Instance) -> Result<(), FmuError>,
) -> i32 {
    if pointer.is_null() {
        return Status::Error as i32;
    }
    // SAFETY: a non-null instance pointer is one this library returned from instantiate and
    // the importer has not freed (FMI forbids using it after free).
    let instance = unsafe { &mut *(pointer as *mut Instance) };
    if instance.fatal {
        return Status::Fatal as i32;
    }
    let outcome = catch_unwind(AssertUnwindSafe(|| body(&mut *instance)));
    let error = match outcome {
        Ok(Ok(())) => return Status::Ok as i32,
        Ok(Err(e)) => e,
        Err(panic) => {
            instance.fatal = true;
            let message = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            FmuError::Panic { function, message }
        }
    };
    let status = error.status();
    instance
        .logger
        .log(&instance.name, status, &format!("{function}: {error}"));
    status as i32
}

/// An importer's array as a slice: `n` elements at `p` (null allowed only for n = 0).
///
/// # Safety
/// A non-null `p` must point to `n` valid elements.
pub unsafe fn slice<'a, T>(
    p: *const T,
    n: usize,
    function: &'static str,
    argument: &'static str,
) -> Result<&'a [T], FmuError> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(FmuError::Null { function, argument });
    }
    // SAFETY: the caller's contract.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// Mutable counterpart of [`slice()`].
///
/// # Safety
/// A non-null `p` must point to `n` valid, writable elements.
pub unsafe fn slice_mut<'a, T>(
    p: *mut T,
    n: usize,
    function: &'static str,
    argument: &'static str,
) -> Result<&'a mut [T], FmuError> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(FmuError::Null { function, argument });
    }
    // SAFETY: the caller's contract.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// An importer's C string (null is an error).
///
/// # Safety
/// A non-null `p` must be NUL-terminated.
pub unsafe fn string<'a>(
    p: *const c_char,
    function: &'static str,
    argument: &'static str,
) -> Result<&'a str, FmuError> {
    if p.is_null() {
        return Err(FmuError::Null { function, argument });
    }
    // SAFETY: the caller's contract.
    let s = unsafe { CStr::from_ptr(p) };
    s.to_str().map_err(|_| FmuError::Resource {
        path: s.to_string_lossy().into_owned(),
        message: format!("`{argument}` is not UTF-8"),
    })
}

/// Instantiates the plant from `<resources>/scenario.toml`, checking the token.
pub fn instantiate(resources: &Path, token: &str) -> Result<PlantUnit, FmuError> {
    let file = resources.join("scenario.toml");
    let text = std::fs::read_to_string(&file).map_err(|e| FmuError::Resource {
        path: file.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(PlantUnit::from_resource(&text, token)?)
}

/// The instantiate functions' common part: `make` checks the arguments and builds the unit
/// (returning the instance name with it); a failure or a panic is logged through `logger`
/// and answered with null, success with the new instance's pointer.
pub fn new_instance(
    logger: Logger,
    function: &'static str,
    make: impl FnOnce() -> Result<(String, PlantUnit), FmuError>,
) -> *mut c_void {
    match catch_unwind(AssertUnwindSafe(make)) {
        Ok(Ok((name, unit))) => into_pointer(Instance {
            unit,
            name,
            logger,
            fatal: false,
        }),
        Ok(Err(e)) => {
            logger.log("", e.status(), &format!("{function}: {e}"));
            std::ptr::null_mut()
        }
        Err(_) => {
            logger.log("", Status::Fatal, &format!("{function}: panicked"));
            std::ptr::null_mut()
        }
    }
}

/// Get/set Float64 with FMI's argument checks; `n_values` is FMI 3.0's nValues (FMI 2.0 has
/// one value per reference).
///
/// # Safety
/// The pointers must hold their counts of elements.
pub unsafe fn get_float64(
    instance: &mut Instance,
    function: &'static str,
    references: *const u32,
    n_references: usize,
    values: *mut f64,
    n_values: usize,
) -> Result<(), FmuError> {
    counts(function, n_references, n_values)?;
    // SAFETY: the caller's contract.
    let (r, v) = unsafe {
        (
            slice(references, n_references, function, "valueReferences")?,
            slice_mut(values, n_values, function, "values")?,
        )
    };
    Ok(instance.unit.get_float64(r, v)?)
}

/// # Safety
/// The pointers must hold their counts of elements.
pub unsafe fn set_float64(
    instance: &mut Instance,
    function: &'static str,
    references: *const u32,
    n_references: usize,
    values: *const f64,
    n_values: usize,
) -> Result<(), FmuError> {
    counts(function, n_references, n_values)?;
    // SAFETY: the caller's contract.
    let (r, v) = unsafe {
        (
            slice(references, n_references, function, "valueReferences")?,
            slice(values, n_values, function, "values")?,
        )
    };
    Ok(instance.unit.set_float64(r, v)?)
}

fn counts(function: &'static str, references: usize, values: usize) -> Result<(), FmuError> {
    if references == values {
        Ok(())
    } else {
        Err(FmuError::Counts {
            function,
            references,
            values,
        })
    }
}

/// Getters and setters of types this FMU has no variables of: only empty calls succeed.
pub fn no_such_type(function: &'static str, n_references: usize) -> Result<(), FmuError> {
    if n_references == 0 {
        Ok(())
    } else {
        Err(FmuError::NoSuchType { function })
    }
}

// FMU states: a `Box<UnitState>` behind FMI's opaque pointer.

/// # Safety
/// `slot` must be null or point to an FMU state pointer this library made (or null).
pub unsafe fn get_state(
    instance: &mut Instance,
    function: &'static str,
    slot: *mut *mut c_void,
) -> Result<(), FmuError> {
    if slot.is_null() {
        return Err(FmuError::Null {
            function,
            argument: "FMUState",
        });
    }
    let state = instance.unit.get_state();
    // SAFETY: checked non-null; a non-null *slot is a state of ours, overwritten in place as
    // FMI asks.
    unsafe {
        let existing = *slot as *mut UnitState;
        if existing.is_null() {
            *slot = Box::into_raw(Box::new(state)) as *mut c_void;
        } else {
            *existing = state;
        }
    }
    Ok(())
}

/// # Safety
/// `state` must be null or a state this library made and has not freed.
pub unsafe fn state_ref<'a>(
    state: *const c_void,
    function: &'static str,
) -> Result<&'a UnitState, FmuError> {
    if state.is_null() {
        return Err(FmuError::Null {
            function,
            argument: "FMUState",
        });
    }
    // SAFETY: the caller's contract.
    Ok(unsafe { &*(state as *const UnitState) })
}

/// # Safety
/// `slot` must be null or point to null or to a state this library made.
pub unsafe fn free_state(function: &'static str, slot: *mut *mut c_void) -> Result<(), FmuError> {
    if slot.is_null() {
        return Err(FmuError::Null {
            function,
            argument: "FMUState",
        });
    }
    // SAFETY: the caller's contract; the slot is cleared so a second free is a no-op.
    unsafe {
        let state = *slot as *mut UnitState;
        if !state.is_null() {
            drop(Box::from_raw(state));
            *slot = std::ptr::null_mut();
        }
    }
    Ok(())
}

/// # Safety
/// As [`state_ref`]; a non-null `size` must be writable.
pub unsafe fn serialized_size(
    function: &'static str,
    state: *const c_void,
    size: *mut usize,
) -> Result<(), FmuError> {
    // SAFETY: the caller's contract.
    let n = unsafe { state_ref(state, function)? }.serialize().len();
    if size.is_null() {
        return Err(FmuError::Null {
            function,
            argument: "size",
        });
    }
    // SAFETY: checked non-null.
    unsafe { *size = n };
    Ok(())
}

/// # Safety
/// As [`state_ref`]; `bytes` must hold `size` writable bytes.
pub unsafe fn serialize(
    function: &'static str,
    state: *const c_void,
    bytes: *mut u8,
    size: usize,
) -> Result<(), FmuError> {
    // SAFETY: the caller's contract.
    let data = unsafe { state_ref(state, function)? }.serialize();
    if size < data.len() {
        return Err(FmuError::Buffer {
            function,
            got: size,
            needed: data.len(),
        });
    }
    // SAFETY: the caller's contract.
    let out = unsafe { slice_mut(bytes, data.len(), function, "serializedState")? };
    out.copy_from_slice(&data);
    Ok(())
}

/// # Safety
/// `bytes` must hold `size` bytes; `slot` as for [`get_state`].
pub unsafe fn deserialize(
    function: &'static str,
    bytes: *const u8,
    size: usize,
    slot: *mut *mut c_void,
) -> Result<(), FmuError> {
    if slot.is_null() {
        return Err(FmuError::Null {
            function,
            argument: "FMUState",
        });
    }
    // SAFETY: the caller's contract.
    let data = unsafe { slice(bytes, size, function, "serializedState")? };
    let state = UnitState::deserialize(data)?;
    // SAFETY: checked non-null; a non-null *slot is a state of ours, reused in place.
    unsafe {
        let existing = *slot as *mut UnitState;
        if existing.is_null() {
            *slot = Box::into_raw(Box::new(state)) as *mut c_void;
        } else {
            *existing = state;
        }
    }
    Ok(())
}

/// Frees an instance (null is ignored, as FMI allows).
///
/// # Safety
/// `pointer` must be null or an instance this library made and has not freed.
pub unsafe fn free_instance(pointer: *mut c_void) {
    if !pointer.is_null() {
        // SAFETY: the caller's contract.
        drop(unsafe { Box::from_raw(pointer as *mut Instance) });
    }
}

/// A new instance behind an opaque pointer.
pub fn into_pointer(instance: Instance) -> *mut c_void {
    Box::into_raw(Box::new(instance)) as *mut c_void
}
